#!/usr/bin/env bash
# Structure from motion on video: `markerless reconstruct --video --all-frames` (KLT tracks,
# keyframes, the sequential mapper with loop closure, then every other frame by P3P) against COLMAP (pycolmap from PyPI: SIFT, sequential
# matching, incremental mapping) on the simulated walk around a pile, with the simulator's exact
# intrinsics (fixed PINHOLE) on both sides, 2 threads. COLMAP gets every STEP-th frame of the same
# video as PNG (all 600 would take it several times longer; the PNG extraction is not counted).
# Both models are scored by bench/pipeline/poses.py against gt.json. Writes bench/sfm/VIDEO.md.
# Usage: bench/sfm/video.sh (env: SEED=1, STEP=3, REPS=2)
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=bench/out/sfm_video
SEED=${SEED:-1}
STEP=${STEP:-3}
REPS=${REPS:-2}
THREADS=2
mkdir -p "$OUT"

. bench/venv.sh
bench_venv pycolmap,numpy pycolmap numpy
command -v ffmpeg > /dev/null || { echo "ffmpeg is needed to extract the frames for COLMAP (apt-get install ffmpeg)" >&2; exit 1; }

cargo build --release -q -p markerless
BIN=target/release/markerless

REC="$OUT/recording_seed$SEED"
if [ ! -f "$REC/video.mp4" ]; then
  "$BIN" simulate pile --seed "$SEED" --format mp4 --out "$REC" > /dev/null
