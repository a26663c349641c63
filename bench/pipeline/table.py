"""Scores `markerless volume` workspaces against the simulator's gt.json (see run.sh)."""
import json
import os
import sys
from pathlib import Path

import numpy as np

from poses import centre, quat_to_matrix, score_poses, umeyama


def estimated_centres(images_txt):
    """Camera centres of a COLMAP text model whose images are named by frame index."""
    centres = {}
    lines = [l for l in images_txt.read_text().splitlines() if not l.startswith("#")]
    for line in lines[0::2]:
        f = line.split()
        centres[int(f[9])] = centre([float(v) for v in f[1:5]], [float(v) for v in f[5:8]])
    return centres


def track_residuals(ws, gt):
    """Keyframe observations of the model's points against the true cameras: each point is
    triangulated (DLT) from its observations with the true poses and reprojected; the residual
    measures the tracker's error (pixel centres at integers, as in camera.json)."""
    cam = json.loads((ws.parent / "recording" / "camera.json").read_text())
    k = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1.0]])
    proj = {}
    for f in gt["frames"]:
        r, t = quat_to_matrix(*f["q_cam_from_world"]), np.asarray(f["t_cam_from_world"])
        proj[f["frame"]] = k @ np.hstack([r, t[:, None]])
    obs = {}
    lines = [l for l in (ws / "metric" / "images.txt").read_text().splitlines() if not l.startswith("#")]
    for head, points in zip(lines[0::2], lines[1::2]):
        frame, v = int(head.split()[9]), points.split()
        for i in range(0, len(v), 3):
            if int(v[i + 2]) >= 0:
                # COLMAP's pixel centres are at +0.5.
                obs.setdefault(int(v[i + 2]), []).append((frame, float(v[i]) - 0.5, float(v[i + 1]) - 0.5))
    residuals = []
    for o in obs.values():
        if len(o) < 3:
            continue
        rows = [row for fr, x, y in o for row in (x * proj[fr][2] - proj[fr][0], y * proj[fr][2] - proj[fr][1])]
        x = np.linalg.svd(np.array(rows))[2][-1]
        for fr, u, v in o:
            p = proj[fr] @ x
            residuals.append(np.hypot(p[0] / p[2] - u, p[1] / p[2] - v))
    r = np.array(residuals)
    return np.median(r), np.percentile(r, 95), np.mean([len(o) for o in obs.values()])


def scale_error(ws, gt):
    """Scale error (%) and the alignment rotation of a metric model against the true cameras."""
    est = estimated_centres(ws / "metric" / "images.txt")
    truth = {f["frame"]: centre(f["q_cam_from_world"], f["t_cam_from_world"]) for f in gt["frames"]}
    common = sorted(set(est) & set(truth))
    s, r, _ = umeyama(np.array([est[i] for i in common]), np.array([truth[i] for i in common]))
    return 100 * (1 / s - 1), r


def baseline(ws, gt):
    summary = json.loads(ws.with_suffix(".json").read_text())
    err, _ = scale_error(ws, gt)
    return {"scale_err": err, "metres_per_unit": summary["scale"]["metres_per_unit"]}


def score(ws, gt):
    report = json.loads((ws / "report.json").read_text())
    err, r = scale_error(ws, gt)
    up = r @ np.array([0.0, 0.0, 1.0])
    return {
        "metres_per_unit": report["scale"]["metres_per_unit"],
        "scale_err": err,
        "gravity_deg": np.degrees(np.arccos(np.clip(up[2], -1, 1))),
        "offset_ms": 1e3 * (report["imu_time_offset_s"] - gt["time_offset_s"]),
        "volume": report["volume_m3"],
        "ci": report["volume_ci95_m3"],
        "volume_err": 100 * (report["volume_m3"] / gt["volume_m3"] - 1),
        # The volume stage's own error: the scale error divided out (volume ∝ scale³).
        "volume_err_true_scale": 100 * (report["volume_m3"] / (1 + err / 100) ** 3 / gt["volume_m3"] - 1),
        "seconds": sum(report["timings_s"].values()),
        "timings": report["timings_s"],
        "track": track_residuals(ws, gt),
        "poses": score_poses(ws / "metric", gt),
    }


