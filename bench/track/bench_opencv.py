"""OpenCV side of the KLT benchmark (run by bench/track/run.sh).

speed DIR THREADS: the same per-pair workload as `bench_klt speed`: goodFeaturesToTrack on the
first frame (1100 corners, quality 0.01, min distance 8, block 3), calcOpticalFlowPyrLK forward
and backward (21x21, maxLevel 3 = 4 levels, 30 iterations / 0.01 px), forward-backward <= 1 px.
The Python binding of calcOpticalFlowPyrLK takes images only (a pyramid list from
buildOpticalFlowPyramid is rejected), so OpenCV builds the pyramids inside each call; our side
builds each frame's pyramid once. The time of goodFeaturesToTrack alone is reported too.
Prints JSON lines.

accuracy DIR...: for each pair folder written by `bench_klt accuracy`, tracks the same corners
with OpenCV and prints the mean endpoint error of both trackers over the corners both kept.
"""

import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

WIN = (21, 21)
MAX_LEVEL = 3
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
FB = 1.0


def gftt(img):
    return cv2.goodFeaturesToTrack(img, maxCorners=1100, qualityLevel=0.01, minDistance=8, blockSize=3)


def fb_track(prev, nxt, p0):
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(prev, nxt, p0, None, winSize=WIN, maxLevel=MAX_LEVEL, criteria=CRITERIA)
    p0r, st2, _ = cv2.calcOpticalFlowPyrLK(nxt, prev, p1, None, winSize=WIN, maxLevel=MAX_LEVEL, criteria=CRITERIA)
    err = np.linalg.norm((p0r - p0).reshape(-1, 2), axis=1)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (err <= FB)
    return p1.reshape(-1, 2), ok


def speed(folder, threads):
    cv2.setNumThreads(threads)
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(Path(folder).glob("*.png"))]
    h, w = frames[0].shape
    pairs = len(frames) - 1
    for timed in (False, True):
        t0, c0 = time.perf_counter(), time.process_time()
        gftt_s = 0.0
        corners = tracked = 0
        for prev, nxt in zip(frames, frames[1:]):
            g0 = time.perf_counter()
            p0 = gftt(prev)
            gftt_s += time.perf_counter() - g0
            _, ok = fb_track(prev, nxt, p0)
            corners += len(p0)
            tracked += int(ok.sum())
        if timed:
            ms = (time.perf_counter() - t0) * 1e3 / pairs
            cpu_ms = (time.process_time() - c0) * 1e3 / pairs
            print(json.dumps({"impl": f"opencv-{cv2.__version__}", "width": w, "height": h,
                              "threads": cv2.getNumThreads(), "pairs": pairs, "ms_per_frame": round(ms, 3),
                              "cpu_ms_per_frame": round(cpu_ms, 3), "gftt_ms_per_frame": round(gftt_s * 1e3 / pairs, 3),
                              "corners_per_frame": corners / pairs, "tracked_per_frame": tracked / pairs}))


def accuracy(folders):
    cv2.setNumThreads(1)
    for folder in folders:
        d = Path(folder)
        a = cv2.imread(str(d / "a.png"), cv2.IMREAD_GRAYSCALE)
        b = cv2.imread(str(d / "b.png"), cv2.IMREAD_GRAYSCALE)
        c = np.loadtxt(d / "corners.csv", delimiter=",", skiprows=1, dtype=np.float32, ndmin=2)
        p0, truth = c[:, :2].reshape(-1, 1, 2).copy(), c[:, 2:]
        p_cv, ok_cv = fb_track(a, b, p0)
        ours = [line.split(",") for line in (d / "ours.csv").read_text().splitlines()[1:]]
        ok_ours = np.array([row[0] != "" for row in ours])
        p_ours = np.array([[float(r[0]), float(r[1])] if r[0] != "" else [np.nan, np.nan] for r in ours])
        both = ok_cv & ok_ours
        e_cv = np.linalg.norm(p_cv[both] - truth[both], axis=1)
        e_ours = np.linalg.norm(p_ours[both] - truth[both], axis=1)
        print(json.dumps({"pair": d.name, "corners": len(p0), "kept_opencv": int(ok_cv.sum()),
                          "kept_ours": int(ok_ours.sum()), "both": int(both.sum()),
                          "epe_opencv": float(e_cv.mean()), "epe_ours": float(e_ours.mean()),
                          "median_opencv": float(np.median(e_cv)), "median_ours": float(np.median(e_ours))}))


