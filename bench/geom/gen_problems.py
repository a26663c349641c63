#!/usr/bin/env python3
"""Writes seeded random geometry problems (JSON) that both the Rust bench and PoseLib solve.

Conventions: poses are cam_from_world (x_cam = R X + t), R row-major; bearings are unit
vectors in the camera frame; pixels use a 640x480 pinhole camera with f = 500, c = (320, 240).
"""
import json
import sys
from pathlib import Path

import numpy as np

F, CX, CY, W, H = 500.0, 320.0, 240.0, 640, 480
RNG = np.random.default_rng(2026)


def rand_rot(angle=None):
    if angle is None:
        q = RNG.normal(size=4)
        q /= np.linalg.norm(q)
    else:
        axis = RNG.normal(size=3)
        axis /= np.linalg.norm(axis)
        q = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def ball(n, radius):
    out = []
    while len(out) < n:
        p = RNG.uniform(-1, 1, size=3)
        if np.linalg.norm(p) <= 1:
            out.append(p * radius)
    return np.array(out)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def absolute_scene(n):
    """Camera 6 m from the origin, points in a 2 m ball, all in front (z > 0.5)."""
    while True:
        R = rand_rot()
        t = np.array([0.0, 0.0, 6.0])
        X = ball(n, 2.0)
        Xc = X @ R.T + t
        if np.all(Xc[:, 2] > 0.5):
            return R, t, X, Xc


def relative_scene(n):
    """Camera 2 = rotated (< 0.5 rad) and displaced (unit baseline) camera 1; points 3-8 m ahead."""
    R = rand_rot(RNG.uniform(0, 0.5))
    t = unit(RNG.normal(size=3))
    X = []
    while len(X) < n:
        p = np.array([RNG.uniform(-2, 2), RNG.uniform(-2, 2), RNG.uniform(3, 8)])
        if (R @ p + t)[2] > 0.5:
            X.append(p)
    X = np.array(X)
    return R, t, X, X @ R.T + t


def pixels(Xc, sigma):
    uv = F * Xc[:, :2] / Xc[:, 2:3] + np.array([CX, CY])
    return uv + RNG.normal(size=uv.shape) * sigma


def random_pixels(n):
    return np.column_stack([RNG.uniform(0, W, n), RNG.uniform(0, H, n)])


def main(out_dir, count):
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    problems = {}
    p3p = []
    for _ in range(count):
        R, t, X, Xc = absolute_scene(3)
        p3p.append({"R": R.ravel().tolist(), "t": t.tolist(), "bearings": unit(Xc).tolist(), "points": X.tolist()})
    problems["p3p"] = p3p
    for name, n in [("relpose5", 5), ("relpose8", 8)]:
        rows = []
        for _ in range(count):
            R, t, X, Xc = relative_scene(n)
            rows.append({"R": R.ravel().tolist(), "t": t.tolist(), "b1": unit(X).tolist(), "b2": unit(Xc).tolist()})
        problems[name] = rows
    hom = []
    for _ in range(count):
        # Plane z = 5 in camera 1, four points, pixels in both views.
        R, t = rand_rot(RNG.uniform(0, 0.3)), RNG.normal(size=3) * 0.5
        X = np.column_stack([RNG.uniform(-2, 2, 4), RNG.uniform(-1.5, 1.5, 4), np.full(4, 5.0)])
        K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1]])
        Hm = K @ (R + np.outer(t, [0, 0, 1]) / 5.0) @ np.linalg.inv(K)
        hom.append({"H": (Hm / np.linalg.norm(Hm)).ravel().tolist(), "x1": pixels(X, 0).tolist(),
                    "x2": pixels(X @ R.T + t, 0).tolist()})
    problems["homography4"] = hom
    for ratio in (0.1, 0.5, 0.8):
        abs_rows, rel_rows = [], []
        for _ in range(max(count // 40, 20)):
            n = 200
            n_out = int(round(ratio * n))
            R, t, X, Xc = absolute_scene(n)
            uv = pixels(Xc, 1.0)
            uv[:n_out] = random_pixels(n_out)
            # Outliers at random places: every problem of a row then meets its own draws of
            # a seeded sampler, not one shared sequence of the same indices.
            order = RNG.permutation(n)
            uv, X = uv[order], X[order]
            abs_rows.append({"R": R.ravel().tolist(), "t": t.tolist(), "x": uv.tolist(), "points": X.tolist()})
            R, t, X, Xc = relative_scene(n)
            x1, x2 = pixels(X, 1.0), pixels(Xc, 1.0)
            x2[:n_out] = random_pixels(n_out)
            order = RNG.permutation(n)
            x1, x2 = x1[order], x2[order]
            rel_rows.append({"R": R.ravel().tolist(), "t": t.tolist(), "x1": x1.tolist(), "x2": x2.tolist()})
        problems[f"ransac_abs_{int(ratio * 100)}"] = abs_rows
        problems[f"ransac_rel_{int(ratio * 100)}"] = rel_rows
    camera = {"model": "pinhole", "width": W, "height": H, "fx": F, "fy": F, "cx": CX, "cy": CY}
    for name, rows in problems.items():
        (out / f"{name}.json").write_text(json.dumps({"camera": camera, "problems": rows}))
    print(f"wrote {len(problems)} problem sets to {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "bench/out/geom", int(sys.argv[2]) if len(sys.argv) > 2 else 2000)
