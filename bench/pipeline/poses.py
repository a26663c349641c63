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

sys.path.insert(0, str(Path(__file__).parent))
from table import centre, quat_to_matrix, umeyama  # noqa: E402


def poses(images_txt):
    out = {}
    lines = [l for l in images_txt.read_text().splitlines() if not l.startswith("#")]
    for line in lines[0::2]:
        f = line.split()
        out[int(f[9].split(".")[0])] = ([float(v) for v in f[1:5]], [float(v) for v in f[5:8]])
    return out


def main():
    model, gt = Path(sys.argv[1]), json.loads(Path(sys.argv[2]).read_text())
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
    print(json.dumps({
        "keyframes": len(frames),
        "centre_err_pct_median": float(np.median(centre_err)),
        "centre_err_pct_max": float(centre_err.max()),
        "rotation_err_deg_median": float(np.median(rot_err)),
        "rotation_err_deg_max": float(np.max(rot_err)),
        "scale_drift_pct": float(100 * (s_last / s_first - 1)),
    }))


if __name__ == "__main__":
    main()
