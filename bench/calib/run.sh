#!/usr/bin/env bash
# Chessboard calibration benchmark: `markerless calibrate` against OpenCV's
# findChessboardCorners + cornerSubPix (half window 11, the tutorial's, and 7, the best of a
# sweep on these images; 30 it / 0.001) + calibrateCameraExtended (default
# flags: fx, fy, cx, cy, k1, k2, p1, p2, k3) on the same real images, one thread on each side.
# Sets: the 13 left and 13 right photos of OpenCV's stereo sample (9x6 inner corners, 640x480).
# No fisheye chessboard photos exist in ../shared/data, so cv2.fisheye is not compared here.
# Writes bench/calib/RESULTS.md. Usage: bench/calib/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=../shared/data/opencv_samples/chessboard_stereo_calib
OUT=bench/out/calib
mkdir -p "$OUT"
if [ ! -d "$DATA" ]; then
  echo "missing $DATA (the shared OpenCV sample data); nothing to benchmark" >&2
  exit 1
fi
. bench/venv.sh
bench_venv cv2,numpy opencv-python-headless numpy
cargo build --release -q -p markerless
BIN=target/release/markerless

{
  echo "# Chessboard calibration: markerless vs OpenCV"
  echo
  echo "Reproduce: \`bench/calib/run.sh\` ($(date -u +%Y-%m-%d), $(nproc) cores shared with other jobs;"
  echo "one thread each: \`RAYON_NUM_THREADS=1\`, \`cv2.setNumThreads(1)\`)."
  echo "OpenCV: findChessboardCorners (default flags) + cornerSubPix (winSize 11x11 as in OpenCV's tutorial, and 7x7;"
  echo "zeroZone -1, 30 it / 0.001)"
  echo "+ calibrateCameraExtended (default flags). markerless: \`markerless calibrate --board 9x6 --square 0.025\`."
  echo "Standard deviations: one sigma from the inverse Gauss-Newton information, both sides."
} > "$OUT/RESULTS.md"

for set in left right; do
  dir="$OUT/$set"
  rm -rf "$dir" && mkdir -p "$dir"
  cp "$DATA/$set"*.jpg "$dir/"
  RAYON_NUM_THREADS=1 "$BIN" calibrate --images "$dir" --board 9x6 --square 0.025 --out "$OUT/$set-camera.json" --json > "$OUT/$set-markerless.json"
  for win in 11 7; do
    "$PY" bench/calib/opencv_calib.py "$dir" 9 6 0.025 "$win" > "$OUT/$set-opencv-$win.json"
    "$PY" bench/calib/compare.py "$set (13 images, 640x480), OpenCV winSize $win" \
      "$OUT/$set-markerless.json" "$OUT/$set-opencv-$win.json" >> "$OUT/RESULTS.md"
  done
done
cat bench/calib/NOTES.md >> "$OUT/RESULTS.md"
cp "$OUT/RESULTS.md" bench/calib/RESULTS.md
cat bench/calib/RESULTS.md
