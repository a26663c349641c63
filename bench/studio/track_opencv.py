"""The show tracker's per-frame work done by OpenCV, beside ours on the same frames.

For every show frame after the first: grey conversion of the new frame (the Python binding
builds the pyramids inside each calcOpticalFlowPyrLK call), the map
points the previous pose sees (our pose of the previous frame; the same margin, cap and 16 x 9
spread as ours) followed by calcOpticalFlowPyrLK forward and backward (same window, levels and
round-trip limit), then solvePnPRansac (P3P, the same pixel threshold) and a Levenberg-Marquardt
refinement on its inliers. Frames are decoded before timing on both sides; OpenCV runs with as
many threads as ours; each side counts the fastest of three passes over the frames.

Usage: track_opencv.py MAP RECORDING OURS.json  (OURS.json from the bench_tracking example)
Prints one JSON object: OpenCV's mean and median ms per frame, ours, their ratio, and how far
OpenCV's poses are from ours.
"""
import json
import sys
import time

import cv2
import numpy as np

from compare import angle, quat_to_rot


def map_points(map_dir):
    """X, Y, Z of every point of MAP/tv/points3D.txt."""
    points = []
    with open(f"{map_dir}/tv/points3D.txt") as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            points.append([float(v) for v in line.split()[1:4]])
    return np.array(points, dtype=np.float64)


def spread(pixels, width, height, cap):
    """Indices of at most `cap` pixels, in order, an equal share per cell of a 16 x 9 grid."""
    if len(pixels) <= cap:
        return np.arange(len(pixels))
    share = -(-cap // (16 * 9))
    cx = np.minimum((pixels[:, 0] / width * 16).astype(int), 15)
    cy = np.minimum((pixels[:, 1] / height * 9).astype(int), 8)
    count = np.zeros(16 * 9, dtype=int)
    keep = []
    for i, c in enumerate(cy * 16 + cx):
        count[c] += 1
        if count[c] <= share:
            keep.append(i)
            if len(keep) == cap:
                break
    return np.array(keep)


def main():
    map_dir, rec, ours_file = sys.argv[1:4]
    ours = json.load(open(ours_file))
    cv2.setNumThreads(ours["threads"])
    cam = json.load(open(f"{rec}/tv.json"))
    k = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], dtype=np.float64)
    dist = np.array(cam["distortion"], dtype=np.float64)
    w, h = cam["width"], cam["height"]
    points = map_points(map_dir)
    poses = {int(p[0]): p[1:] for p in ours["cam_from_world"]}
    capture = cv2.VideoCapture(f"{rec}/show/tv.mp4")
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    best = None
    for _ in range(3):  # the fastest of three passes, as on our side
        run = one_pass(frames, points, poses, ours, k, dist, w, h)
        if best is None or np.mean(run[0]) < np.mean(best[0]):
            best = run
    times, errors, counts = best
    ours_ms = ours["ms_mean"]
    cv_ms = float(np.mean(times))
    print(json.dumps({
        "frames_timed": len(times),
        "points_per_frame": float(np.mean(counts)),
        "opencv_ms_mean": cv_ms,
        "opencv_ms_median": float(np.median(times)),
        "markerless_ms_mean": ours_ms,
        "markerless_ms_median": ours["ms_median"],
        "ratio_markerless_over_opencv": ours_ms / cv_ms,
        "opencv_vs_markerless_rotation_deg_median": float(np.median(errors)) if errors else None,
        "threads": ours["threads"],
        "opencv": cv2.__version__,
    }, indent=1))


def one_pass(frames, points, poses, ours, k, dist, w, h):
    """Per-frame milliseconds, rotation differences from our poses (deg) and points followed."""
    win, levels = ours["lk"]["window"], ours["lk"]["levels"]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    margin, cap = ours["margin_px"], ours["max_points"]
    times, errors, counts = [], [], []
    previous = None
    for index, image in enumerate(frames):
        start = time.perf_counter()
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        # OpenCV's Python binding takes images, not pyramids: each call builds its own.
        pyramid = gray
        last = poses.get(index - 1)
        if previous is not None and last is not None:
            q = last[:4]
            rvec, _ = cv2.Rodrigues(quat_to_rot(q))
            tvec = np.array(last[4:], dtype=np.float64)
            depth = (points @ quat_to_rot(q).T + tvec)[:, 2]
            px, _ = cv2.projectPoints(points, rvec, tvec, k, dist)
            px = px.reshape(-1, 2)
            inside = (depth > 0) & (px[:, 0] >= margin) & (px[:, 1] >= margin) & (px[:, 0] < w - margin) & (px[:, 1] < h - margin)
            idx = np.flatnonzero(inside)
            idx = idx[spread(px[idx], w, h, cap)]
            start_px = px[idx].astype(np.float32).reshape(-1, 1, 2)
            fwd, st1, _ = cv2.calcOpticalFlowPyrLK(previous, pyramid, start_px, None, winSize=(win, win), maxLevel=levels - 1, criteria=criteria)
            back, st2, _ = cv2.calcOpticalFlowPyrLK(pyramid, previous, fwd, None, winSize=(win, win), maxLevel=levels - 1, criteria=criteria)
            good = (st1.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm((back - start_px).reshape(-1, 2), axis=1) <= ours["lk"]["fb_error_px"])
            obj = points[idx[good]]
            img = fwd.reshape(-1, 2)[good].astype(np.float64)
            ok, rvec, tvec, inliers = cv2.solvePnPRansac(obj, img, k, dist, reprojectionError=ours["threshold_px"], confidence=0.999, flags=cv2.SOLVEPNP_P3P)
            if ok and inliers is not None and len(inliers) >= 6:
                rvec, tvec = cv2.solvePnPRefineLM(obj[inliers.ravel()], img[inliers.ravel()], k, dist, rvec, tvec)
            times.append((time.perf_counter() - start) * 1e3)
            counts.append(int(len(idx)))
            mine = poses.get(index)
            if ok and mine is not None:
                r, _ = cv2.Rodrigues(rvec)
                errors.append(float(angle(r.T @ quat_to_rot(mine[:4]))))
        previous = pyramid
    return times, errors, counts


if __name__ == "__main__":
    main()
