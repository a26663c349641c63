"""Writes bench/sfm/RESULTS.md from bench/out/sfm (runs.jsonl and eval_*.json).

Usage: table.py OUT_DIR PYCOLMAP_VERSION MACHINE
"""
import json
import sys
from pathlib import Path


def fmt(v, digits=3):
    return "–" if v is None else f"{v:.{digits}f}"


def ratio(a, b):
    return "–" if a is None or b in (None, 0) else f"{a / b:.2f}"


def main():
    out, version, machine = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
    runs = [json.loads(l) for l in (out / "runs.jsonl").read_text().splitlines() if l.strip()]
    sets = sorted({r["set"] for r in runs}, key=lambda s: (not s.startswith("temple"), s))
    reps = max(r["rep"] for r in runs)
    print("# Photo-set structure from motion: markerless vs COLMAP\n")
    print(f"Machine: {machine}. Reproduce: `bench/sfm/run.sh` (builds `markerless` in release,")
    print(f"installs `pycolmap` {version} from PyPI in `bench/.venv`).\n")
    print("Both sides get the same 16 photos of a Middlebury ring and the published intrinsics as a fixed")
    print("PINHOLE camera; SIFT on the CPU, exhaustive matching (ratio 0.8, mutual check) with geometric")
    print("verification, incremental mapping, 2 threads. COLMAP runs its defaults otherwise (focal, principal")
    print("point and distortion refinement off). Wall and CPU times (user + system over all threads, from")
    print(f"`/usr/bin/time`) are the fastest of {reps} back-to-back repetitions; \"mapping\" is the incremental")
    print("mapping stage alone. The cores are shared with other jobs, so wall times vary with the load; the")
    print("CPU times vary less. One evaluator")
    print("(`bench/sfm/evaluate.py`) scores both exported COLMAP text models against the published cameras:")
    print("rotation error and camera-centre error after a Sim(3) alignment of the registered centres (as a")
    print("fraction of the ring's diameter, about 1.2 m), reprojection RMSE over every observation. The")
    print("\"both registered\" rows score each tool on the photos both registered, aligned on those alone")
    print("(a model of more photos is otherwise aligned over all of them, its weakest included).\n")
    for s in sets:
        ev = {t: json.loads((out / f"eval_{t}_{s}.json").read_text()) for t in ("ours", "colmap")}
        best = {}
        for t in ("ours", "colmap"):
            mine = [r for r in runs if r["set"] == s and r["tool"] == t]
            best[t] = (min(r["total_s"] for r in mine),
                       min((r["mapping_s"] for r in mine if r["mapping_s"] is not None), default=None),
                       min((r["cpu_s"] for r in mine if r.get("cpu_s") is not None), default=None))
        o, c = ev["ours"], ev["colmap"]
        common = sorted(set(o["common"]) & set(c["common"]))
        def mean_on(e, key):
            return sum(e["common"][n][key] for n in common) / len(common) if common else None
        pct = lambda v: None if v is None else 100 * v
        print(f"## {s}\n")
        print("| metric | ours | COLMAP | ours / COLMAP |")
        print("|---|---|---|---|")
        print(f"| photos registered (of {o['photos']}) | {o['registered']} | {c['registered']} | |")
        print(f"| 3D points | {o['points']} | {c['points']} | |")
        print(f"| mean track length | {fmt(o['mean_track_length'], 2)} | {fmt(c['mean_track_length'], 2)} | |")
        print(f"| reprojection RMSE, px | {fmt(o['rmse_px'])} | {fmt(c['rmse_px'])} | {ratio(o['rmse_px'], c['rmse_px'])} |")
        print(f"| rotation error mean / max, ° (own registered photos) | {fmt(o['rotation_deg_mean'])} / {fmt(o['rotation_deg_max'])} | {fmt(c['rotation_deg_mean'])} / {fmt(c['rotation_deg_max'])} | {ratio(o['rotation_deg_mean'], c['rotation_deg_mean'])} |")
        print(f"| centre error mean / max, % of ring (own registered photos) | {fmt(pct(o['centre_frac_mean']))} / {fmt(pct(o['centre_frac_max']))} | {fmt(pct(c['centre_frac_mean']))} / {fmt(pct(c['centre_frac_max']))} | {ratio(o['centre_frac_mean'], c['centre_frac_mean'])} |")
        print(f"| rotation error mean, ° ({len(common)} photos both registered, aligned on them) | {fmt(mean_on(o, 'rotation_deg'))} | {fmt(mean_on(c, 'rotation_deg'))} | {ratio(mean_on(o, 'rotation_deg'), mean_on(c, 'rotation_deg'))} |")
        print(f"| centre error mean, % of ring ({len(common)} photos both registered, aligned on them) | {fmt(pct(mean_on(o, 'centre_frac')))} | {fmt(pct(mean_on(c, 'centre_frac')))} | {ratio(mean_on(o, 'centre_frac'), mean_on(c, 'centre_frac'))} |")
        print(f"| wall time, whole run, s | {fmt(best['ours'][0], 2)} | {fmt(best['colmap'][0], 2)} | **{ratio(best['ours'][0], best['colmap'][0])}** |")
        print(f"| CPU time (user + system), whole run, s | {fmt(best['ours'][2], 2)} | {fmt(best['colmap'][2], 2)} | **{ratio(best['ours'][2], best['colmap'][2])}** |")
        print(f"| wall time, mapping alone, s | {fmt(best['ours'][1], 2)} | {fmt(best['colmap'][1], 2)} | **{ratio(best['ours'][1], best['colmap'][1])}** |")
        print()
        names = sorted(set(o["per_photo"]) | set(c["per_photo"]) | set())
        if names:
            print("<details><summary>per photo: rotation error °, centre error % of ring (ours | COLMAP)</summary>\n")
            print("| photo | rotation ours | rotation COLMAP | centre ours | centre COLMAP |")
            print("|---|---|---|---|---|")
            for n in names:
                po, pc = o["per_photo"].get(n), c["per_photo"].get(n)
                g = lambda p, k, f=1: "not registered" if p is None else fmt(f * p[k])
                print(f"| {n} | {g(po, 'rotation_deg')} | {g(pc, 'rotation_deg')} | {g(po, 'centre_frac', 100)} | {g(pc, 'centre_frac', 100)} |")
            print("\n</details>\n")


if __name__ == "__main__":
    main()
