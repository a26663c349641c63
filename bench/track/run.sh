#!/usr/bin/env bash
# KLT front-end benchmark: markerless (crates/track) against OpenCV's goodFeaturesToTrack +
# calcOpticalFlowPyrLK on the same frames with the same parameters (1100 corners, 21x21 window,
# 4 pyramid levels = OpenCV maxLevel 3, forward-backward check <= 1 px), one thread on each side,
# then all cores; plus endpoint error against exactly known warps of real images.
# Writes bench/track/RESULTS.md. Usage: bench/track/run.sh
# (env: REPS=3 repetitions, FRAMES=41). Our side is the ordinary release build (baseline x86-64,
# the tracker's AVX2 clone chosen at run time), as users run it.
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=../shared/data/opencv_samples
OUT=bench/out/track
REPS=${REPS:-3}
FRAMES=${FRAMES:-41}
mkdir -p "$OUT"

if [ ! -d "$DATA" ]; then
  echo "missing $DATA (the shared OpenCV sample data); nothing to benchmark" >&2
  exit 1
fi
. bench/venv.sh
bench_venv cv2,numpy opencv-python-headless numpy

# The first FRAMES frames of OpenCV's vtest.avi (768x576), grey, scaled to both sizes.
for size in 1920x1080 960x540; do
  dir="$OUT/frames_$size"
  if [ "$(ls "$dir" 2>/dev/null | wc -l)" -ne "$FRAMES" ]; then
    rm -rf "$dir" && mkdir -p "$dir"
    ffmpeg -v error -y -i "$DATA/video/vtest.avi" -frames:v "$FRAMES" \
      -vf "scale=${size/x/:}:flags=bicubic,format=gray" "$dir/%04d.png"
  fi
done

cargo build --release -q -p markerless-track --example bench_klt
BIN="${CARGO_TARGET_DIR:-target}/release/examples/bench_klt"
CORES=$(nproc)

: > "$OUT/speed.jsonl"
for rep in $(seq "$REPS"); do
  for size in 1920x1080 960x540; do
    "$BIN" speed --frames "$OUT/frames_$size" --threads 1 >> "$OUT/speed.jsonl"
    "$PY" bench/track/bench_opencv.py speed "$OUT/frames_$size" 1 >> "$OUT/speed.jsonl"
    "$BIN" speed --frames "$OUT/frames_$size" --threads "$CORES" >> "$OUT/speed.jsonl"
    "$PY" bench/track/bench_opencv.py speed "$OUT/frames_$size" "$CORES" >> "$OUT/speed.jsonl"
  done
done

pairs=()
for img in graf_homography/graf1.png leuven_essential/leuvenA.jpg basketball_flow/basketball1.png \
  rubberwhale_flow/rubberwhale1.png aloe_stereo/aloeL.jpg; do
  while read -r d; do pairs+=("$d"); done < <("$BIN" accuracy --image "$DATA/$img" --out "$OUT/accuracy")
done
"$PY" bench/track/bench_opencv.py accuracy "${pairs[@]}" > "$OUT/accuracy.jsonl"

"$PY" bench/track/bench_opencv.py report "$OUT/speed.jsonl" "$OUT/accuracy.jsonl" "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $CORES cores, load average $(cut -d' ' -f1-3 /proc/loadavg) when the report was written" \
  > bench/track/RESULTS.md
cat bench/track/RESULTS.md
