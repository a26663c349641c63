#!/usr/bin/env bash
# Features benchmark: markerless (crates/features) against OpenCV's SIFT_create / ORB_create /
# BFMatcher on the same images with the same (default) parameters: time per image at 1920×1080 and
# 960×540 (real photos resampled) on one thread and on all cores, matching time and correctness on
# exactly known warps of real images, and verified matches of Middlebury temple-ring neighbours
# against the true cameras.
# Writes bench/features/RESULTS.md. Usage: bench/features/run.sh
# (env: REPS=3 repetitions). Our side is the ordinary release build (what `cargo build --release`
# ships: baseline x86-64 with the hot kernels' AVX2 clones chosen at run time), as users run it.
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=../shared/data
OUT=bench/out/features
REPS=${REPS:-3}
mkdir -p "$OUT"

if [ ! -d "$DATA/opencv_samples" ] || [ ! -d "$DATA/middlebury_mview" ]; then
  echo "missing $DATA/opencv_samples or $DATA/middlebury_mview (the shared data); nothing to benchmark" >&2
  exit 1
fi
. bench/venv.sh
bench_venv cv2,numpy opencv-python-headless numpy

cargo build --release -q -p markerless-features --example bench_features
BIN="${CARGO_TARGET_DIR:-target}/release/examples/bench_features"
CORES=$(nproc)

# The largest photos of the shared data, resampled to the benchmark sizes, each with a known
# homography warp.
"$BIN" sizes "$OUT/sizes" "$DATA/opencv_samples/aloe_stereo/aloeL.jpg" "$DATA/opencv_samples/graf_homography/graf1.png" \
  "$DATA/opencv_samples/leuven_essential/leuvenA.jpg" > "$OUT/sizes.jsonl"

: > "$OUT/speed.jsonl"
for threads in 1 "$CORES"; do
  "$BIN" speed "$threads" "$REPS" "$OUT/sizes.jsonl" >> "$OUT/speed.jsonl"
  "$PY" bench/features/bench_opencv.py speed "$threads" "$REPS" "$OUT/sizes.jsonl" >> "$OUT/speed.jsonl"
done

"$BIN" warps "$OUT/warps" "$DATA/opencv_samples/graf_homography/graf1.png" "$DATA/opencv_samples/leuven_essential/leuvenA.jpg" \
  "$DATA/opencv_samples/rubberwhale_flow/rubberwhale1.png" > "$OUT/manifest.jsonl"
cat "$OUT/sizes.jsonl" >> "$OUT/manifest.jsonl"
"$BIN" accuracy "$OUT/manifest.jsonl" > "$OUT/accuracy.jsonl"
"$PY" bench/features/bench_opencv.py accuracy "$OUT/manifest.jsonl" >> "$OUT/accuracy.jsonl"

PAR="$DATA/middlebury_mview/templeSparseRing/templeSR_par.txt"
"$BIN" ring "$PAR" > "$OUT/ring.jsonl"
"$PY" bench/features/bench_opencv.py ring "$PAR" >> "$OUT/ring.jsonl"

MV=$DATA/middlebury_mview
DB=("$MV"/templeSparseRing/templeSR00{02..16}.png "$MV"/dinoSparseRing/dinoSR00{01..16}.png)
: > "$OUT/search.jsonl"
for checks in 32 128; do
  "$BIN" search "$checks" "$MV/templeSparseRing/templeSR0001.png" "${DB[@]}" >> "$OUT/search.jsonl"
  "$PY" bench/features/bench_opencv.py search "$checks" "$MV/templeSparseRing/templeSR0001.png" "${DB[@]}" >> "$OUT/search.jsonl"
done

"$PY" bench/features/bench_opencv.py report "$OUT/speed.jsonl" "$OUT/accuracy.jsonl" "$OUT/ring.jsonl" "$OUT/search.jsonl" \
  "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $CORES cores, load average $(cut -d' ' -f1-3 /proc/loadavg) when the report was written" \
  > bench/features/RESULTS.md
cat bench/features/RESULTS.md