def report(speed_file, accuracy_file, machine):
    rows = [json.loads(line) for line in Path(speed_file).read_text().splitlines() if line.strip()]
    best = {}
    for r in rows:  # fastest repetition of each (side, size, threads), wall and CPU separately
        key = (r["impl"].split("-")[0], r["width"], r["height"], r["threads"])
        if key not in best:
            best[key] = dict(r)
        for field in ("ms_per_frame", "cpu_ms_per_frame", "gftt_ms_per_frame"):
            best[key][field] = min(best[key][field], r[field])
    out = ["# KLT front end: markerless vs OpenCV", "",
           "Produced by `bench/track/run.sh` (do not edit by hand). Machine: " + machine + ".", "",
           "Workload per frame pair, identical on both sides: Shi-Tomasi corners on the first frame (1100 max, "
           "quality 0.01, min distance 8 px, block 3), pyramidal LK forward and backward (21x21 window, "
           "4 levels = OpenCV maxLevel 3, 30 iterations / 0.01 px), forward-backward check <= 1 px. "
           "Frames: the first 41 frames of OpenCV's `vtest.avi`, grey, scaled with ffmpeg; decoding excluded. "
           "OpenCV " + cv2.__version__ + " (opencv-python-headless, `cv2.setNumThreads`); its Python binding "
           "only accepts images in calcOpticalFlowPyrLK, so it builds pyramids inside each call, while ours "
           "builds each frame's pyramid once. Ours is the ordinary release build, as shipped (baseline x86-64; "
           "the tracker's AVX2 clone chosen at run time, as OpenCV dispatches its SIMD). "
           "`cpu ms` is process CPU time per frame (robust when other jobs share the machine), `wall ms` "
           "elapsed time; each the fastest of the repetitions.", "",
           "| size | threads | ours wall ms | OpenCV wall ms | ours cpu ms | OpenCV cpu ms | ratio (cpu, ours/OpenCV) "
           "| ratio (wall) | corners | tracked ours / OpenCV |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for (side, w, h, t), r in sorted(best.items(), key=lambda kv: (-kv[0][1], kv[0][3])):
        if side != "markerless":
            continue
        o = best.get(("opencv", w, h, t))
        if o is None:
            continue
        out.append(f"| {w}x{h} | {t} | {r['ms_per_frame']:.1f} | {o['ms_per_frame']:.1f} | {r['cpu_ms_per_frame']:.1f} "
                   f"| {o['cpu_ms_per_frame']:.1f} | {r['cpu_ms_per_frame'] / o['cpu_ms_per_frame']:.2f} "
                   f"| {r['ms_per_frame'] / o['ms_per_frame']:.2f} | {r['corners_per_frame']:.0f} "
                   f"| {r['tracked_per_frame']:.0f} / {o['tracked_per_frame']:.0f} |")
    out += ["", "Share of detection in the single-thread wall time (ours / OpenCV):"]
    for (side, w, h, t), r in sorted(best.items(), key=lambda kv: -kv[0][1]):
        o = best.get(("opencv", w, h, t))
        if side == "markerless" and t == 1 and o:
            out.append(f"- {w}x{h}: goodFeaturesToTrack {r['gftt_ms_per_frame']:.1f} ms / {o['gftt_ms_per_frame']:.1f} ms")
    acc = [json.loads(line) for line in Path(accuracy_file).read_text().splitlines() if line.strip()]
    out += ["", "## Accuracy on exactly known warps of real images", "",
            "Each image (OpenCV samples) is warped by a known motion with bilinear resampling and saved as 8-bit; "
            "our Shi-Tomasi corners of the first image are tracked by both trackers with the parameters above. "
            "Endpoint error (px) against the true positions over the corners both kept.", "",
            "| pair | corners | kept ours / OpenCV | mean EPE ours | mean EPE OpenCV | median ours | median OpenCV |",
            "|---|---|---|---|---|---|---|"]
    for a in acc:
        out.append(f"| {a['pair']} | {a['corners']} | {a['kept_ours']} / {a['kept_opencv']} | {a['epe_ours']:.4f} "
                   f"| {a['epe_opencv']:.4f} | {a['median_ours']:.4f} | {a['median_opencv']:.4f} |")
    print("\n".join(out))


if __name__ == "__main__":
    if sys.argv[1] == "speed":
        speed(sys.argv[2], int(sys.argv[3]))
    elif sys.argv[1] == "accuracy":
        accuracy(sys.argv[2:])
    elif sys.argv[1] == "report":
        report(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        sys.exit("usage: bench_opencv.py speed DIR THREADS | accuracy DIR... | report SPEED ACCURACY MACHINE")
