#!/usr/bin/env bash
# Structure from motion on unordered photos: `markerless reconstruct --images` against COLMAP
# (pycolmap from PyPI) on the Middlebury temple and dino rings, same photos, same intrinsics
# (PINHOLE, fixed), exhaustive matching, incremental mapping, 2 threads on both sides.
# Scores both models with one evaluator (bench/sfm/evaluate.py) against the published cameras.
# Wall time and CPU time (user + system of the whole process, /usr/bin/time) per run.
# Writes bench/sfm/RESULTS.md. Usage: bench/sfm/run.sh (env: REPS=3 repetitions)
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=../shared/data/middlebury_mview
OUT=bench/out/sfm
REPS=${REPS:-3}
THREADS=2
mkdir -p "$OUT"

if [ ! -d "$DATA" ]; then
  echo "missing $DATA (the shared data); nothing to benchmark" >&2
  exit 1
fi
. bench/venv.sh
bench_venv pycolmap,numpy pycolmap numpy

# The ordinary release build (`-C target-cpu=native` measured no faster on this input).
cargo build --release -q -p markerless
BIN=target/release/markerless

: > "$OUT/runs.jsonl"
for set in templeSparseRing/templeSR dinoSparseRing/dinoSR; do
  dir="$DATA/$(dirname "$set")"
  par="$DATA/${set}_par.txt"
  name=$(basename "$(dirname "$set")")
  # camera.json from the published K (identical for every photo of a ring).
  awk 'NR==2 {printf "{\"model\": \"pinhole\", \"calibrated\": true, \"width\": 640, \"height\": 480, \"fx\": %s, \"fy\": %s, \"cx\": %s, \"cy\": %s}\n", $2, $6, $4, $7}' \
    "$par" > "$OUT/$name.camera.json"
  intrinsics=$(awk 'NR==2 {printf "%s,%s,%s,%s", $2, $6, $4, $7}' "$par")
  for rep in $(seq "$REPS"); do
    # Ours, then COLMAP, back to back.
    rm -rf "$OUT/ours_$name"
    start=$(date +%s.%N)
    RAYON_NUM_THREADS=$THREADS /usr/bin/time -f "%U %S" -o "$OUT/cpu.txt" "$BIN" --json reconstruct --images "$dir" --camera "$OUT/$name.camera.json" \
      --out "$OUT/ours_$name" > "$OUT/ours_$name.json" 2> "$OUT/ours_$name.log" || true
    end=$(date +%s.%N)
    "$PY" - "$OUT/ours_$name.json" "$start" "$end" "$name" "$rep" "$OUT/cpu.txt" >> "$OUT/runs.jsonl" <<'PYEOF'
import json, sys
path, start, end, name, rep, cpu = sys.argv[1:]
try:
    s = json.load(open(path))
    t = s["timings_s"]
    mapping = t["sfm"]
except (ValueError, KeyError):
    mapping = None
user, system = open(cpu).read().split()[-2:]
print(json.dumps({"tool": "ours", "set": name, "rep": int(rep), "total_s": float(end) - float(start),
                  "cpu_s": float(user) + float(system), "mapping_s": mapping}))
PYEOF
    start=$(date +%s.%N)
    /usr/bin/time -f "%U %S" -o "$OUT/cpu.txt" "$PY" bench/sfm/colmap_photos.py "$dir" "$intrinsics" "$OUT/colmap_$name" \
      "$THREADS" exhaustive > "$OUT/colmap_$name.json" 2> "$OUT/colmap_$name.log" || true
    end=$(date +%s.%N)
    "$PY" - "$OUT/colmap_$name.json" "$start" "$end" "$name" "$rep" "$OUT/cpu.txt" >> "$OUT/runs.jsonl" <<'PYEOF'
import json, sys
path, start, end, name, rep, cpu = sys.argv[1:]
try:
    mapping = json.load(open(path))["mapping_s"]
except (ValueError, KeyError):
    mapping = None
user, system = open(cpu).read().split()[-2:]
print(json.dumps({"tool": "colmap", "set": name, "rep": int(rep), "total_s": float(end) - float(start),
                  "cpu_s": float(user) + float(system), "mapping_s": mapping}))
PYEOF
  done
  "$PY" bench/sfm/evaluate.py "$OUT/ours_$name/sparse" "$par" "$OUT/colmap_$name/sparse" > "$OUT/eval_ours_$name.json"
  "$PY" bench/sfm/evaluate.py "$OUT/colmap_$name/sparse" "$par" "$OUT/ours_$name/sparse" > "$OUT/eval_colmap_$name.json"
done

"$PY" bench/sfm/table.py "$OUT" "$("$PY" -c 'import pycolmap; print(pycolmap.__version__)')" \
  "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg) when the report was written" \
  > bench/sfm/RESULTS.md
cat bench/sfm/RESULTS.md
