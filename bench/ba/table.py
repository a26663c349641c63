"""Turns bench/out/ba/results.jsonl into the markdown table of bench/ba/RESULTS.md."""
import json
import os
import sys

rows = [json.loads(line) for line in open(sys.argv[1]) if line.strip()]
best = {}
for r in rows:
    cost = r["summary"]["final_cost"] if "summary" in r else r["final_cost"]
    iters = r["summary"]["iterations"] if "summary" in r else r["iterations"] - 1  # Ceres counts iteration 0
    key = (os.path.basename(r["file"]), r["loss"], r["solver"])
    prev = best.get(key)
    if prev is None or r["wall_s"] < prev[0]:
        best[key] = (r["wall_s"], cost, iters)

print("| problem | loss | pair | ours cost | Ceres cost | cost ratio | ours s | Ceres s | time ratio | iters (ours/Ceres) |")
print("|---|---|---|---|---|---|---|---|---|---|")
for (f, loss, solver) in sorted(best):
    if not solver.startswith("ours"):
        continue
    peer = "ceres_sparse_schur" if solver == "ours_auto" else "ceres_iterative_schur"
    if (f, loss, peer) not in best:
        continue
    o, c = best[(f, loss, solver)], best[(f, loss, peer)]
    pair = "direct (ours dense Schur vs SPARSE_SCHUR)" if solver == "ours_auto" else "ITERATIVE_SCHUR"
    print(f"| {f} | {loss} | {pair} | {o[1]:.6g} | {c[1]:.6g} | {o[1] / c[1]:.5f} | {o[0]:.4f} | {c[0]:.4f} | {o[0] / c[0]:.3f} | {o[2]}/{c[2]} |")