fi
INTRINSICS=$("$PY" -c "import json,sys; c=json.load(open(sys.argv[1])); print(f\"{c['fx']},{c['fy']},{c['cx']},{c['cy']}\")" "$REC/camera.json")
FRAMES="$OUT/frames_step$STEP"
if [ ! -d "$FRAMES" ]; then
  rm -rf "$OUT/frames_all"
  mkdir -p "$OUT/frames_all" "$FRAMES"
  ffmpeg -loglevel error -i "$REC/video.mp4" -start_number 0 "$OUT/frames_all/%06d.png"
  for f in "$OUT"/frames_all/*.png; do
    n=$((10#$(basename "$f" .png)))
    if [ $((n % STEP)) -eq 0 ]; then mv "$f" "$FRAMES/"; fi
  done
  rm -rf "$OUT/frames_all"
fi

: > "$OUT/runs.jsonl"
for rep in $(seq "$REPS"); do
  rm -rf "$OUT/ours"
  start=$(date +%s.%N)
  RAYON_NUM_THREADS=$THREADS /usr/bin/time -f "%U %S" -o "$OUT/cpu.txt" "$BIN" --json reconstruct --video "$REC/video.mp4" \
    --camera "$REC/camera.json" --out "$OUT/ours" --all-frames > "$OUT/ours.json" 2> "$OUT/ours.log"
  end=$(date +%s.%N)
  "$PY" - "$OUT/ours.json" "$start" "$end" "$OUT/cpu.txt" "$REC/frames.csv" >> "$OUT/runs.jsonl" <<'PYEOF'
import json, sys
path, start, end, cpu, frames = sys.argv[1:]
s = json.load(open(path))
user, system = open(cpu).read().split()[-2:]
print(json.dumps({"tool": "ours", "total_s": float(end) - float(start), "cpu_s": float(user) + float(system),
                  "mapping_s": s["timings_s"]["sfm"], "keyframes": s["keyframes"],
                  "registered": s["registered_frames"] + s["non_keyframes_registered"],
                  "input": len(open(frames).read().splitlines()) - 1, "rmse_px": s["reprojection_rmse_px"]}))
PYEOF
  start=$(date +%s.%N)
  /usr/bin/time -f "%U %S" -o "$OUT/cpu.txt" "$PY" bench/sfm/colmap_photos.py "$FRAMES" "$INTRINSICS" "$OUT/colmap" \
    "$THREADS" sequential > "$OUT/colmap.json" 2> "$OUT/colmap.log"
  end=$(date +%s.%N)
  "$PY" - "$OUT/colmap.json" "$start" "$end" "$OUT/cpu.txt" "$OUT/colmap/sparse" "$FRAMES" >> "$OUT/runs.jsonl" <<'PYEOF'
import json, sys
from pathlib import Path
sys.path.insert(0, "bench/sfm")
import evaluate
path, start, end, cpu, sparse, frames = sys.argv[1:]
s = json.load(open(path))
user, system = open(cpu).read().split()[-2:]
cams, images, points = evaluate.read_model(Path(sparse))
sq = n = 0
for r, t, cam, obs in images.values():
    fx, fy, cx, cy = cams[cam]
    for x, y, pid in obs:
        p = r @ points[pid][0] + t
        sq += (fx * p[0] / p[2] + cx - x) ** 2 + (fy * p[1] / p[2] + cy - y) ** 2
        n += 1
print(json.dumps({"tool": "colmap", "total_s": float(end) - float(start), "cpu_s": float(user) + float(system),
                  "mapping_s": s["mapping_s"], "registered": len(images),
                  "input": len(list(Path(frames).glob("*.png"))), "rmse_px": (sq / n) ** 0.5 if n else None,
                  "models": s["models"]}))
PYEOF
done
"$PY" bench/pipeline/poses.py "$OUT/ours/sparse" "$REC/gt.json" > "$OUT/poses_ours.json"
"$PY" bench/pipeline/poses.py "$OUT/colmap/sparse" "$REC/gt.json" > "$OUT/poses_colmap.json"

"$PY" - "$OUT" "$SEED" "$STEP" "$("$PY" -c 'import pycolmap; print(pycolmap.__version__)')" \
  "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)" \
  > bench/sfm/VIDEO.md <<'PYEOF'
import json, sys
from pathlib import Path
out, seed, step, version, machine = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
runs = [json.loads(l) for l in (out / "runs.jsonl").read_text().splitlines() if l.strip()]
best = {t: min((r for r in runs if r["tool"] == t), key=lambda r: r["total_s"]) for t in ("ours", "colmap")}
cpu = {t: min(r["cpu_s"] for r in runs if r["tool"] == t) for t in ("ours", "colmap")}
mapping = {t: min(r["mapping_s"] for r in runs if r["tool"] == t) for t in ("ours", "colmap")}
poses = {t: json.loads((out / f"poses_{t}.json").read_text()) for t in ("ours", "colmap")}
o, c = best["ours"], best["colmap"]
po, pc = poses["ours"], poses["colmap"]
f = lambda v, d=3: "–" if v is None else f"{v:.{d}f}"
ratio = lambda a, b: f"{a / b:.2f}"
print("# Video structure from motion: markerless vs COLMAP\n")
print(f"Machine: {machine} when the report was written. Reproduce: `bench/sfm/video.sh` (SEED={seed},")
print(f"STEP={step}; builds `markerless` in release, installs `pycolmap` {version} from PyPI in `bench/.venv`).\n")
print(f"The simulated 20 s walk around a pile (`markerless simulate pile --seed {seed}`, 960×540, 30 fps,")
print("600 frames) with the simulator's exact intrinsics as a fixed PINHOLE camera on both sides, 2")
print("threads. Ours: `markerless reconstruct --video --all-frames` on the MP4 (decoding, KLT tracking,")
print("keyframes, sequential mapping with loop closure, then every other frame registered by P3P against")
print(f"the model). COLMAP: one frame in {step} as PNG (extraction not")
print("counted), SIFT, sequential matching (overlap 10, quadratic; no vocabulary-tree loop detection),")
print("incremental mapping. Both models are scored by `bench/pipeline/poses.py` against the simulator's")
print("poses over every registered frame: Sim(3) alignment of the camera centres, centre error as % of the trajectory")
print(f"length, rotation error after the alignment. Times are the fastest of {len(runs) // 2} back-to-back runs.\n")
print("| metric | ours | COLMAP | ours / COLMAP |")
print("|---|---|---|---|")
print(f"| frames in / registered | {o['input']} / {o['registered']} ({o['keyframes']} keyframes mapped) | {c['input']} / {c['registered']} | |")
print(f"| reprojection RMSE over every observation, px | {f(o['rmse_px'])} | {f(c['rmse_px'])} | {ratio(o['rmse_px'], c['rmse_px'])} |")
print(f"| centre error median / max, % of trajectory | {f(po['centre_err_pct_median'])} / {f(po['centre_err_pct_max'])} | {f(pc['centre_err_pct_median'])} / {f(pc['centre_err_pct_max'])} | {ratio(po['centre_err_pct_median'], pc['centre_err_pct_median'])} |")
print(f"| rotation error median / max, ° | {f(po['rotation_err_deg_median'])} / {f(po['rotation_err_deg_max'])} | {f(pc['rotation_err_deg_median'])} / {f(pc['rotation_err_deg_max'])} | {ratio(po['rotation_err_deg_median'], pc['rotation_err_deg_median'])} |")
print(f"| scale drift first → last third, % | {f(po['scale_drift_pct'])} | {f(pc['scale_drift_pct'])} | |")
print(f"| wall time, whole run, s | {f(o['total_s'], 1)} | {f(c['total_s'], 1)} | **{ratio(o['total_s'], c['total_s'])}** |")
print(f"| CPU time (user + system), whole run, s | {f(cpu['ours'], 1)} | {f(cpu['colmap'], 1)} | **{ratio(cpu['ours'], cpu['colmap'])}** |")
print(f"| wall time, mapping alone, s | {f(mapping['ours'], 1)} | {f(mapping['colmap'], 1)} | {ratio(mapping['ours'], mapping['colmap'])} |")
PYEOF
cat bench/sfm/VIDEO.md
