"""Scores a COLMAP text model (cameras.txt, images.txt, points3D.txt) of a Middlebury ring against
its published cameras (*_par.txt, x_cam = R X + t): photos registered, per-photo rotation error
(degrees) and camera-centre error after a Sim(3) alignment of the centres (fraction of the ring's
diameter, the largest distance between two published centres), and the reprojection RMSE over
every observation (pixels, PINHOLE/SIMPLE_PINHOLE cameras). With a second model (the peer's),
also the per-photo errors of the photos both registered after an alignment on those photos alone
(`common`), so that both tools are scored on the same photos the same way. Prints one JSON object.

Usage: evaluate.py MODEL_DIR PAR [PEER_MODEL_DIR]
"""
import json
import sys
from pathlib import Path

import numpy as np


def quat_to_r(w, x, y, z):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def data_lines(path):
    return [l for l in path.read_text().splitlines() if l and not l.startswith("#")]


def read_model(d):
    cams = {}
    for l in data_lines(d / "cameras.txt"):
        f = l.split()
        p = list(map(float, f[4:]))
        if f[1] == "SIMPLE_PINHOLE":
            p = [p[0], p[0], p[1], p[2]]
        cams[int(f[0])] = np.array(p[:4])
    images = {}
    lines = data_lines(d / "images.txt") if (d / "images.txt").exists() else []
    # images.txt has two lines per image; the second may be empty, so re-read raw lines.
    raw = [l for l in (d / "images.txt").read_text().splitlines() if not l.startswith("#")] if lines else []
    for i in range(0, len(raw) - 1, 2):
        f = raw[i].split()
        if len(f) < 10:
            continue
        q = list(map(float, f[1:5]))
        t = np.array(list(map(float, f[5:8])))
        pts = raw[i + 1].split()
        obs = [(float(pts[k]), float(pts[k + 1]), int(pts[k + 2])) for k in range(0, len(pts), 3)]
        images[f[9]] = (quat_to_r(*q), t, int(f[8]), [o for o in obs if o[2] >= 0])
    points = {}
    for l in data_lines(d / "points3D.txt"):
        f = l.split()
        points[int(f[0])] = (np.array(list(map(float, f[1:4]))), (len(f) - 8) // 2)
    return cams, images, points


def read_par(path):
    lines = path.read_text().split("\n")
    out = {}
    for l in lines[1:]:
        f = l.split()
        if len(f) < 22:
            continue
        v = np.array(list(map(float, f[1:])))
        out[f[0]] = (v[9:18].reshape(3, 3), v[18:21])
    return out


def umeyama(src, dst):
    """s, R, t minimising |dst - (s R src + t)|^2."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, sv, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.diag([1, 1, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    s = np.trace(np.diag(sv) @ d) / (a ** 2).sum(1).mean()
    return s, r, md - s * r @ ms


def photo_errors(images, truth, names, diameter):
    """Per photo of `names`: rotation and centre error after a Sim(3) alignment of their centres."""
    per_photo = {}
    if len(names) < 3:
        return per_photo
    est = np.array([-images[n][0].T @ images[n][1] for n in names])
    gt = np.array([-truth[n][0].T @ truth[n][1] for n in names])
    s, ra, ta = umeyama(est, gt)
    for n, c_est, c_gt in zip(names, est, gt):
        # World_est = (R_a^T (X_gt - t_a)) / s, so R_gt ≈ R_est R_aᵀ.
        r_aligned = images[n][0] @ ra.T
        cos = (np.trace(r_aligned @ truth[n][0].T) - 1) / 2
        rot = float(np.degrees(np.arccos(np.clip(cos, -1, 1))))
        centre = float(np.linalg.norm(s * ra @ c_est + ta - c_gt) / diameter)
        per_photo[n] = {"rotation_deg": rot, "centre_frac": centre}
    return per_photo


def main():
    model, par = Path(sys.argv[1]), Path(sys.argv[2])
    truth = read_par(par)
    cams, images, points = read_model(model) if (model / "cameras.txt").exists() else ({}, {}, {})
    names = sorted(n for n in images if n in truth)
    centres_gt_all = np.array([-r.T @ t for r, t in truth.values()])
    diameter = max(np.linalg.norm(a - b) for a in centres_gt_all for b in centres_gt_all)
    per_photo = photo_errors(images, truth, names, diameter)
    common = {}
    if len(sys.argv) > 3:
        peer = Path(sys.argv[3])
        peer_images = read_model(peer)[1] if (peer / "cameras.txt").exists() else {}
        common = photo_errors(images, truth, [n for n in names if n in peer_images], diameter)
    sq, n_obs = 0.0, 0
    for r, t, cam, obs in images.values():
        fx, fy, cx, cy = cams[cam]
        for x, y, pid in obs:
            p = r @ points[pid][0] + t
            u, v = fx * p[0] / p[2] + cx, fy * p[1] / p[2] + cy
            sq += (u - x) ** 2 + (v - y) ** 2
            n_obs += 1
    rots = [p["rotation_deg"] for p in per_photo.values()]
    cens = [p["centre_frac"] for p in per_photo.values()]
    print(json.dumps({
        "photos": len(truth), "registered": len(images), "points": len(points),
        "mean_track_length": float(np.mean([p[1] for p in points.values()])) if points else 0.0,
        "rmse_px": float(np.sqrt(sq / n_obs)) if n_obs else None,
        "rotation_deg_mean": float(np.mean(rots)) if rots else None,
        "rotation_deg_max": float(np.max(rots)) if rots else None,
        "centre_frac_mean": float(np.mean(cens)) if cens else None,
        "centre_frac_max": float(np.max(cens)) if cens else None,
        "per_photo": per_photo,
        "common": common,
    }))


if __name__ == "__main__":
    main()
