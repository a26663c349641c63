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
    cost_ratio = f"{r['final_cost'] / ours['final_cost']:.5f}" if ours else "-"
    time_ratio = f"{r['wall_s'] / ours['wall_s']:.2f}" if ours else "-"
    iters = "-" if r.get("iterations") is None else r["iterations"]
    print(f"| {f} | {loss} | {solver} | {r['initial_cost']:.8g} | {final} | {r['wall_s']:.4f} | {cost_ratio} | {time_ratio} | {iters} | {r['status']} |")
