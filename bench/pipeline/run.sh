#!/usr/bin/env bash
# Whole-pipeline accuracy on simulated piles: for each seed, `markerless simulate pile` writes a
# walk (video.mp4, imu.csv, frames.csv, gt.json), then `markerless volume` measures it from the
# video and the IMU log alone (frame times from the container, so the IMU-video offset is
# estimated), with the shipped visual-inertial scale; `markerless scale --scale-method integrate`
# gives the published baseline's scale on the same reconstruction. table.py scores scale,
# gravity, offset, volume and tracking against gt.json and writes bench/pipeline/RESULTS.md.
# Usage: bench/pipeline/run.sh [SEED...]   (default seeds 1 2 3 4 5)
set -euo pipefail
cd "$(dirname "$0")/../.."
SEEDS=${*:-1 2 3 4 5}
OUT=bench/out/pipeline
mkdir -p "$OUT"
. bench/venv.sh
bench_venv numpy numpy
cargo build --release -q
BIN=target/release/markerless
for seed in $SEEDS; do
  rec="$OUT/seed$seed/recording"
  [ -f "$rec/gt.json" ] || "$BIN" simulate pile --seed "$seed" --format mp4 --out "$rec" >/dev/null
  ws="$OUT/seed$seed/visual-inertial"
  if "$BIN" --json volume --video "$rec/video.mp4" --camera "$rec/camera.json" --imu "$rec/imu.csv" \
    --out "$ws" >"$ws.json" 2>"$ws.log"; then
    echo "seed $seed: $(tail -1 "$ws.log")"
  else
    echo "seed $seed failed: $(tail -1 "$ws.log")"
  fi
  # The published baseline's scale on the same reconstruction (its volume follows as s³).
  base="$OUT/seed$seed/integrate"
  rm -rf "$base" && mkdir -p "$base" && cp -r "$ws/sparse" "$ws/tracks.bin" "$base/" 2>/dev/null || true
  "$BIN" --json scale "$base" --imu "$rec/imu.csv" --scale-method integrate >"$base.json" 2>"$base.log" || true
done
"$VENV/bin/python" bench/pipeline/table.py "$OUT" $SEEDS >bench/pipeline/RESULTS.md
cat bench/pipeline/RESULTS.md
