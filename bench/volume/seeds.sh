#!/usr/bin/env bash
# Whole pipeline (video + IMU → volume) on simulated piles, one line per seed:
# seed, truth m³, estimate m³, error %, 95 % interval, footprint m², seen fraction, stage times.
#
#   bench/volume/seeds.sh [SEEDS...]        (default: 1 2 3 4 5 6; needs ffmpeg)
#
# Uses the release binary (built if missing) and works under ${WORK:-/tmp/markerless-volume-bench}.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -p markerless >/dev/null
bin=target/release/markerless
work=${WORK:-/tmp/markerless-volume-bench}
mkdir -p "$work"
seeds=("$@")
[ ${#seeds[@]} -eq 0 ] && seeds=(1 2 3 4 5 6)
printf '%-4s %8s %8s %7s %-15s %7s %5s %s\n' seed truth est err% ci95 area seen "times (s)"
for s in "${seeds[@]}"; do
  rec=$work/rec-$s ws=$work/ws-$s
  [ -f "$rec/video.mp4" ] || "$bin" simulate pile --seed "$s" --out "$rec" --format mp4 >/dev/null 2>&1
  "$bin" volume --video "$rec/video.mp4" --camera "$rec/camera.json" --imu "$rec/imu.csv" \
    --frames "$rec/frames.csv" --out "$ws" >/dev/null 2>&1 || { echo "$s failed"; continue; }
  python3 - "$rec/gt.json" "$ws/report.json" "$s" <<'EOF'
import json, sys
gt = json.load(open(sys.argv[1])); r = json.load(open(sys.argv[2]))
t, v = gt["volume_m3"], r["volume_m3"]
lo, hi = r["volume_ci95_m3"]; ts = r["timings_s"]; ph = r.get("volume_phases_s", {})
print(f'{sys.argv[3]:<4} {t:8.3f} {v:8.3f} {100*(v/t-1):+7.2f} {lo:6.2f}–{hi:<8.2f} {r["footprint_area_m2"]:7.2f} '
      f'{r["seen_fraction"]:5.2f} track {ts["track"]:.1f} sfm {ts["sfm"]:.1f} scale {ts["scale"]:.1f} '
      f'volume {ts["volume"]:.1f} (stereo {ph.get("stereo", 0):.1f})')
EOF
done
