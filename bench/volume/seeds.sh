#!/usr/bin/env bash
# Whole pipeline (video + IMU → volume) on simulated piles, one line per seed:
# seed, truth m³, estimate m³, error %, 95 % interval, footprint m², seen fraction, the IMU
# scale's error (camera-path spread of metric/images.txt against gt.json) and the volume error
# once that scale error is divided out (the volume stage's own error), stage times.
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
printf '%-4s %8s %8s %7s %-15s %7s %5s %7s %8s %s\n' seed truth est err% ci95 area seen scale% err@true "times (s)"
for s in "${seeds[@]}"; do
  rec=$work/rec-$s ws=$work/ws-$s
  [ -f "$rec/video.mp4" ] || "$bin" simulate pile --seed "$s" --out "$rec" --format mp4 >/dev/null 2>&1
  "$bin" volume --video "$rec/video.mp4" --camera "$rec/camera.json" --imu "$rec/imu.csv" \
    --frames "$rec/frames.csv" --out "$ws" >/dev/null 2>&1 || { echo "$s failed"; continue; }
  python3 - "$rec" "$ws" "$s" <<'EOF'
import json, math, sys
rec, ws, seed = sys.argv[1:4]
gt = json.load(open(f"{rec}/gt.json")); r = json.load(open(f"{ws}/report.json"))

def centre(q, t):
    w, x, y, z = q
    m = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return [-sum(m[k][i] * t[k] for k in range(3)) for i in range(3)]

lines = [l.split() for l in open(f"{ws}/metric/images.txt") if not l.startswith("#")][::2]
est = {int(p[9]): centre(list(map(float, p[1:5])), list(map(float, p[5:8]))) for p in lines}
tru = {f["frame"]: centre(f["q_cam_from_world"], f["t_cam_from_world"]) for f in gt["frames"]}
keys = sorted(set(est) & set(tru))

def spread(P):
    m = [sum(p[i] for p in P) / len(P) for i in range(2)]
    return math.sqrt(sum((p[0] - m[0]) ** 2 + (p[1] - m[1]) ** 2 for p in P) / len(P))

ratio = spread([tru[k] for k in keys]) / spread([est[k] for k in keys])
t, v = gt["volume_m3"], r["volume_m3"]
lo, hi = r["volume_ci95_m3"]; ts = r["timings_s"]; ph = r.get("volume_phases_s", {})
print(f'{seed:<4} {t:8.3f} {v:8.3f} {100*(v/t-1):+7.2f} {lo:6.2f}–{hi:<8.2f} {r["footprint_area_m2"]:7.2f} '
      f'{r["seen_fraction"]:5.2f} {100*(1/ratio-1):+7.2f} {100*(v*ratio**3/t-1):+8.2f} '
      f'track {ts["track"]:.1f} sfm {ts["sfm"]:.1f} scale {ts["scale"]:.1f} '
      f'volume {ts["volume"]:.1f} (stereo {ph.get("stereo", 0):.1f}, hull {ph.get("hull", 0):.1f})')
EOF
done
