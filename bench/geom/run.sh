#!/usr/bin/env bash
# Geometry solver benchmark against PoseLib: generates problems, solves them with
# markerless-geom (release build) and PoseLib (Python bindings), writes bench/geom/RESULTS.md.
# Usage: bench/geom/run.sh [--smoke]   (--smoke: tiny problem sets, no table, for CI)
set -euo pipefail
cd "$(dirname "$0")/../.."
SMOKE="${1:-}"
OUT=bench/out/geom
. bench/venv.sh
bench_venv poselib,numpy numpy poselib
mkdir -p "$OUT"
if [ "$SMOKE" = "--smoke" ]; then
  "$VENV/bin/python" bench/geom/gen_problems.py "$OUT" 40
  cargo run -q --release -p markerless-geom --example bench_solvers -- "$OUT" "$OUT/rust.json" --smoke
  echo "geom bench smoke run ok"
  exit 0
fi
"$VENV/bin/python" bench/geom/gen_problems.py "$OUT" 2000
cargo run -q --release -p markerless-geom --example bench_solvers -- "$OUT" "$OUT/rust.json"
(cd bench/geom && ../.venv/bin/python poselib_bench.py ../out/geom ../out/geom/poselib.json)
"$VENV/bin/python" bench/geom/table.py "$OUT/rust.json" "$OUT/poselib.json" bench/geom/RESULTS.md "bench/geom/run.sh"
