#!/usr/bin/env bash
# Two builds of markerless side by side on the same simulated walks: for each seed, `volume`
# with binary A then binary B on one recording (interleaved, so machine load hits both alike),
# their wall times, whether report.json agrees in every field but the timings, and whether
# tracks.bin, sparse/scene.bin and metric/ are byte-identical.
# Usage: bench/pipeline/ab.sh BIN_A BIN_B [SEED...]   (default seeds 1 2 3 4 5)
# e.g. build the previous commit into /tmp/a (git worktree add /tmp/a-src REV; cargo build
# --release --manifest-path /tmp/a-src/Cargo.toml --target-dir /tmp/a) and compare it with
# target/release/markerless.
set -euo pipefail
cd "$(dirname "$0")/../.."
A=$1; B=$2; shift 2
SEEDS=${*:-1 2 3 4 5}
OUT=bench/out/pipeline-ab
mkdir -p "$OUT"
for seed in $SEEDS; do
  rec="$OUT/seed$seed/recording"
  [ -f "$rec/gt.json" ] || "$A" simulate pile --seed "$seed" --format mp4 --out "$rec" >/dev/null
  for side in a b; do
    bin=$A; [ $side = b ] && bin=$B
    ws="$OUT/seed$seed/$side"
    rm -rf "$ws"
    start=$EPOCHREALTIME
    "$bin" --json volume --video "$rec/video.mp4" --camera "$rec/camera.json" --imu "$rec/imu.csv" \
      --out "$ws" >"$ws.json" 2>"$ws.log"
    echo "seed $seed $side: $(python3 -c "print(f'{$EPOCHREALTIME - $start:.1f}')") s"
  done
  python3 - "$OUT/seed$seed" <<'PY'
import json, sys
d = sys.argv[1]
a, b = (json.load(open(f"{d}/{s}.json")) for s in "ab")
drop = lambda r: {k: v for k, v in r.items() if k not in ("timings_s", "volume_phases_s")}
print(f"  volume {a['volume_m3']} / {b['volume_m3']} m3, scale {a['scale']['metres_per_unit']} / "
      f"{b['scale']['metres_per_unit']}, offset {a['imu_time_offset_s']} / {b['imu_time_offset_s']} s")
print("  report.json but timings:", "identical" if drop(a) == drop(b) else "DIFFERENT")
PY
  for f in tracks.bin sparse/scene.bin metric/images.txt metric/points3D.txt; do
    cmp -s "$OUT/seed$seed/a/$f" "$OUT/seed$seed/b/$f" && echo "  $f identical" || echo "  $f DIFFERENT"
  done
done
