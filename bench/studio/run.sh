#!/usr/bin/env bash
# `markerless learn` on simulated studios (960×540 TV at 25 fps, 512-px equidistant fisheye at
# 10 fps, 15 s learn sequence) against their exact ground truth, and the rig rotation against
# OpenCV's calibrateHandEye (Tsai, Park, Daniilidis; opencv-python from PyPI) on the same poses
# (bench/studio/hand_eye.py); then `markerless place` on a copy of each map, clicked from the
# truth, against the true table and object (bench/studio/place.py). Writes
# bench/out/studio/seed<N>/{map,compare.json,hand_eye.json,map-placed,place.json}; then
# `markerless augment` of the show with that placement against the true show poses and masks
# (bench/studio/augment_compare.py; show/, augment.json).
# Speed: the tracker alone (the bench_tracking example, frames decoded beforehand) side by side
# with an OpenCV loop doing the same per-frame work (bench/studio/track_opencv.py: LK of the same
# points + solvePnPRansac; tracking.json, track_opencv.json), and the live chain — raw rgb24
# frames in on standard input, composited frames out on standard output (live.txt).
# Usage: bench/studio/run.sh [SEEDS…]   (default: 1 2 3); ROUTE=virtual-perspective for the
# published fisheye route (maps into map-virtual-perspective/, results *-virtual-perspective.json);
# LENS=kannala-brandt for studios filmed with a Kannala–Brandt fisheye (bench/out/studio-kb/);
# SIZE=1920x1080 for the TV camera at that size (bench/out/studio-1920x1080/).
set -euo pipefail
cd "$(dirname "$0")/../.."
LENS=${LENS:-equidistant}
SIZE=${SIZE:-960x540}
OUT=bench/out/studio$([ "$LENS" = equidistant ] && echo "" || echo "-kb")$([ "$SIZE" = 960x540 ] && echo "" || echo "-$SIZE")
VENV=bench/.venv
SEEDS=${*:-1 2 3}
ROUTE=${ROUTE:-native}
SUFFIX=$([ "$ROUTE" = native ] && echo "" || echo "-$ROUTE")
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import cv2, numpy" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q opencv-python-headless numpy
fi
PY="$VENV/bin/python"
cargo build --release -q -p markerless
cargo build --release -q -p markerless-studio --example bench_tracking
BIN=target/release/markerless
for seed in $SEEDS; do
  dir="$OUT/seed$seed"
  rec="$dir/recording"
  mkdir -p "$dir"
  [ -f "$rec/gt.json" ] || "$BIN" simulate studio --out "$rec" --seed "$seed" --fisheye-model "$LENS" \
    --width "${SIZE%x*}" --height "${SIZE#*x}"
  /usr/bin/time -f "%e s wall, %U s user, %M KB peak" -o "$dir/time$SUFFIX.txt" \
    "$BIN" learn --tv "$rec/learn/tv.mp4" --tv-camera "$rec/tv.json" --tv-frames "$rec/learn/tv_frames.csv" \
      --fisheye "$rec/learn/fisheye.mp4" --fisheye-camera "$rec/fisheye.json" \
      --fisheye-frames "$rec/learn/fisheye_frames.csv" --fisheye-route "$ROUTE" \
      --out "$dir/map$SUFFIX" --json > "$dir/learn$SUFFIX.json"
  "$PY" bench/studio/compare.py "$dir/map$SUFFIX" "$rec" > "$dir/compare$SUFFIX.json"
  "$PY" bench/studio/hand_eye.py "$dir/map$SUFFIX" "$rec" > "$dir/hand_eye$SUFFIX.json"
  rm -rf "$dir/map-placed$SUFFIX" && cp -r "$dir/map$SUFFIX" "$dir/map-placed$SUFFIX"
  "$PY" bench/studio/place.py "$BIN" "$dir/map-placed$SUFFIX" "$rec" > "$dir/place$SUFFIX.json"
  rm -rf "$dir/show$SUFFIX"
  "$BIN" augment "$dir/map-placed$SUFFIX" --video "$rec/show/tv.mp4" --frames "$rec/show/tv_frames.csv" \
    --out "$dir/show$SUFFIX" --masks --json > /dev/null
  "$PY" bench/studio/augment_compare.py "$dir/map-placed$SUFFIX" "$rec" "$dir/show$SUFFIX" > "$dir/augment$SUFFIX.json"
  target/release/examples/bench_tracking "$dir/map-placed$SUFFIX" "$rec/show/tv.mp4" "$dir/tracking$SUFFIX.json" > /dev/null
  "$PY" bench/studio/track_opencv.py "$dir/map-placed$SUFFIX" "$rec" "$dir/tracking$SUFFIX.json" > "$dir/track_opencv$SUFFIX.json"
  ffmpeg -loglevel error -y -i "$rec/show/tv.mp4" -f rawvideo -pix_fmt rgb24 "$dir/show.rgb"
  "$BIN" augment "$dir/map-placed$SUFFIX" --video - --out - < "$dir/show.rgb" > /dev/null 2> "$dir/live$SUFFIX.txt"
  rm -f "$dir/show.rgb"
  echo "seed $seed ($ROUTE): $(cat "$dir/time$SUFFIX.txt")"
  "$PY" - "$dir" "$SUFFIX" <<'PYEOF'
