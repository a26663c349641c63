#!/usr/bin/env bash
# Mutation fuzzing of every input parser (camera.json, frames.csv, IMU logs, BAL, tracks.bin,
# scene.bin, the studio map's map.json and map.bin) for SECONDS each (default 600); not part of
# CI. Seed files come from a small simulated walk, the shared Dubrovnik BAL problem and the map
# learned from a small simulated studio. Exits non-zero on the first panic or hang, with the
# input in $WORK/findings/. TARGETS (comma-separated parser names, e.g. map.json,map.bin) runs
# only those.
#
#   bench/fuzz/run.sh [SECONDS] [SEED] [TARGETS]
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-600}
seed=${2:-1}
targets=${3:-}
work=${WORK:-$(mktemp -d)}
cargo build --release -p markerless --bin markerless --example fuzz_parsers
out=${CARGO_TARGET_DIR:-target}/release
bin=$out/markerless
if [ ! -f "$work/scene.bin" ]; then
    "$bin" simulate pile --seed 3 --width 240 --height 136 --seconds 16 --fps 10 --format mp4 --out "$work/walk"
    "$bin" reconstruct --video "$work/walk/video.mp4" --camera "$work/walk/camera.json" --out "$work/ws"
    cp "$work/walk/camera.json" "$work/walk/frames.csv" "$work/walk/imu.csv" "$work/"
    cp "$work/ws/tracks.bin" "$work/ws/sparse/scene.bin" "$work/"
    cp ../shared/data/bal/dubrovnik-3-7-pre.txt "$work/problem.txt"
fi
if [ ! -f "$work/map.bin" ]; then
    "$bin" simulate studio --seed 2 --width 480 --height 270 --fisheye-size 256 --learn-seconds 8 \
        --show-seconds 2.5 --shadow-resolution 128 --out "$work/studio"
    learn="$work/studio/learn"
    "$bin" learn --tv "$learn/tv.mp4" --tv-camera "$work/studio/tv.json" --tv-frames "$learn/tv_frames.csv" \
        --fisheye "$learn/fisheye.mp4" --fisheye-camera "$work/studio/fisheye.json" \
        --fisheye-frames "$learn/fisheye_frames.csv" --out "$work/map"
    cp "$work/map/map.json" "$work/map/map.bin" "$work/"
fi
echo "fuzzing ${targets:-each parser} for $seconds s each (seed $seed); seeds and findings in $work"
"$out/examples/fuzz_parsers" "$work" "$seconds" "$seed" ${targets:+"$targets"}
