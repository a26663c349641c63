#!/usr/bin/env python3
"""Merges the Rust and PoseLib JSON summaries into bench/geom/RESULTS.md."""
import json
import platform
import sys
from pathlib import Path

ROWS = [
    ("p3p", "P3P (Lambda Twist), 3 bearings", "minimal"),
    ("relpose5", "5-point relative pose", "minimal"),
    ("relpose8", "8-point relative pose (E + cheirality)", "minimal"),
    ("homography4", "homography, 4 points (DLT)", "minimal"),
    ("ransac_abs_10", "RANSAC absolute pose, 10% outliers", "ransac"),
    ("ransac_abs_50", "RANSAC absolute pose, 50% outliers", "ransac"),
    ("ransac_abs_80", "RANSAC absolute pose, 80% outliers", "ransac"),
    ("ransac_rel_10", "RANSAC relative pose, 10% outliers", "ransac"),
    ("ransac_rel_50", "RANSAC relative pose, 50% outliers", "ransac"),
    ("ransac_rel_80", "RANSAC relative pose, 80% outliers", "ransac"),
]


def fmt_time(us):
    return f"{us:.2f} µs" if us < 1000 else f"{us / 1000:.2f} ms"


def main(rust_path, poselib_path, out_path, command):
    ours, peer = json.loads(Path(rust_path).read_text()), json.loads(Path(poselib_path).read_text())
    n_ransac = ours.get("ransac_problems", "?")
    lines = [
        "## Geometry solvers vs PoseLib (`crates/geom`)",
        "",
        f"Command: `{command}` (machine: {platform.machine()}, shared 2-core box; both sides solve the",
        "same generated problem files). Ratio = our time / PoseLib time (≤ 1.0 is the target).",
        "Times are CPU time of the calling thread (`/proc/thread-self/schedstat` for Rust,",
        "`time.thread_time()` for Python), so other jobs on the box do not inflate them: minimal",
        "solvers and RANSAC take the fastest of 5 timing passes over all problems of a row (2000",
        f"minimal problems; {n_ransac} seeded RANSAC problems), each pass at least 0.2 s of CPU.",
        f"Peer: {peer['tool']}; its per-solve times include the pybind11 call and numpy conversion,",
        "so minimal-solver ratios flatter us by that overhead (a few µs per call). RANSAC: same threshold",
        "(4 px absolute, 2 px epipolar), confidence 0.9999, 10–10000 iterations, 200 correspondences with",
        "1 px noise; success = rotation < 1° and centre < 0.1 m (absolute) / translation direction < 3°",
        "(relative). Minimal solvers: success = best solution error < 1e-4 (° or units), error = median.",
        "",
        "| problem | ours | PoseLib | ratio | ours success | PoseLib success | ours median err | PoseLib median err |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, label, kind in ROWS:
        a, b = ours[key], peer[key]
        ratio = a["time_us"] / b["time_us"]
        err = (f"{a['median_err']:.1e}", f"{b['median_err']:.1e}") if kind == "minimal" else ("–", "–")
        lines.append(
            f"| {label} | {fmt_time(a['time_us'])} | {fmt_time(b['time_us'])} | {ratio:.2f} | "
            f"{a['success'] * 100:.1f}% | {b['success'] * 100:.1f}% | {err[0]} | {err[1]} |"
        )
    misses = [label for key, label, _ in ROWS if ours[key]["time_us"] > peer[key]["time_us"]]
    lines += [
        "",
        "Misses of the ratio ≤ 1.0 target: " + (", ".join(misses) if misses else "none") + ".",
        "",
        "Notes. 5-point: Nistér's hidden-variable form (orthonormal null-space basis, elimination in",
        "his monomial order, `det B(z)` of degree 10), real roots isolated by Sturm sequences and",
        "bisection on Fujiwara's bound and refined by bracketed Newton steps, each root then polished",
        "by Gauss–Newton on the ten original cubic constraints (which keeps clustered roots accurate",
        "and rejects spurious ones), poses by an SVD-free decomposition of the exact E with one",
        "cheirality pass per rotation deciding ±t; no heap allocation inside the solve.",
        "Relative-pose RANSAC: local optimization starts from every minimal model that beats the",
        "best minimal model so far, and refits (at most two per local optimization) by LM on a",
        "truncated Sampson loss over the data within √5 τ; scoring stops as soon as a hypothesis",
        "cannot beat the best minimal model. As PoseLib does, a pair that triangulates behind either",
        "camera is no inlier of a pose (`RelativePoseEstimator::with_cheirality`, tested only for",
        "pairs within τ). When the iteration cap ends a run short of the confidence, the final polish",
        "adds an inner RANSAC (Chum et al. 2003, Lebeda et al. 2012): ten refits on random halves of",
        "the inliers (at most 35 pairs), each followed by the truncated refits, the best kept.",
        "Adaptive stopping is the textbook count (PoseLib multiplies it by 3), so at 10% and 50%",
        "outliers we draw about a third of PoseLib's samples. At 80% outliers both sides hit the",
        "10000-iteration cap: 40 inliers in 200 give an all-inlier 5-sample with probability 2.6e-4,",
        "about 2.6 per run. The outliers sit at random places in each problem (until 2026-12-22 they",
        "came first in all, so all 50 runs of a side drew one shared index sequence and a row was one",
        "draw: 62% ours vs 82% PoseLib's then). What a side makes of its few all-inlier samples",
        "decides the row: the truncated refits alone turned about a quarter of them into a pose",
        "within 1°/3°: rough 5-point models (1 px noise) stopped in nearby local minima, and a wrong",
        "pose's MSAC cost was often at or below that of the pose refined from the truth; the inner",
        "RANSAC and the cheirality test lift that share.",
    ]
    Path(out_path).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:5])
