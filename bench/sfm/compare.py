"""Agreement of two COLMAP text models of the same photos without ground truth (ours against
COLMAP's): photos registered by each and by both, and on the photos both registered, after a
Sim(3) alignment of our camera centres onto COLMAP's, the rotation difference (degrees) and the
centre difference (fraction of the extent of COLMAP's centres, the largest distance between two
of them) per photo; both cameras' intrinsics. Prints one JSON object.

Usage: compare.py OUR_MODEL_DIR COLMAP_MODEL_DIR
"""
import json
import sys
from pathlib import Path

import numpy as np

from evaluate import read_model, umeyama


def intrinsics(model):
    out = {}
    for l in (model / "cameras.txt").read_text().splitlines():
        if l and not l.startswith("#"):
            f = l.split()
            out[f[0]] = {"model": f[1], "width": int(f[2]), "height": int(f[3]), "params": list(map(float, f[4:]))}
    return out


def main():
    ours_dir, colmap_dir = Path(sys.argv[1]), Path(sys.argv[2])
    empty = ({}, {}, {})
    ours = read_model(ours_dir) if (ours_dir / "cameras.txt").exists() else empty
    peer = read_model(colmap_dir) if (colmap_dir / "cameras.txt").exists() else empty
    names = sorted(n for n in ours[1] if n in peer[1])
    result = {"registered_ours": len(ours[1]), "registered_colmap": len(peer[1]), "registered_both": len(names),
              "points_ours": len(ours[2]), "points_colmap": len(peer[2])}
    if len(names) >= 3:
        est = np.array([-ours[1][n][0].T @ ours[1][n][1] for n in names])
        ref = np.array([-peer[1][n][0].T @ peer[1][n][1] for n in names])
        s, ra, ta = umeyama(est, ref)
        extent = max(np.linalg.norm(a - b) for a in ref for b in ref)
        rot, cen = [], []
        for n, c_est, c_ref in zip(names, est, ref):
            r_aligned = ours[1][n][0] @ ra.T
            cos = (np.trace(r_aligned @ peer[1][n][0].T) - 1) / 2
            rot.append(float(np.degrees(np.arccos(np.clip(cos, -1, 1)))))
            cen.append(float(np.linalg.norm(s * ra @ c_est + ta - c_ref) / extent))
        result.update({"rotation_deg_median": float(np.median(rot)), "rotation_deg_max": float(np.max(rot)),
                       "centre_frac_median": float(np.median(cen)), "centre_frac_max": float(np.max(cen))})
    for name, d in (("ours", ours_dir), ("colmap", colmap_dir)):
        if (d / "cameras.txt").exists():
            result[f"camera_{name}"] = intrinsics(d)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
