"""cornerSubPix window sweep: OpenCV calibration RMS and intrinsics per winSize on one folder.

Usage: window_sweep.py DIR  (9x6 board, 25 mm squares)
"""
import glob, cv2, numpy as np, sys
paths = sorted(glob.glob(sys.argv[1] + "/*.jpg"))
obj = np.zeros((54, 3), np.float32); obj[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
for win in (11, 9, 7, 5, 4):
    op, ip = [], []
    for p in paths:
        g = cv2.imread(p, 0); ok, c = cv2.findChessboardCorners(g, (9, 6))
        c = cv2.cornerSubPix(g, c, (win, win), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001))
        op.append(obj); ip.append(c)
    rms, K, d, *_ = cv2.calibrateCamera(op, ip, g.shape[::-1], None, None)
    print(win, round(rms, 4), K[0, 0].round(2), K[1, 1].round(2), K[0, 2].round(2), K[1, 2].round(2))
