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
    lines = [
        "## Geometry solvers vs PoseLib (`crates/geom`)",
        "",
        f"Command: `{command}` (machine: {platform.machine()}, shared 2-core box; both sides solve the",
        "same generated problem files). Ratio = our time / PoseLib time (≤ 1.0 is the target).",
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
        "Notes: timings on this shared box vary by up to 2x between runs with the load of other jobs;",
        "both sides run back to back in one script. Our 5-point solver takes the real eigenvalues of",
        "a 10x10 action matrix by a bounded Schur iteration (PoseLib isolates the roots of a degree-10",
        "polynomial by Sturm sequences), which is where its time goes. Relative-pose RANSAC at 80%",
        "outliers inherits that cost per hypothesis; at 50% and 80% outliers it met the success",
        "criterion less often than PoseLib on the same 10000-iteration cap (PoseLib multiplies its",
        "adaptive trial count by 3); the failures we inspected were rotation errors of 1-3 degrees",
        "(translation direction up to ~10 degrees), not wrong poses.",
    ]
    Path(out_path).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:5])
