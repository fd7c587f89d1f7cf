"""Numeric helpers of the activity scripts: minimum-jerk blend profiles, homogeneous transforms
``(..., 4, 4)``, rotations about an axis, per-frame rotation slerp, unit vectors and angle
wrapping (radians).
"""

from __future__ import annotations

import numpy as np

from reach.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle


def min_jerk(s) -> np.ndarray:
    """Minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def _window(tau, D, f0, f1) -> np.ndarray:
    if f1 <= f0:
        return (tau >= f0 * D - 1e-12).astype(np.float64)
    return min_jerk((tau / D - f0) / (f1 - f0))


def _T(R, p) -> np.ndarray:
    T = np.zeros(np.broadcast_shapes(np.shape(R)[:-2], np.shape(p)[:-1]) + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def _inv(T) -> np.ndarray:
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    return _T(R, -np.einsum("...ij,...j->...i", R, T[..., :3, 3]))


def _rot_axis(axis, angle) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64)
    return axis_angle_to_matrix(np.asarray(axis, dtype=np.float64) * a[..., None])


def _slerp_R(R0, R1, w) -> np.ndarray:
    """Per-frame geodesic interpolation ``R0 (n,3,3) -> R1 (n,3,3)`` by ``w (n,)``."""
    d = matrix_to_axis_angle(np.swapaxes(R0, -1, -2) @ R1)
    return R0 @ axis_angle_to_matrix(d * w[:, None])


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi
