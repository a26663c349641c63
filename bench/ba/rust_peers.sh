#!/usr/bin/env bash
# Runs the Rust least-squares crates apex-solver, tiny-solver and factrs on every BAL
# problem in ../shared/data/bal next to `markerless ba --bal FILE --json`, with the same
# initial values, loss (none / Huber 1 px), iteration budget and thread count. Each
# configuration runs REPEATS times, alternating the solvers; the table keeps the fastest
# wall time (problem construction + solve, file reading excluded) and that run's final cost
# ½Σρ(‖r‖²), evaluated for every peer by the same BAL cost function (no cheirality test).
#
# Usage: bench/ba/rust_peers.sh [MAX_ITERATIONS=50] [THREADS=2] [REPEATS=3]
# Builds bench/ba/rust-peers (its own cargo workspace, target in bench/out/rust-peers-target),
# writes bench/out/ba/rust_peers.jsonl and bench/ba/RUST_PEERS.md.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
DATA="${BAL_DIR:-$ROOT/../shared/data/bal}"
ITER="${1:-50}"
THREADS="${2:-2}"
REPEATS="${3:-3}"
OUT="$ROOT/bench/out/ba"
PEERS_TARGET="$ROOT/bench/out/rust-peers-target"
mkdir -p "$OUT"

(cd "$ROOT" && cargo build -q --release -p markerless)
OURS="${CARGO_TARGET_DIR:-$ROOT/target}/release/markerless"
(cd "$ROOT/bench/ba/rust-peers" && CARGO_TARGET_DIR="$PEERS_TARGET" cargo build -q --release)
APEX="$PEERS_TARGET/release/ba-rust-peers-apex"
cp "$PEERS_TARGET/release/ba-rust-peers" "$APEX"
SOLVERS=("$APEX apex_explicit" "$APEX apex_implicit")
# tiny-solver and factrs share faer 0.23 / nalgebra 0.34, so they are one second binary.
# APEX_ONLY=1 skips them.
if [ "${APEX_ONLY:-0}" != 1 ]; then
  (cd "$ROOT/bench/ba/rust-peers" && CARGO_TARGET_DIR="$PEERS_TARGET" cargo build -q --release --no-default-features --features tiny,factrs)
  GRAPHS="$PEERS_TARGET/release/ba-rust-peers-graphs"
  cp "$PEERS_TARGET/release/ba-rust-peers" "$GRAPHS"
  SOLVERS+=("$GRAPHS tiny" "$GRAPHS factrs")
fi

: > "$OUT/rust_peers.jsonl"
for file in "$DATA"/*.txt "$DATA"/*.bz2; do
  [ -f "$file" ] || continue
  for loss in none huber; do
    for rep in $(seq "$REPEATS"); do
      "$OURS" ba --bal "$file" --loss "$loss" --max-iterations "$ITER" --threads "$THREADS" --json \
        | python3 -c 'import json,sys; r=json.load(sys.stdin); print(json.dumps({"solver":"ours","file":r["file"],"loss":sys.argv[1],"initial_cost":r["initial_cost"],"final_cost":r["final_cost"],"iterations":r["iterations"],"status":str(r["termination"]),"wall_s":r["time_s"]}))' "$loss" \
        >> "$OUT/rust_peers.jsonl"
      for s in "${SOLVERS[@]}"; do
        read -r bin name <<< "$s"
        if ! line=$($bin "$file" "$loss" "$ITER" "$THREADS" "$name" 2>"$OUT/peer.err"); then
          line=$(python3 -c 'import json,sys; print(json.dumps({"solver":sys.argv[1],"file":sys.argv[2],"loss":sys.argv[3],"error":open(sys.argv[4]).read().strip()[-300:]}))' "$name" "$file" "$loss" "$OUT/peer.err")
        fi
        echo "$line" >> "$OUT/rust_peers.jsonl"
      done
    done
  done
done
python3 "$ROOT/bench/ba/rust_peers_table.py" "$OUT/rust_peers.jsonl" \
  "bench/ba/rust_peers.sh $ITER $THREADS $REPEATS" > "$ROOT/bench/ba/RUST_PEERS.md"
cat "$ROOT/bench/ba/RUST_PEERS.md"
