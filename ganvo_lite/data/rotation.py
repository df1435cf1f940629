"""Numpy rotation helpers shared by the KITTI readers/writers and the synthetic renderer.

All matrices are float64 ``(3,3)`` (or ``(4,4)`` for :func:`rt_to_matrix`) and act on column vectors;
angles are in radians and positive angles turn counter-clockwise when looking down the axis towards
the origin (right-hand rule). The torch version used by the networks is
:func:`ganvo_lite.geometry.euler_to_matrix`; these are for file formats and scene generation.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["rx", "ry", "rz", "rpy_to_matrix", "rt_to_matrix", "log_so3"]


def rx(a: float) -> np.ndarray:
    """``(3,3)`` rotation by ``a`` about the x axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=np.float64)


def ry(a: float) -> np.ndarray:
    """``(3,3)`` rotation by ``a`` about the y axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.float64)


def rz(a: float) -> np.ndarray:
    """``(3,3)`` rotation by ``a`` about the z axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64)


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``: the OXTS / KITTI devkit order (``convertOxtsToPose``)."""
    return rz(yaw) @ ry(pitch) @ rx(roll)


def rt_to_matrix(R, t) -> np.ndarray:
    """``(4,4)`` homogeneous ``[R | t; 0 0 0 1]`` from ``R (3,3)`` and ``t (3,)``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def log_so3(R: np.ndarray) -> np.ndarray:
    """``(3,)`` rotation vector (axis * angle) of ``R (3,3)``; small-angle safe, not meant for angles near pi."""
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(cos)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    if angle < 1e-9:
        return w
    return w * angle / math.sin(angle)
