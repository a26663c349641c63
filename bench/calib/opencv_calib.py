"""OpenCV side of the calibration benchmark: findChessboardCorners + cornerSubPix +
calibrateCameraExtended (or cv2.fisheye.calibrate) on one folder; prints one JSON object.

Usage: opencv_calib.py DIR COLS ROWS SQUARE WIN [fisheye]  (WIN: cornerSubPix half window)
"""
import glob
import json
import os
import sys
import time

import cv2
import numpy as np


def main():
    folder, cols, rows, square = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    win = int(sys.argv[5])
    fisheye = len(sys.argv) > 6 and sys.argv[6] == "fisheye"
    cv2.setNumThreads(1)
    paths = sorted(p for p in glob.glob(os.path.join(folder, "*")) if p.lower().endswith((".png", ".jpg", ".jpeg")))
    obj = np.zeros((rows * cols, 3), np.float64)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    images, obj_pts, img_pts, size = [], [], [], None
    t0 = time.perf_counter()
    for p in paths:
        gray = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        size = gray.shape[::-1]
        found, corners = cv2.findChessboardCorners(gray, (cols, rows))
        if found:
            corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), criteria)
            obj_pts.append(obj.reshape(-1, 1, 3) if fisheye else obj.astype(np.float32))
            img_pts.append(corners.astype(np.float64) if fisheye else corners)
        images.append({"file": os.path.basename(p), "detected": bool(found),
                       "corners": corners.reshape(-1, 2).tolist() if found else None})
    detection = time.perf_counter() - t0
    t1 = time.perf_counter()
    if fisheye:
        k, d = np.zeros((3, 3)), np.zeros((4, 1))
        flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
        rms, k, d, rvecs, tvecs = cv2.fisheye.calibrate(obj_pts, img_pts, size, k, d, flags=flags,
                                                        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12))
        std = None
        per_view = None
    else:
        rms, k, d, rvecs, tvecs, std, _, per_view = cv2.calibrateCameraExtended(obj_pts, img_pts, size, None, None)
        std = std.ravel()[:9].tolist()
        per_view = per_view.ravel().tolist()
    calibration = time.perf_counter() - t1
    print(json.dumps({
        "fx": k[0, 0], "fy": k[1, 1], "cx": k[0, 2], "cy": k[1, 2], "distortion": d.ravel().tolist(),
        "rms_px": rms, "std": std, "per_view_rms_px": per_view, "images": images,
        "detection_s": detection, "calibration_s": calibration, "opencv": cv2.__version__, "subpix_win": win,
    }))


if __name__ == "__main__":
    main()
