#!/usr/bin/env bash
# Photo sets at camera resolution: `markerless reconstruct --images` without a camera file
# (focal from EXIF, focal + distortion refined by default, at most 8192 SIFT keypoints per
# photo, SIFT on photos shrunk to 3200 px) against COLMAP (pycolmap from PyPI, its defaults:
# EXIF focal, 8192 features, max image size 3200; one OPENCV camera, focal and distortion
# refined; exhaustive matching, incremental mapping), 2 threads on both sides, back to back.
# No ground truth: the models are compared with each other (bench/sfm/compare.py).
# Wall time, CPU time and peak memory of the whole process (/usr/bin/time).
# Writes bench/out/sfm_hires/summary.json. Usage: bench/sfm/photos_hires.sh [IMAGES_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=${1:-../shared/data/monstree_phone}
OUT=bench/out/sfm_hires
THREADS=2
mkdir -p "$OUT"
if [ ! -d "$DATA" ]; then
  echo "missing $DATA (the shared data); nothing to benchmark" >&2
  exit 1
fi
. bench/venv.sh
bench_venv pycolmap,numpy pycolmap numpy
cargo build --release -q -p markerless
BIN=target/release/markerless

rm -rf "$OUT/ours" "$OUT/colmap"
start=$(date +%s.%N)
RAYON_NUM_THREADS=$THREADS /usr/bin/time -f "%e %U %S %M" -o "$OUT/ours.time" "$BIN" --json reconstruct \
  --images "$DATA" --out "$OUT/ours" > "$OUT/ours.json" 2> "$OUT/ours.log" || true
end=$(date +%s.%N)
echo "$start $end" > "$OUT/ours.wall"
start=$(date +%s.%N)
/usr/bin/time -f "%e %U %S %M" -o "$OUT/colmap.time" "$PY" bench/sfm/colmap_photos.py "$DATA" exif "$OUT/colmap" \
  "$THREADS" exhaustive > "$OUT/colmap.json" 2> "$OUT/colmap.log" || true
end=$(date +%s.%N)
echo "$start $end" > "$OUT/colmap.wall"

(cd bench/sfm && "../../$PY" compare.py "../../$OUT/ours/sparse" "../../$OUT/colmap/sparse") > "$OUT/compare.json"
"$PY" - "$OUT" "$("$PY" -c 'import pycolmap; print(pycolmap.__version__)')" > "$OUT/summary.json" <<'PYEOF'
import json, sys
from pathlib import Path
out, version = Path(sys.argv[1]), sys.argv[2]
def timed(name):
    wall, user, system, rss_kb = open(out / f"{name}.time").read().split()[-4:]
    return {"wall_s": float(wall), "cpu_s": float(user) + float(system), "peak_rss_mb": int(rss_kb) / 1024}
ours, colmap = timed("ours"), timed("colmap")
try:
    stages_ours = json.load(open(out / "ours.json"))
except ValueError:
    stages_ours = {}
try:
    stages_colmap = json.load(open(out / "colmap.json"))
except ValueError:
    stages_colmap = {}
print(json.dumps({
    "pycolmap": version,
    "ours": ours, "colmap": colmap,
    "wall_ratio": ours["wall_s"] / colmap["wall_s"],
    "cpu_ratio": ours["cpu_s"] / colmap["cpu_s"],
    "memory_ratio": ours["peak_rss_mb"] / colmap["peak_rss_mb"],
    "ours_stages_s": stages_ours.get("timings_s"), "ours_initial_camera": stages_ours.get("initial_camera"),
    "ours_rmse_px": stages_ours.get("reprojection_rmse_px"),
    "colmap_stages_s": {k: stages_colmap.get(k) for k in ("features_s", "matching_s", "mapping_s")},
    "compare": json.load(open(out / "compare.json")),
}, indent=1))
PYEOF
cat "$OUT/summary.json"
