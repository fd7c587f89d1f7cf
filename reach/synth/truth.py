"""Reading the twin's ground truth at arbitrary true times (evaluation stages only).

The truth of a take is sampled on a motion grid finer than any camera's frame rate; the value at
a camera frame's content time is the linear interpolation on that grid — exactly what the
renderer drew (see :mod:`reach.synth.twin`).
"""

from __future__ import annotations

import numpy as np


def interp_weights(grid: np.ndarray, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bracketing indices and weights of ``times`` on an increasing ``grid`` (T,).

    Returns ``(i, j, w)``, each shaped like ``times``: value = (1 - w)·v[i] + w·v[j], clamped to
    the grid's ends.
    """
    g = np.asarray(grid, float)
    if g.ndim != 1 or g.size < 2 or np.any(np.diff(g) <= 0):
        raise ValueError(f"grid: expected an increasing (T >= 2,) array, got shape {g.shape}")
    t = np.asarray(times, float)
    i = np.clip(np.searchsorted(g, t) - 1, 0, g.size - 2)
    w = np.clip((t - g[i]) / (g[i + 1] - g[i]), 0.0, 1.0)
    return i, i + 1, w


def reference_to_true_time(clocks: dict, reference: str, t_ref: np.ndarray) -> np.ndarray:
    """Reference-clock times (of the sync time model) → the take's true time (the reference camera's true clock)."""
    c = clocks["cameras"][reference]
    return c["start_s"] + (1 + c["drift_ppm"] * 1e-6) * np.asarray(t_ref, float)


def interp_at(grid: np.ndarray, values: np.ndarray, times) -> np.ndarray:
    """Linear interpolation of ``values (T, ...)`` sampled on ``grid (T,)`` at ``times (...)``.

    Returns ``times.shape + values.shape[1:]``.
    """
    v = np.asarray(values)
    if v.shape[0] != np.asarray(grid).shape[0]:
        raise ValueError(f"values: expected {np.asarray(grid).shape[0]} rows like grid, got shape {v.shape}")
    i, j, w = interp_weights(grid, times)
    w = w.reshape(w.shape + (1,) * (v.ndim - 1))
    return (1 - w) * v[i] + w * v[j]
