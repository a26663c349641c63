"""Turns bench/out/ba/rust_peers.jsonl into bench/ba/RUST_PEERS.md (fastest run per configuration)."""
import json
import os
import platform
import sys
import time

rows = [json.loads(line) for line in open(sys.argv[1]) if line.strip()]
command = sys.argv[2]
best, errors = {}, {}
for r in rows:
    key = (os.path.basename(r["file"]), r["loss"], r["solver"])
    if "error" in r:
        errors[key] = r["error"]
        continue
    if key not in best or r["wall_s"] < best[key]["wall_s"]:
        best[key] = r

print("# Bundle adjustment: markerless vs the Rust solvers, run on the BAL problems\n")
print(f"Command: `{command}` (MAX_ITERATIONS THREADS REPEATS).")
print(f"Generated {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {os.cpu_count()} cores"
      f" ({platform.machine()}), load average {os.getloadavg()[0]:.1f} at the end.\n")
print("Costs are ½Σρ(‖r‖²) in px², all evaluated by the same BAL cost (no cheirality test) at each"
      " solver's start and end; a solver's own reported final cost is in brackets where it"
      " differs by more than 1e-6 relative (apex-solver's BAL camera zeroes the residuals of"
      " points behind the camera). Time = fastest wall time of building + solving (file reading excluded).\n")
print("How each peer runs: apex_explicit / apex_implicit eliminate the points like ours (explicit"
      " sparse Schur complement + Cholesky, or implicit Schur + PCG). tiny-solver and factrs have no"
      " Schur complement and no way to mark points for elimination: both factor the full normal"
      " equations JᵀJ (cameras and points together) with faer's sparse Cholesky, on autodiff"
      " residuals (the harness's one BAL reprojection function, `bal::reprojection`). All four have"
      " a Huber loss, so every configuration runs. tiny-solver's `optimize` returns only the"
      " parameters, so its iteration count and stop reason are not known (\"-\", \"returned\")."
      " factrs's `optimize` discards the values when a step fails (no decrease before its damping"
      " limit 1e5); the harness calls its `step` in a loop instead, keeps the last accepted values"
      " and reports FailedToStep. factrs's LM starts at damping 1e-10 (not settable) and"
      " linearises its factors on one thread; the others start at Ceres's 1e-4. dubrovnik-3-7 has"
      " 38 residuals for 48 parameters (41 beyond the 7-dof similarity gauge), so its minimum cost"
      " is 0: an almost undamped LM can reach it within 50 steps, while Ceres's trust-region"
      " schedule (Ceres, ours, tiny-solver) is still at 0.01 px² after 50 steps.\n")
print("| problem | loss | solver | initial cost | final cost | time s | cost ratio to ours | time ratio to ours | iterations | status |")
print("|---|---|---|---|---|---|---|---|---|---|")
for key in sorted(set(best) | set(errors)):
    f, loss, solver = key
    ours = best.get((f, loss, "ours"))
    if key in errors:
        print(f"| {f} | {loss} | {solver} | - | - | - | - | - | - | FAILED: {errors[key]} |")
        continue
    r = best[key]
    own = r.get("final_cost_own")
    final = f"{r['final_cost']:.8g}"
    if own is not None and abs(own - r["final_cost"]) > 1e-6 * abs(r["final_cost"]):
        final += f" [{own:.8g}]"
    ratio = r["final_cost"] / ours["final_cost"] if ours else None
    cost_ratio = "-" if ratio is None else f"{ratio:.5f}" if ratio >= 1e-3 else f"{ratio:.1e}"
    time_ratio = f"{r['wall_s'] / ours['wall_s']:.2f}" if ours else "-"
    iters = "-" if r.get("iterations") is None else r["iterations"]
    print(f"| {f} | {loss} | {solver} | {r['initial_cost']:.8g} | {final} | {r['wall_s']:.4f} | {cost_ratio} | {time_ratio} | {iters} | {r['status']} |")
