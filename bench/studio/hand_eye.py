#!/usr/bin/env python3
"""The rig rotation by OpenCV's calibrateHandEye (Tsai, Park, Daniilidis) on the poses of a
`markerless learn` map: TV poses interpolated at each fisheye frame's time (learn's offset),
fisheye poses as they are, fisheye translations scaled into map units by learn's
fisheye_scale. Prints each method's error against gt.json beside learn's own.

Usage: hand_eye.py MAP RECORDING
"""
import json
import sys

import cv2
import numpy as np

from compare import angle, quat_to_rot, read_poses


def slerp_pose(rows, t):
    times = np.array([r[1] for r in rows])
    i = np.searchsorted(times, t)
    if i == 0 or i >= len(rows):
        return None
    a, b = rows[i - 1], rows[i]
    s = (t - a[1]) / (b[1] - a[1])
    qa, qb = a[2:6], b[2:6]
    if np.dot(qa, qb) < 0:
        qb = -qb
    q = (1 - s) * qa + s * qb  # normalised linear interpolation: within 1e-6 rad of slerp here
    q /= np.linalg.norm(q)
    return quat_to_rot(q), (1 - s) * a[6:9] + s * b[6:9]


def main():
    map_dir, rec = sys.argv[1], sys.argv[2]
    m = json.load(open(f"{map_dir}/map.json"))
    gt = json.load(open(f"{rec}/gt.json"))
    tv = sorted(read_poses(f"{map_dir}/tv_poses.csv").values(), key=lambda r: r[1])
    fish = sorted(read_poses(f"{map_dir}/fisheye_poses.csv").values(), key=lambda r: r[1])
    offset, scale = m["fisheye_time_offset_s"], m["rig"]["fisheye_scale"]
    r_g2b, t_g2b, r_t2c, t_t2c = [], [], [], []
    for f in fish:
        p = slerp_pose(tv, f[1] + offset)
        if p is None:
            continue
        r_wc, c = p  # world_from_tv rotation, TV centre
        r_g2b.append(r_wc)
        t_g2b.append(c.reshape(3, 1))
        r_fw = quat_to_rot(f[2:6]).T  # fish_from_world
        r_t2c.append(r_fw)
        t_t2c.append((-r_fw @ f[6:9] * scale).reshape(3, 1))
    r_gt = quat_to_rot(gt["rig"]["q_tv_fish"])
    out = {"frames": len(r_g2b), "opencv_rotation_error_deg": {}}
    for name, method in [("tsai", cv2.CALIB_HAND_EYE_TSAI), ("park", cv2.CALIB_HAND_EYE_PARK),
                         ("daniilidis", cv2.CALIB_HAND_EYE_DANIILIDIS)]:
        r, _ = cv2.calibrateHandEye(r_g2b, t_g2b, r_t2c, t_t2c, method=method)
        out["opencv_rotation_error_deg"][name] = float(angle(r.T @ r_gt))
    out["markerless_rotation_error_deg"] = float(angle(quat_to_rot(m["rig"]["q_tv_fish"]).T @ r_gt))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
