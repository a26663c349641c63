#!/usr/bin/env python3
"""Compares `markerless augment` output with a `simulate studio` recording's show truth.

Usage: augment_compare.py MAP RECORDING OUT
MAP is the placed map the show was augmented with (its tv_poses.csv gives the map-to-world
similarity against the learn truth), OUT the augment folder (poses.csv, masks/, report.json).
Prints JSON: frames posed, TV centre error (mm) and rotation error (deg) median / max, frame-to-
frame jitter of the centre error (mm RMS), the same errors with the similarity fitted on the
learn orientations too (`pose_aligned`), object and shadow mask IoU against show/aug_mask/, and
augment's report.
"""
import json
import os
import sys

import cv2
import numpy as np

from compare import angle, quat_to_rot, read_poses, umeyama


def main():
    map_dir, rec, out = sys.argv[1:4]
    gt = json.load(open(f"{rec}/gt.json"))
    tv = read_poses(f"{map_dir}/tv_poses.csv")
    learn = {f["frame"]: f for f in gt["learn"]["tv_frames"]}
    common = sorted(set(tv) & set(learn))
    s, r, t = umeyama(np.array([tv[f][6:9] for f in common]), np.array([learn[f]["t_world_from_camera"] for f in common]))
    show = {f["frame"]: f for f in gt["show"]["tv_frames"]}
    posed = read_poses(f"{out}/poses.csv")
    frames = sorted(posed)

    def errors(s, r, t):
        err = np.array([s * r @ posed[f][6:9] + t - np.array(show[f]["t_world_from_camera"]) for f in frames])
        rot = np.array([angle((r @ quat_to_rot(posed[f][2:6])).T @ quat_to_rot(show[f]["q_world_from_camera"])) for f in frames])
        return err, 1000 * np.linalg.norm(err, axis=1), rot

    err, centre, rotation = errors(s, r, t)
    # The same similarity fitted on the learn poses' orientations as well: its rotation the
    # chordal mean of world_from_camera · (map world_from_camera)^-1, then scale and
    # translation by least squares on the centres (a path that is nearly straight leaves the
    # rotation about its own direction loose when only centres are fitted).
    m = sum(quat_to_rot(learn[f]["q_world_from_camera"]) @ quat_to_rot(tv[f][2:6]).T for f in common)
    u, _, vt = np.linalg.svd(m)
    r_pose = u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt
    c = np.array([tv[f][6:9] for f in common])
    g = np.array([learn[f]["t_world_from_camera"] for f in common])
    rc = (c - c.mean(0)) @ r_pose.T
    s_pose = float(np.sum(rc * (g - g.mean(0))) / np.sum(rc * rc))
    t_pose = g.mean(0) - s_pose * r_pose @ c.mean(0)
    _, centre_pose, rotation_pose = errors(s_pose, r_pose, t_pose)
    jitter = 1000 * np.sqrt(np.mean(np.sum(np.diff(err, axis=0) ** 2, axis=1))) if len(frames) > 1 else 0.0
    counts = {255: [0, 0], 128: [0, 0]}
    for name in sorted(os.listdir(f"{out}/masks")):
        ours = cv2.imread(f"{out}/masks/{name}", 0)
        truth = cv2.imread(f"{rec}/show/aug_mask/{name}", 0)
        for v, c in counts.items():
            c[0] += int(np.sum((ours == v) & (truth == v)))
            c[1] += int(np.sum((ours == v) | (truth == v)))
    print(json.dumps({
        "frames_posed": len(frames),
        "frames": len(show),
        "centre_error_mm": {"median": float(np.median(centre)), "max": float(centre.max())},
        "rotation_error_deg": {"median": float(np.median(rotation)), "max": float(rotation.max())},
        "jitter_mm_rms": float(jitter),
        "pose_aligned": {
            "centre_error_mm": {"median": float(np.median(centre_pose)), "max": float(centre_pose.max())},
            "rotation_error_deg": {"median": float(np.median(rotation_pose)), "max": float(rotation_pose.max())},
            "alignment_rotation_difference_deg": angle(r_pose.T @ r),
        },
        "object_mask_iou": counts[255][0] / max(1, counts[255][1]),
        "shadow_mask_iou": counts[128][0] / max(1, counts[128][1]),
        "report": json.load(open(f"{out}/report.json")),
    }, indent=1))


if __name__ == "__main__":
    main()
