#!/usr/bin/env python3
"""Compares a `markerless learn` map folder with a `simulate studio` recording's gt.json.

Usage: compare.py MAP RECORDING [--json]
Prints the time offset error (ms), the rig rotation error (deg), the reconstruction scale ratio
error (%), the lever arm error (cm), the lamp errors (cm) and the TV pose errors after a Sim(3).
"""
import json
import sys

import numpy as np


def quat_to_rot(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def angle(r):
    return np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)))


def umeyama(src, dst):
    """s, R, t with dst ≈ s R src + t."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, d, vt = np.linalg.svd(b.T @ a / len(src))
    s_fix = np.eye(3)
    if np.linalg.det(u @ vt) < 0:
        s_fix[2, 2] = -1
    r = u @ s_fix @ vt
    s = np.trace(np.diag(d) @ s_fix) / (a ** 2).sum() * len(src)
    return s, r, md - s * r @ ms


def read_poses(path):
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    return {int(r[0]): r for r in rows}


def main():
    map_dir, rec = sys.argv[1], sys.argv[2]
    m = json.load(open(f"{map_dir}/map.json"))
    gt = json.load(open(f"{rec}/gt.json"))
    learn = gt["learn"]
    out = {}
    out["offset_error_ms"] = 1000 * (m["fisheye_time_offset_s"] - learn["fisheye_time_offset_s"])
    r_est = quat_to_rot(m["rig"]["q_tv_fish"])
    r_gt = quat_to_rot(gt["rig"]["q_tv_fish"])
    out["rig_rotation_error_deg"] = angle(r_est.T @ r_gt)

    tv = read_poses(f"{map_dir}/tv_poses.csv")
    truth = {f["frame"]: f for f in learn["tv_frames"]}
    frames = sorted(set(tv) & set(truth))
    est_c = np.array([tv[f][6:9] for f in frames])
    gt_c = np.array([truth[f]["t_world_from_camera"] for f in frames])
    s, r, t = umeyama(est_c, gt_c)  # metres per map unit
    centre_err = np.linalg.norm((s * (r @ est_c.T)).T + t - gt_c, axis=1)
    path_len = np.linalg.norm(np.diff(gt_c, axis=0), axis=1).sum()
    rot_err = []
    for f in frames:
        r_wc_est = quat_to_rot(tv[f][2:6])
        r_wc_gt = quat_to_rot(truth[f]["q_world_from_camera"])
        rot_err.append(angle((r @ r_wc_est).T @ r_wc_gt))
    out["tv_frames_compared"] = len(frames)
    out["tv_rotation_error_deg"] = {"median": float(np.median(rot_err)), "max": float(np.max(rot_err))}
    out["tv_centre_error_pct_of_path"] = {
        "median": float(100 * np.median(centre_err) / path_len),
        "max": float(100 * np.max(centre_err) / path_len),
    }
    out["metres_per_unit"] = s

    # Fisheye reconstruction scale: gt metres per fisheye unit vs s / fisheye_scale.
    fish = read_poses(f"{map_dir}/fisheye_poses.csv")
    ftruth = {f["frame"]: f for f in learn["fisheye_frames"]}
    ff = sorted(set(fish) & set(ftruth))
    sf, _, _ = umeyama(np.array([fish[f][6:9] for f in ff]), np.array([ftruth[f]["t_world_from_camera"] for f in ff]))
    predicted = s * m["rig"]["fisheye_scale"]
    out["scale_ratio_error_pct"] = 100 * (predicted / sf - 1)

    lever = np.array(m["rig"]["t_tv_fish"]) * s
    out["lever_arm_error_cm"] = 100 * float(np.linalg.norm(lever - np.array(gt["rig"]["t_tv_fish"])))
    out["lever_arm_std_cm"] = [100 * s * v for v in m["rig"]["t_tv_fish_std"]]

    lamps_gt = np.array([l["position"] for l in gt["lamps"]])
    found = []
    for l in m["lamps"]:
        p = s * r @ np.array(l["position"]) + t
        d = np.linalg.norm(lamps_gt - p, axis=1)
        found.append({"nearest_cm": 100 * float(d.min()), "truth": int(d.argmin()), "observations": l["observations"], "std_cm": 100 * s * l["std"]})
    out["lamps_true"] = len(lamps_gt)
    out["lamps"] = found
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