import json, sys
d, s = sys.argv[1], sys.argv[2]
c = json.load(open(f"{d}/compare{s}.json")); h = json.load(open(f"{d}/hand_eye{s}.json"))
print(f"  offset {c['offset_error_ms']:+.2f} ms, rig {c['rig_rotation_error_deg']:.4f}° (OpenCV " +
      ", ".join(f"{k} {v:.4f}°" for k, v in h['opencv_rotation_error_deg'].items()) + ")")
print(f"  scale ratio {c['scale_ratio_error_pct']:+.3f} %, lever arm {c['lever_arm_error_cm']:.2f} cm, "
      f"TV rotation median/max {c['tv_rotation_error_deg']['median']:.4f}/{c['tv_rotation_error_deg']['max']:.4f}°, "
      f"centre median/max {c['tv_centre_error_pct_of_path']['median']:.4f}/{c['tv_centre_error_pct_of_path']['max']:.4f} % of path")
print("  lamps (cm): " + ", ".join(f"{l['nearest_cm']:.2f}" for l in c['lamps']) + f" of {c['lamps_true']} true")
p = json.load(open(f"{d}/place{s}.json"))
print(f"  place (keyframe {p['keyframe']}, table at {p['range_to_table_m']:.2f} m): normal {p['plane_normal_error_deg']:.3f}°, "
      f"height {p['plane_height_error_mm']:+.1f} mm, IoU {p['outline_iou']:.3f}, scale {p['known_length_scale_error_pct']:+.3f} %, "
      f"origin {p['object_origin_error_mm']:.1f} mm, yaw {p['object_yaw_error_deg']:.3f}°, {p['place_seconds']:.1f} s")
a = json.load(open(f"{d}/augment{s}.json"))
print(f"  augment: {a['frames_posed']} of {a['frames']} show frames posed, centre median/max {a['centre_error_mm']['median']:.1f}/"
      f"{a['centre_error_mm']['max']:.1f} mm, rotation median/max {a['rotation_error_deg']['median']:.3f}/{a['rotation_error_deg']['max']:.3f}°, "
      f"jitter {a['jitter_mm_rms']:.2f} mm RMS, object/shadow mask IoU {a['object_mask_iou']:.3f}/{a['shadow_mask_iou']:.3f}, "
      f"{a['report']['fps']:.1f} fps")
p = a['pose_aligned']
print(f"  augment, similarity fitted on the learn orientations too: centre median/max {p['centre_error_mm']['median']:.1f}/"
      f"{p['centre_error_mm']['max']:.1f} mm, rotation median/max {p['rotation_error_deg']['median']:.3f}/{p['rotation_error_deg']['max']:.3f}° "
      f"(the two similarities' rotations differ by {p['alignment_rotation_difference_deg']:.3f}°)")
r = a['report']['ms_per_frame']
print("  augment MP4 ms per frame (stages overlap): " + ", ".join(f"{k} {v:.1f}" for k, v in r.items()) +
      f"; {a['report']['latency_frames']} frames in flight")
t = json.load(open(f"{d}/track_opencv{s}.json"))
print(f"  tracker alone: {t['markerless_ms_mean']:.2f} ms vs OpenCV loop {t['opencv_ms_mean']:.2f} ms per frame "
      f"({t['points_per_frame']:.0f} points), ratio {t['ratio_markerless_over_opencv']:.2f}; "
      f"OpenCV's poses {t['opencv_vs_markerless_rotation_deg_median']:.4f}° from ours")
import re
live = open(f"{d}/live{s}.txt").read()
print("  live chain (raw rgb24 in and out): " + re.search(r"at ([0-9.]+) fps, (\d+) frames in flight", live).group(0))
PYEOF
done
