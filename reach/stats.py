"""Significance tests for the report: Welch's one-tailed t-test on per-clip errors.

The paper states its ablation differences as "statistically significant with Welch's one-tailed
t-test". We test per-clip means (non-overlapping 1-s windows, ``pipeline/eval/<model>/
per_clip.parquet``), not per-frame samples: frames 1/15 s apart are strongly autocorrelated and
would overstate significance.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import stdtr

__all__ = ["welch_one_tailed"]


def _finite(x, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D sequence of samples, got shape {arr.shape}")
    arr = arr[np.isfinite(arr)]
    if arr.size < 2:
        raise ValueError(f"{name}: Welch's t-test needs at least 2 finite samples, got {arr.size}")
    return arr


def welch_one_tailed(a, b) -> tuple[float, float]:
    """Welch's unequal-variance t-test of H1: mean(a) < mean(b) (one-tailed).

    Args:
        a: ``(n_a,)`` samples of the model claimed better (the full model's per-clip errors, any
            unit); NaN and infinite entries are dropped.
        b: ``(n_b,)`` samples of the model compared against (same unit); NaN/inf dropped.

    Returns:
        ``(t, p)``: ``t = (mean(a) - mean(b)) / sqrt(s_a²/n_a + s_b²/n_b)`` with sample variances
        (ddof 1), and ``p = P(T_ν <= t)`` under Student's t with the Welch–Satterthwaite degrees of
        freedom ``ν = (s_a²/n_a + s_b²/n_b)² / ((s_a²/n_a)²/(n_a-1) + (s_b²/n_b)²/(n_b-1))``.
        Small ``p`` supports "a has the lower mean". Equals
        ``scipy.stats.ttest_ind(a, b, equal_var=False, alternative="less")``. When both samples
        are constant the standard error is 0: ``t = ∓inf`` and ``p`` 0 or 1 if the means differ,
        ``(nan, nan)`` if they are equal.

    Raises:
        ValueError: ``a`` or ``b`` is not 1-D or has fewer than 2 finite samples.
    """
    a = _finite(a, "a")
    b = _finite(b, "b")
    na, nb = a.size, b.size
    va = float(np.var(a, ddof=1)) / na
    vb = float(np.var(b, ddof=1)) / nb
    diff = float(np.mean(a) - np.mean(b))
    se2 = va + vb
    if se2 == 0.0:
        if diff == 0.0:
            return math.nan, math.nan
        return math.copysign(math.inf, diff), (0.0 if diff < 0 else 1.0)
    t = diff / math.sqrt(se2)
    dof = se2**2 / (va**2 / (na - 1) + vb**2 / (nb - 1))
    p = float(stdtr(dof, t))
    return float(t), p
