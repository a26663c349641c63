#!/usr/bin/env python3
"""`markerless place` on a learned map of a `simulate studio` recording, clicked as a user would
from the truth, and its result against gt.json.

Usage: place.py BIN MAP RECORDING
MAP is changed (place writes map.json; the known length rescales the whole map): pass a copy.
The keyframe is the one of MAP/tv/images.txt that sees all four table corners largest (true
poses); the rectangle is the bounding box of the table's middle third; --at and --toward are the
true projections of the object's origin and of a point 0.3 m ahead of it; --known-length is the
table's 0.9 m side between two true corner projections. Prints JSON: plane normal error (deg),
plane height error at the table centre (mm), outline IoU with the true table top, known-length
scale error (%), object origin (mm) and yaw (deg) errors, and place's wall time (s).
"""
import json
import subprocess
import sys
import time

import numpy as np

from compare import quat_to_rot, read_poses, umeyama


def project(cam, r_wc, c, p):
    x = r_wc.T @ (np.asarray(p) - c)
    if x[2] <= 0:
        return None
    return np.array([cam["fx"] * x[0] / x[2] + cam["cx"], cam["fy"] * x[1] / x[2] + cam["cy"]])


def keyframes(map_dir):
    lines = [l for l in open(f"{map_dir}/tv/images.txt") if not l.startswith("#")]
    return [int(l.split()[9].split(".")[0]) for l in lines[::2]]


def inside(poly, x, y):
    """Even-odd test of grid points (x, y arrays) against a polygon [[x, y], ...]."""
    odd = np.zeros(x.shape, dtype=bool)
    n = len(poly)
    for i in range(n):
        (px, py), (qx, qy) = poly[i], poly[(i + 1) % n]
        crosses = (py > y) != (qy > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            at = px + (y - py) / (qy - py) * (qx - px)
        odd ^= crosses & (x < at)
    return odd


def iou(a, b):
    x, y = np.meshgrid(np.arange(-1.2, 1.2, 0.002), np.arange(-0.8, 0.8, 0.002))
    ia, ib = inside(a, x, y), inside(b, x, y)
    return float((ia & ib).sum() / (ia | ib).sum())


def main():
    binary, map_dir, rec = sys.argv[1:4]
    gt = json.load(open(f"{rec}/gt.json"))
    cam = json.load(open(f"{rec}/tv.json"))
    assert not any(cam.get("distortion", [])), "the clicks assume an undistorted TV camera"
    frames = {f["frame"]: f for f in gt["learn"]["tv_frames"]}
    corners = np.array(gt["table"]["polygon"])
    best = None
    for k in keyframes(map_dir):
        f = frames[k]
        r_wc, c = quat_to_rot(f["q_world_from_camera"]), np.array(f["t_world_from_camera"])
        px = [project(cam, r_wc, c, p) for p in corners]
        if any(p is None or not (12 < p[0] < cam["width"] - 12 and 12 < p[1] < cam["height"] - 12) for p in px):
            continue
        area = 0.5 * abs(sum(px[i][0] * px[(i + 1) % 4][1] - px[(i + 1) % 4][0] * px[i][1] for i in range(4)))
        if best is None or area > best[0]:
            best = (area, k, r_wc, c, px)
    _, k, r_wc, c, px = best
    sx, sy = gt["table"]["size"]
    z = gt["table"]["plane"]["d"]
    mid = np.array([project(cam, r_wc, c, [a * sx / 6, b * sy / 6, z]) for a, b in [(-1, -1), (1, -1), (1, 1), (-1, 1)]])
    x0, y0 = mid.min(0)
    x1, y1 = mid.max(0)
    obj = gt["object"]
    origin = np.array(obj["t_world_object"])
    heading = quat_to_rot(obj["q_world_object"]) @ np.array([1.0, 0, 0])
    at = project(cam, r_wc, c, origin)
    toward = project(cam, r_wc, c, origin + 0.3 * heading)
    edge = float(np.linalg.norm(corners[1] - corners[0]))
    args = [binary, "--json", "place", map_dir, "--keyframe", str(k),
            "--rect", f"{x0},{y0},{x1 - x0},{y1 - y0}", "--object", obj["path"],
            "--at", f"{at[0]},{at[1]}", "--toward", f"{toward[0]},{toward[1]}",
            "--known-length", f"{px[0][0]},{px[0][1]},{px[1][0]},{px[1][1]},{edge}"]
    start = time.time()
    report = json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)
    seconds = time.time() - start

    m = json.load(open(f"{map_dir}/map.json"))
    tv = read_poses(f"{map_dir}/tv_poses.csv")
    common = sorted(set(tv) & set(frames))
    s, r, t = umeyama(np.array([tv[f][6:9] for f in common]), np.array([frames[f]["t_world_from_camera"] for f in common]))
    n = r @ np.array(m["plane"]["normal"])
    d = s * m["plane"]["d"] + n @ t
    polygon = [(s * r @ np.array(p) + t)[:2] for p in m["plane"]["polygon"]]
    placed = s * r @ np.array(m["object"]["t_world_object"]) + t
    x = r @ quat_to_rot(m["object"]["q_world_object"]) @ np.array([1.0, 0, 0])
    yaw = np.degrees(np.arctan2(x[1], x[0]) - np.arctan2(heading[1], heading[0]))
    out = {
        "keyframe": k,
        "plane_normal_error_deg": float(np.degrees(np.arccos(min(1.0, abs(n[2]) / np.linalg.norm(n))))),
        "plane_height_error_mm": float(1000 * (d / n[2] - z)),
        "outline_iou": iou(polygon, corners[:, :2]),
        "outline_vertices": len(polygon),
        "known_length_scale_error_pct": float(100 * (s - 1)),
        "object_origin_error_mm": float(1000 * np.linalg.norm(placed - origin)),
        "object_yaw_error_deg": float(abs((yaw + 180) % 360 - 180)),
        "range_to_table_m": float(np.linalg.norm(c - np.array([0, 0, z]))),
        "place_seconds": seconds,
        "report": report,
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
