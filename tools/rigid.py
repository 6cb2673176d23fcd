"""Rigid-motion fits (numpy, host only): recover a body pose from where its feet are."""
import math

import numpy as np


def fit_rigid(src, dst):
    """Best rotation R and translation t with dst ~ R src + t (Kabsch), for 3+ points."""
    a = np.asarray(src, dtype=float)
    b = np.asarray(dst, dtype=float)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cb - r @ ca


def fit_planar(src, dst):
    """Yaw, x, y, z with dst ~ Rz(yaw) src + t, for 2+ points (body assumed level)."""
    a = np.asarray(src, dtype=float)
    b = np.asarray(dst, dtype=float)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    da, db = a[:, :2] - ca[:2], b[:, :2] - cb[:2]
    yaw = math.atan2(float(np.sum(da[:, 0] * db[:, 1] - da[:, 1] * db[:, 0])),
                     float(np.sum(da[:, 0] * db[:, 0] + da[:, 1] * db[:, 1])))
    c, s = math.cos(yaw), math.sin(yaw)
    tx = cb[0] - (c * ca[0] - s * ca[1])
    ty = cb[1] - (s * ca[0] + c * ca[1])
    return yaw, float(tx), float(ty), float(cb[2] - ca[2])


def rpy_from_matrix(r):
    """(roll, pitch, yaw) radians of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.asin(max(-1.0, min(1.0, -r[2][0])))
    return math.atan2(r[2][1], r[2][2]), pitch, math.atan2(r[1][0], r[0][0])


def planar_matrix(yaw, x, y, z=0.0):
    """4x4 homogeneous transform of a yaw rotation and a translation."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=float)
