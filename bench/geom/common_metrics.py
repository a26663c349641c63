"""Accuracy measures shared by the PoseLib side and the table script."""
import numpy as np


def rot_err_deg(Ra, Rb):
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def angle_deg(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b))))


def ransac_success(kind, R, t, R_gt, t_gt):
    """Rotation within 1 degree and camera centre within 0.1 m (absolute, scene at 6 m) or
    translation direction within 3 degrees (relative)."""
    if rot_err_deg(R, R_gt) >= 1.0:
        return False
    if kind == "abs":
        c, c_gt = -R.T @ t, -R_gt.T @ t_gt
        return float(np.linalg.norm(c - c_gt)) < 0.1
    return angle_deg(t, t_gt) < 3.0
