#!/usr/bin/env bash
# Mutation fuzzing of every input parser (camera.json, frames.csv, IMU logs, BAL, tracks.bin,
# scene.bin) for SECONDS each (default 600); not part of CI. Seed files come from a small
# simulated walk and the shared Dubrovnik BAL problem. Exits non-zero on the first panic or
# hang, with the input in $WORK/findings/.
#
#   bench/fuzz/run.sh [SECONDS] [SEED]
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-600}
seed=${2:-1}
work=${WORK:-$(mktemp -d)}
cargo build --release -p markerless --bin markerless --example fuzz_parsers
bin=target/release/markerless
if [ ! -f "$work/scene.bin" ]; then
    "$bin" simulate pile --seed 3 --width 240 --height 136 --seconds 16 --fps 10 --format mp4 --out "$work/walk"
    "$bin" reconstruct --video "$work/walk/video.mp4" --camera "$work/walk/camera.json" --out "$work/ws"
    cp "$work/walk/camera.json" "$work/walk/frames.csv" "$work/walk/imu.csv" "$work/"
    cp "$work/ws/tracks.bin" "$work/ws/sparse/scene.bin" "$work/"
    cp ../shared/data/bal/dubrovnik-3-7-pre.txt "$work/problem.txt"
fi
echo "fuzzing each parser for $seconds s (seed $seed); seeds and findings in $work"
target/release/examples/fuzz_parsers "$work" "$seconds" "$seed"
