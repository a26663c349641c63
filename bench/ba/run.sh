#!/usr/bin/env bash
# Side-by-side bundle adjustment benchmark: markerless-optim vs Ceres Solver (Debian's
# libceres-dev) on every BAL problem in ../shared/data/bal, same initial values, loss,
# iteration budget and thread count. Each configuration runs REPEATS times, alternating the
# two solvers; the table reports the fastest wall time of each (problem construction + solve,
# file reading excluded) and the final cost ½Σρ(‖r‖²).
#
# Usage: bench/ba/run.sh [MAX_ITERATIONS=50] [THREADS=2] [REPEATS=3]
# Writes bench/out/ba/results.jsonl and prints a markdown table.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
DATA="${BAL_DIR:-$ROOT/../shared/data/bal}"
ITER="${1:-50}"
THREADS="${2:-2}"
REPEATS="${3:-3}"
OUT="$ROOT/bench/out/ba"
mkdir -p "$OUT/ceres"

if ! [ -f /usr/include/ceres/ceres.h ] || ! command -v cmake >/dev/null || ! command -v g++ >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libceres-dev cmake g++ >/dev/null
fi
(cd "$OUT/ceres" && cmake "$ROOT/bench/ba" -DCMAKE_BUILD_TYPE=Release >/dev/null && make -s)
(cd "$ROOT" && cargo build -q --release -p markerless-optim --example bal)
OURS="${CARGO_TARGET_DIR:-$ROOT/target}/release/examples/bal"
CERES="$OUT/ceres/ceres_ba"

: > "$OUT/results.jsonl"
for file in "$DATA"/*.txt "$DATA"/*.bz2; do
  [ -f "$file" ] || continue
  for loss in none huber; do
    for rep in $(seq "$REPEATS"); do
      "$OURS" "$file" "$loss" "$ITER" "$THREADS" auto | sed "s/^{/{\"solver\":\"ours_auto\",\"loss\":\"$loss\",/" >> "$OUT/results.jsonl"
      "$CERES" "$file" "$loss" sparse_schur "$ITER" "$THREADS" 2>/dev/null >> "$OUT/results.jsonl"
      "$OURS" "$file" "$loss" "$ITER" "$THREADS" iterative_schur | sed "s/^{/{\"solver\":\"ours_iterative\",\"loss\":\"$loss\",/" >> "$OUT/results.jsonl"
      "$CERES" "$file" "$loss" iterative_schur "$ITER" "$THREADS" 2>/dev/null >> "$OUT/results.jsonl"
    done
  done
done
python3 "$ROOT/bench/ba/table.py" "$OUT/results.jsonl"
