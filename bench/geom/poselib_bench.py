#!/usr/bin/env python3
"""Solves the generated problems with PoseLib (Python bindings) and writes timings/accuracy.

Per-solve times include the pybind11 call and numpy conversion overhead of the bindings. Times
are CPU time of the calling thread (time.thread_time), fastest of several repetitions.
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import poselib

from common_metrics import angle_deg, ransac_success, rot_err_deg

RANSAC = {"max_iterations": 10000, "min_iterations": 10, "success_prob": 0.9999, "seed": 0}


def load(d, name):
    data = json.loads((Path(d) / f"{name}.json").read_text())
    return data["camera"], data["problems"]


REPETITIONS = 5


def timed(fn, items, min_seconds=1.0):
    """CPU seconds of this thread per call of fn over items: each of REPETITIONS passes repeats
    the list for at least min_seconds / REPETITIONS; the fastest pass counts."""
    best = float("inf")
    for _ in range(REPETITIONS):
        reps, start = 0, time.thread_time()
        while True:
            for it in items:
                fn(it)
            reps += 1
            elapsed = time.thread_time() - start
            if elapsed >= min_seconds / REPETITIONS:
                best = min(best, elapsed / (reps * len(items)))
                break
    return best


def minimal(d, name, solve, err_fn):
    _, rows = load(d, name)
    items = [solve[0](r) for r in rows]
    t = timed(solve[1], items)
    errs = [err_fn(solve[1](it), r) for it, r in zip(items, rows)]
    errs = np.array(errs)
    return {"time_us": t * 1e6, "median_err": float(np.median(errs)), "success": float(np.mean(errs < 1e-4))}


def pose_err(poses, r):
    R_gt, t_gt = np.array(r["R"]).reshape(3, 3), np.array(r["t"])
    if not poses:
        return 180.0
    return min(max(rot_err_deg(p.R, R_gt), angle_deg(p.t, t_gt) if np.linalg.norm(t_gt) else 0.0) for p in poses)


def abs_err(poses, r):
    R_gt, t_gt = np.array(r["R"]).reshape(3, 3), np.array(r["t"])
    if not poses:
        return 180.0
    return min(max(rot_err_deg(p.R, R_gt), float(np.linalg.norm(p.t - t_gt))) for p in poses)


def h_err(H, r):
    H_gt = np.array(r["H"]).reshape(3, 3)
    H = H / np.linalg.norm(H)
    return float(min(np.linalg.norm(H - H_gt), np.linalg.norm(H + H_gt)))


def main(d, out):
    res = {"tool": f"PoseLib {poselib.__version__} (Python bindings)"}
    res["p3p"] = minimal(d, "p3p", (lambda r: (np.array(r["bearings"]), np.array(r["points"])),
                                     lambda it: poselib.p3p(it[0], it[1])), abs_err)
    for name, fn in [("relpose5", poselib.relpose_5pt), ("relpose8", poselib.relpose_8pt)]:
        res[name] = minimal(d, name, (lambda r: (np.array(r["b1"]), np.array(r["b2"])),
                                      lambda it, fn=fn: fn(it[0], it[1])), pose_err)
    # No 4-point homography solver is bound in Python: one RANSAC iteration, no refinement.
    h_opt = {"max_iterations": 1, "min_iterations": 1, "max_reproj_error": 1e9}
    res["homography4"] = minimal(d, "homography4", (lambda r: (np.array(r["x1"]), np.array(r["x2"])),
                                                     lambda it: poselib.estimate_homography(it[0], it[1], h_opt, {"max_iterations": 0})[0]), h_err)
    for kind in ("abs", "rel"):
        for ratio in (10, 50, 80):
            cam, rows = load(d, f"ransac_{kind}_{ratio}")
            camera = poselib.Camera("PINHOLE", [cam["fx"], cam["fy"], cam["cx"], cam["cy"]], cam["width"], cam["height"])
            if kind == "abs":
                items = [(np.array(r["x"]), np.array(r["points"])) for r in rows]
                solve = lambda it: poselib.estimate_absolute_pose(it[0], it[1], camera,
                                                                  {**RANSAC, "max_reproj_error": 4.0}, {})[0]
            else:
                items = [(np.array(r["x1"]), np.array(r["x2"])) for r in rows]
                solve = lambda it: poselib.estimate_relative_pose(it[0], it[1], camera, camera,
                                                                  {**RANSAC, "max_epipolar_error": 2.0}, {})[0]
            # Seeded, so every timing pass solves the same problems the same way.
            t = timed(solve, items)
            ok = 0
            for it, r in zip(items, rows):
                pose = solve(it)
                ok += ransac_success(kind, pose.R, pose.t, np.array(r["R"]).reshape(3, 3), np.array(r["t"]))
            res[f"ransac_{kind}_{ratio}"] = {"time_us": t * 1e6, "success": ok / len(rows)}
    Path(out).write_text(json.dumps(res, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
