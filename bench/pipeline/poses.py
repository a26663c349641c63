"""Scores a reconstruction's keyframe poses against the simulator's gt.json.

Usage: poses.py MODEL_DIR GT_JSON   (MODEL_DIR holds a COLMAP text images.txt named by frame index)

Aligns the estimated camera centres to the true ones by a similarity (Umeyama) and prints, as
JSON: keyframes scored, centre error (median and max, % of the trajectory length), rotation
error after the alignment (median and max, degrees) and the scale drift along the walk (the
similarity's scale fitted on the first and on the last third of the keyframes, % apart).
"""
import json
import sys
from pathlib import Path

import numpy as np


def quat_to_matrix(w, x, y, z):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def centre(q, t):
    r = quat_to_matrix(*q)
    return -r.T @ np.asarray(t)


def umeyama(src, dst):
    """Similarity (s, R, t) with dst ≈ s·R·src + t."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    u, d, vt = np.linalg.svd(b.T @ a / len(src))
    e = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        e[2, 2] = -1
    r = u @ e @ vt
    s = np.trace(np.diag(d) @ e) / (a * a).sum(1).mean()
    return s, r, mu_d - s * r @ mu_s


def poses(images_txt):
    out = {}
    lines = [l for l in images_txt.read_text().splitlines() if not l.startswith("#")]
    for line in lines[0::2]:
        f = line.split()
        out[int(f[9].split(".")[0])] = ([float(v) for v in f[1:5]], [float(v) for v in f[5:8]])
    return out


def score_poses(model, gt):
    """Pose errors of the model in folder `model` against the parsed gt.json `gt`."""
    est = poses(model / "images.txt")
    truth = {f["frame"]: (f["q_cam_from_world"], f["t_cam_from_world"]) for f in gt["frames"]}
    frames = sorted(set(est) & set(truth))
    ce = np.array([centre(*est[i]) for i in frames])
    ct = np.array([centre(*truth[i]) for i in frames])
    s, r, t = umeyama(ce, ct)
    length = np.linalg.norm(np.diff(ct, axis=0), axis=1).sum()
    centre_err = np.linalg.norm((s * (r @ ce.T)).T + t - ct, axis=1) / length * 100
    rot_err = []
    for i in frames:
        # world_from_cam estimated, moved by the alignment, against the truth.
        re = quat_to_matrix(*est[i][0]).T
        rt = quat_to_matrix(*truth[i][0]).T
        d = rt.T @ (r @ re)
        rot_err.append(np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1))))
    third = max(3, len(frames) // 3)
    s_first = umeyama(ce[:third], ct[:third])[0]
    s_last = umeyama(ce[-third:], ct[-third:])[0]
    return {
        "keyframes": len(frames),
        "centre_err_pct_median": float(np.median(centre_err)),
        "centre_err_pct_max": float(centre_err.max()),
        "rotation_err_deg_median": float(np.median(rot_err)),
        "rotation_err_deg_max": float(np.max(rot_err)),
        "scale_drift_pct": float(100 * (s_last / s_first - 1)),
    }


def main():
    print(json.dumps(score_poses(Path(sys.argv[1]), json.loads(Path(sys.argv[2]).read_text()))))


if __name__ == "__main__":
    main()