def main():
    out, seeds = Path(sys.argv[1]), sys.argv[2:]
    rows = {}
    for seed in seeds:
        gt = json.loads((out / f"seed{seed}" / "recording" / "gt.json").read_text())
        rows[seed] = (gt, {})
        for method in ("visual-inertial", "integrate"):
            ws = out / f"seed{seed}" / method
            try:
                rows[seed][1][method] = score(ws, gt) if method == "visual-inertial" else baseline(ws, gt)
            except (OSError, KeyError, ValueError, IndexError) as e:
                log = ws.with_suffix(".log")
                text = log.read_text().strip().splitlines() if log.exists() else []
                rows[seed][1][method] = {"failed": text[-1] if text else str(e)}
        vi, base = rows[seed][1]["visual-inertial"], rows[seed][1]["integrate"]
        if "failed" not in vi and "failed" not in base:
            ratio = base["metres_per_unit"] / vi["metres_per_unit"]
            base["volume_err"] = 100 * (vi["volume"] * ratio**3 / gt["volume_m3"] - 1)
    print("# Whole pipeline on simulated piles (video + IMU → metric volume)\n")
    load = os.getloadavg()[1]
    print("Command: `bench/pipeline/run.sh " + " ".join(seeds) + f"` (release build, 2-core machine, load average {load:.1f} over the last 5 minutes).")
    print("Each seed: `markerless simulate pile --seed N` (960×540, 30 fps, 20 s, phone-grade IMU noise and")
    print("biases, IMU log starting 0.3–1.0 s before the video), then `markerless volume` from `video.mp4`,")
    print("`camera.json` and `imu.csv` only: frame times come from the container, so the IMU–video offset")
    print("is estimated. Scale error and gravity error: Umeyama similarity from the estimated metric")
    print("camera centres (`metric/images.txt`) to the true ones; offset error against `gt.json`.")
    print("The published baseline's scale (`markerless scale --scale-method integrate`) is computed on the")
    print("same reconstruction; its volume is the measured one times the cube of the scale ratio.\n")
    print("| seed | true m³ | volume m³ (95 %) | volume err | at true scale | scale err | gravity err | offset err | time s (track/sfm/scale/volume) | baseline scale err | baseline volume err |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    vi_scale, vi_vol, vi_true, base_scale, base_vol = [], [], [], [], []
    for seed, (gt, m) in rows.items():
        vi, base = m["visual-inertial"], m["integrate"]
        if "failed" in vi:
            cells = [f"failed: {vi['failed']}"] + [""] * 6
        else:
            vi_scale.append(abs(vi["scale_err"]))
            vi_vol.append(abs(vi["volume_err"]))
            vi_true.append(abs(vi["volume_err_true_scale"]))
            t = vi["timings"]
            cells = [
                f"{vi['volume']:.2f} ({vi['ci'][0]:.2f}–{vi['ci'][1]:.2f})",
                f"{vi['volume_err']:+.2f} %",
                f"{vi['volume_err_true_scale']:+.2f} %",
                f"{vi['scale_err']:+.2f} %",
                f"{vi['gravity_deg']:.3f}°",
                f"{vi['offset_ms']:+.2f} ms",
                f"{vi['seconds']:.0f} ({t['track']:.0f}/{t['sfm']:.0f}/{t['scale']:.1f}/{t['volume']:.0f})",
            ]
        if "failed" in base or "volume_err" not in base:
            cells += [f"failed: {base.get('failed', 'no visual-inertial result')}", ""]
        else:
            base_scale.append(abs(base["scale_err"]))
            base_vol.append(abs(base["volume_err"]))
            cells += [f"{base['scale_err']:+.1f} %", f"{base['volume_err']:+.1f} %"]
        print(f"| {seed} | {gt['volume_m3']:.2f} | " + " | ".join(cells) + " |")
    def summary(name, values):
        if values:
            print(f"- {name}: mean |err| {np.mean(values):.2f} %, worst {np.max(values):.2f} % over {len(values)} seeds")
    print()
    summary("volume, visual-inertial scale", vi_vol)
    summary("volume at the true scale (the scale error divided out)", vi_true)
    summary("scale, visual-inertial", vi_scale)
    summary("volume, published integration baseline", base_vol)
    summary("scale, published integration baseline", base_scale)
    print()
    print("Tracking accuracy (keyframe observations of the model's points, triangulated with the true")
    print("cameras and reprojected): median / 95th percentile residual, px, and keyframes per track.\n")
    print("| seed | median px | p95 px | keyframes per track |")
    print("|---|---|---|---|")
    for seed, (gt, m) in rows.items():
        if "track" in m["visual-inertial"]:
            med, p95, length = m["visual-inertial"]["track"]
            print(f"| {seed} | {med:.3f} | {p95:.3f} | {length:.1f} |")
    print()
    print("Keyframe poses of the reconstruction against the true cameras after a similarity alignment")
    print("(bench/pipeline/poses.py): camera-centre error as % of the trajectory length, rotation error,")
    print("and the scale drift along the walk (first third against last third of the keyframes).\n")
    print("| seed | keyframes | centre err median / max | rotation err median / max | scale drift |")
    print("|---|---|---|---|---|")
    for seed, (gt, m) in rows.items():
        if "poses" in m["visual-inertial"]:
            p = m["visual-inertial"]["poses"]
            print(
                f"| {seed} | {p['keyframes']} | {p['centre_err_pct_median']:.3f} / {p['centre_err_pct_max']:.3f} % "
                f"| {p['rotation_err_deg_median']:.3f}° / {p['rotation_err_deg_max']:.3f}° | {p['scale_drift_pct']:+.2f} % |"
            )


if __name__ == "__main__":
    main()
