"""Robust multi-camera triangulation with per-point camera selection (paper appendix
"Wrist Triangulation from Wall Cameras").

Input: undistorted world rays of P points seen by C cameras (``camera.pixel_rays_world``), with a
per-view weight (detector confidence). A view is *missing* when its weight is 0 or NaN, or its
origin/direction is non-finite or zero-length. Two selection rules share one signature:

``"paper"`` — the paper's rule, literally. Triangulate every camera pair (unweighted 2-ray
    midpoint); a pair is reliable if its 2-view error (mean distance of the pair's point to its two
    rays) is below ``tau_m``; the reliable cameras are the union of the cameras of reliable pairs;
    re-triangulate from them (weighted ray DLT) and accept if the error is below ``accept_m``.
    A 2-view check cannot reject an outlier whose ray lies in the epipolar plane of another view
    (the pair meets exactly, at a wrong depth), and with many cameras almost every outlier ray
    passes within ``tau_m`` of some other ray, so the union usually contains the outliers and the
    final error check rejects the point (see FACTS.md and the tests' measured numbers).
``"consensus"`` — over all pair hypotheses, take the pair point whose consensus set (cameras whose
    ray passes within ``tau_m`` of it) is largest (ties: smaller mean squared ray distance of the
    set; hypotheses whose scores differ by less than ``TIE`` count as tied, and the first camera
    pair in lexicographic order wins, so float noise never decides); weighted DLT on that set; then ``refine_iters`` rounds of IRLS: re-evaluate the inlier
    set (all cameras within ``tau_m`` of the current point) and re-solve the DLT with Cauchy
    weights ``w / (1 + (d / (tau_m / 2))^2)``; accept if the error is below ``accept_m`` and the
    choice was unambiguous: no other hypothesis with as many supporting cameras lies more than
    ``2 tau_m`` away (e.g. 3 views of which one is an epipolar outlier: two 2-camera hypotheses
    that cannot be told apart).

The error of a point is the unweighted mean perpendicular distance [m] from the point to the rays
of its selected cameras. Everything is vectorised over points (torch, chunked over P to bound
memory at ``P x C(C-1)/2 x C`` distances); C may be anything from 2 to a few dozen.

Default thresholds (room cameras of the twin: 640x480, f ~ 350 px, body keypoints 3-10 m away
with 2D noise of a few px): sigma px at f px gives a lateral ray offset of sigma * z / f per axis,
e.g. 3 px -> 2.6 cm at 3 m, 6 cm at 7 m, 8.6 cm at 10 m; the perpendicular distance is Rayleigh.
``DEFAULT_TAU_M = 0.15`` keeps ~96 % of inlier rays at 3 px up to 7 m (P(d > tau) = e^-3.1) and
~78 % at 10 m, while a wrong detection (another joint, the other arm, a background blob, >= 30 cm
away) mostly falls outside; ``DEFAULT_ACCEPT_M = 0.10`` is above the mean inlier distance
(1.25 sigma) at 3 px up to ~8 m. Tighten both for closer cameras or better 2D keypoints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from reach.geometry.rotations import ArrayInput, _restore, _shape, _to_torch
from reach.geometry.triangulate import ray_distances, triangulate_rays_dlt

__all__ = [
    "DEFAULT_ACCEPT_M",
    "DEFAULT_TAU_M",
    "EXHAUSTIVE_MAX_VIEWS",
    "METHODS",
    "TriangulationResult",
    "mirrored_views",
    "triangulate_robust",
]

METHODS = ("paper", "consensus")
DEFAULT_TAU_M = 0.15
DEFAULT_ACCEPT_M = 0.10
_MAX_CHUNK_ELEMENTS = 1 << 20  # points per chunk x pairs x cameras
#: hypothesis scores (count - mean d^2 / tau^2) closer than this are a tie (the first pair wins):
#: 1e-6 tau^2 is 2e-8 m^2 at the default tau, far below any physical difference, far above float noise
TIE = 1e-6
#: :func:`mirrored_views` scores all 2^(C-1) view assignments up to this many views (128), searches above
EXHAUSTIVE_MAX_VIEWS = 8


@dataclass(frozen=True)
class TriangulationResult:
    """Result of :func:`triangulate_robust` (numpy arrays for numpy input, torch tensors otherwise).

    Fields:
        points: ``(P, 3)`` world points [m]; NaN where fewer than 2 cameras were selected.
        inliers: ``(P, C)`` bool, the cameras the point was triangulated from.
        error_m: ``(P,)`` mean perpendicular distance [m] from the point to the inlier rays (NaN if none).
        ok: ``(P,)`` bool, ``n_views >= min_views`` and ``error_m < accept_m`` (and, for
            "consensus", an unambiguous best hypothesis).
        n_views: ``(P,)`` int64, number of inlier cameras.
    """

    points: Any
    inliers: Any
    error_m: Any
    ok: Any
    n_views: Any


def triangulate_robust(
    origins: ArrayInput,
    dirs: ArrayInput,
    weights: ArrayInput | None = None,
    *,
    method: str = "consensus",
    tau_m: float = DEFAULT_TAU_M,
    accept_m: float = DEFAULT_ACCEPT_M,
    min_views: int = 2,
    refine_iters: int = 3,
) -> TriangulationResult:
    """Triangulate P points from C rays each, selecting the reliable cameras per point.

    Args:
        origins: ``(P, C, 3)`` (or ``(C, 3)``, broadcast) ray origins = camera centres, world [m].
        dirs: ``(P, C, 3)`` ray directions, world (normalised internally).
        weights: ``(P, C)`` non-negative view weights/confidences (broadcastable; None = all 1);
            0 or NaN = view missing.
        method: ``"paper"`` or ``"consensus"`` (see the module docstring).
        tau_m: [m] a ray within ``tau_m`` of a point supports it (pair error threshold for "paper").
        accept_m: [m] a point is accepted when its error is below ``accept_m``.
        min_views: a point needs at least this many inlier cameras to be accepted (>= 2).
        refine_iters: IRLS rounds of the "consensus" method (ignored by "paper").
    Returns:
        :class:`TriangulationResult`.
    Raises:
        ValueError: bad shapes, negative weights, unknown method, non-positive thresholds.
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    if not tau_m > 0 or not accept_m > 0:
        raise ValueError(f"tau_m, accept_m: expected > 0 [m], got {tau_m}, {accept_m}")
    if isinstance(min_views, bool) or int(min_views) != min_views or min_views < 2:
        raise ValueError(f"min_views: expected an int >= 2, got {min_views!r}")
    if isinstance(refine_iters, bool) or int(refine_iters) != refine_iters or refine_iters < 0:
        raise ValueError(f"refine_iters: expected an int >= 0, got {refine_iters!r}")
    ds = _shape(dirs)
    if len(ds) != 3 or ds[2] != 3:
        raise ValueError(f"dirs: expected shape (P, C, 3), got {ds}")
    (O, D, W), is_np = _to_torch(origins, dirs, weights)
    try:
        O = torch.broadcast_to(O, D.shape)
    except RuntimeError:
        raise ValueError(
            f"origins: expected shape (P, C, 3) or (C, 3) matching dirs {ds}, got {tuple(O.shape)}"
        ) from None
    if W is None:
        W = torch.ones(D.shape[:2], dtype=D.dtype, device=D.device)
    try:
        W = torch.broadcast_to(W, D.shape[:2])
    except RuntimeError:
        raise ValueError(f"weights: expected shape (P, C) = {ds[:2]}, got {tuple(W.shape)}") from None
    if bool((W < 0).any()):
        raise ValueError("weights: must be non-negative (0 or NaN = view missing)")
    valid = (
        torch.isfinite(O).all(-1)
        & torch.isfinite(D).all(-1)
        & (torch.linalg.norm(D, dim=-1) > 0)
        & torch.isfinite(W)
        & (W > 0)
    )
    O = torch.where(valid[..., None], O, torch.zeros_like(O))
    D = torch.where(valid[..., None], D, torch.zeros_like(D))
    D = D / torch.linalg.norm(D, dim=-1, keepdim=True).clamp(min=torch.finfo(D.dtype).tiny)
    W = torch.where(valid, W, torch.zeros_like(W))

    P, C = ds[0], ds[1]
    pairs = torch.combinations(torch.arange(C, device=D.device), 2)  # (K, 2), lexicographic
    chunk = max(1, _MAX_CHUNK_ELEMENTS // max(1, len(pairs) * C))
    outs = [
        _solve(
            O[s : s + chunk],
            D[s : s + chunk],
            W[s : s + chunk],
            valid[s : s + chunk],
            pairs,
            method,
            tau_m,
            refine_iters,
        )
        for s in range(0, P, chunk)
    ]
    X, sel, err, unambiguous = (
        (torch.cat(parts) for parts in zip(*outs))
        if outs
        else (D.new_zeros((0, 3)), valid.clone(), D.new_zeros((0,)), torch.zeros(0, dtype=torch.bool, device=D.device))
    )
    n_views = sel.sum(-1)
    ok = (n_views >= min_views) & (err < accept_m) & torch.isfinite(X).all(-1) & unambiguous
    return TriangulationResult(*(_restore(v, is_np) for v in (X, sel, err, ok, n_views)))


def _fit(O: torch.Tensor, D: torch.Tensor, W: torch.Tensor, sel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Weighted ray DLT over the selected views -> (X (n, 3), mean distance to selected rays (n,))."""
    X = triangulate_rays_dlt(O, D, W * sel)
    return X, _mean_distance(X, O, D, sel)


def _mean_distance(X: torch.Tensor, O: torch.Tensor, D: torch.Tensor, sel: torch.Tensor) -> torch.Tensor:
    d = ray_distances(X, O, D)
    n = sel.sum(-1)
    s = torch.where(sel, d, torch.zeros_like(d)).sum(-1)
    return torch.where(n > 0, s / n.clamp(min=1), torch.full_like(s, float("nan")))


def _pair_midpoints(
    O: torch.Tensor, D: torch.Tensor, valid: torch.Tensor, pairs: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Closest-point midpoints of every camera pair's two rays (= the unweighted 2-ray DLT).

    O, D: ``(n, C, 3)`` (D unit or zero); valid ``(n, C)``; pairs ``(K, 2)``.
    Returns ``X (n, K, 3)`` [m], the 2-view error ``(n, K)`` = half the rays' gap = mean distance
    of X to the two rays [m], and ``ok (n, K)`` (both views valid, rays not parallel).
    """
    o1, o2, d1, d2 = O[:, pairs[:, 0]], O[:, pairs[:, 1]], D[:, pairs[:, 0]], D[:, pairs[:, 1]]
    w = o1 - o2
    b, d, e = (d1 * d2).sum(-1), (d1 * w).sum(-1), (d2 * w).sum(-1)
    den = 1 - b * b
    ok = valid[:, pairs[:, 0]] & valid[:, pairs[:, 1]] & (den > 1e-10)
    den = torch.where(ok, den, torch.ones_like(den))
    p1 = o1 + ((b * e - d) / den)[..., None] * d1
    p2 = o2 + ((e - b * d) / den)[..., None] * d2
    nan = torch.full_like(den, float("nan"))
    X = torch.where(ok[..., None], (p1 + p2) / 2, nan[..., None])
    return X, torch.where(ok, torch.linalg.norm(p1 - p2, dim=-1) / 2, nan), ok


def _sq_distances_to_all_rays(X: torch.Tensor, O: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """Squared distances ``(n, K, C)`` [m^2] of points ``X (n, K, 3)`` to rays ``O, D (n, C, 3)`` (D unit).

    ``|v|^2 - (v.d)^2`` with ``v = X - o`` expanded into batched products (no (n, K, C, 3)
    intermediate); coordinates are centred on the mean camera centre first to limit cancellation
    (may come out slightly negative for a point on a ray).
    """
    c = O.mean(1, keepdim=True)
    X, O = X - c, O - c
    vd = torch.einsum("nki,nci->nkc", X, D) - (O * D).sum(-1)[:, None]
    v2 = (X * X).sum(-1)[..., None] - 2 * torch.einsum("nki,nci->nkc", X, O) + (O * O).sum(-1)[:, None]
    return v2 - vd * vd


def _solve(
    O: torch.Tensor,
    D: torch.Tensor,
    W: torch.Tensor,
    valid: torch.Tensor,
    pairs: torch.Tensor,
    method: str,
    tau: float,
    refine_iters: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One chunk: O, D (n, C, 3) with D unit (zero where invalid); W, valid (n, C).

    Returns X (n, 3), selected views (n, C), error (n,), unambiguous (n,).
    """
    n, C = valid.shape
    if len(pairs) == 0:  # a single camera: nothing to triangulate
        return (
            O.new_full((n, 3), float("nan")),
            torch.zeros_like(valid),
            O.new_full((n,), float("nan")),
            torch.zeros(n, dtype=torch.bool, device=O.device),
        )
    Xp, pair_err, pair_ok = _pair_midpoints(O, D, valid, pairs)  # (n, K, 3), (n, K), (n, K)
    if method == "paper":
        reliable = pair_ok & (pair_err < tau)
        incidence = torch.zeros(len(pairs), C, dtype=O.dtype, device=O.device)
        incidence[torch.arange(len(pairs)), pairs[:, 0]] = 1
        incidence[torch.arange(len(pairs)), pairs[:, 1]] = 1
        sel = ((reliable.to(O.dtype) @ incidence) > 0) & valid
        X, err = _fit(O, D, W, sel)
        return X, sel, err, torch.ones(n, dtype=torch.bool, device=O.device)

    dist2 = _sq_distances_to_all_rays(torch.nan_to_num(Xp), O, D)  # (n, K, C)
    support = valid[:, None] & (dist2 < tau * tau)
    count = torch.where(pair_ok, support.sum(-1), 0)
    # tie-break: smaller mean squared distance of the supporting rays (< tau^2, so count dominates)
    mean_d2 = (dist2 * support).sum(-1) / count.clamp(min=1)
    key = torch.where(count >= 2, count.to(O.dtype) - mean_d2 / tau**2, torch.full_like(mean_d2, -float("inf")))
    best = (key >= key.max(-1, keepdim=True).values - TIE).to(torch.uint8).argmax(-1)  # the first of the tied
    rows = torch.arange(n, device=O.device)
    found = torch.isfinite(key[rows, best])
    sel = support[rows, best] & found[:, None]
    # ambiguous: another hypothesis with as many supporting cameras sits elsewhere (> 2 tau away)
    rival = (count == count[rows, best][:, None]) & (count >= 2)
    far = torch.linalg.norm(torch.nan_to_num(Xp) - Xp[rows, best][:, None], dim=-1) > 2 * tau
    unambiguous = found & ~(rival & far).any(-1)
    X = triangulate_rays_dlt(O, D, W * sel)
    scale = tau / 2
    for _ in range(refine_iters):
        d = ray_distances(X, O, D)
        S = valid & (d < tau)
        rw = torch.where(S, W / (1 + (d / scale) ** 2), torch.zeros_like(W))
        Xn, vn = triangulate_rays_dlt(O, D, rw, return_valid=True)
        keep = vn & (S.sum(-1) >= 2)
        X = torch.where(keep[:, None], Xn, X)
        sel = torch.where(keep[:, None], S, sel)
    return X, sel, _mean_distance(X, O, D, sel), unambiguous


def mirror_views(
    origins: np.ndarray, dirs: np.ndarray, weights: np.ndarray, mirrored: np.ndarray, mirror: Sequence[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rays ``(Q, K, C, 3)`` and weights ``(Q, K, C)`` with each keypoint's and its twin's
    (``mirror``) traded in the views ``mirrored (Q, C)`` says (:func:`mirrored_views`)."""
    Q, K, C = np.shape(weights)
    src = np.where(mirrored[:, None, :], np.asarray(mirror)[None, :, None], np.arange(K)[None, :, None])
    q, c = np.arange(Q)[:, None, None], np.arange(C)[None, None, :]
    return origins[q, src, c], dirs[q, src, c], weights[q, src, c]


def mirrored_views(
    origins: np.ndarray,
    dirs: np.ndarray,
    weights: np.ndarray,
    mirror: Sequence[int],
    *,
    tau_m: float = DEFAULT_TAU_M,
) -> np.ndarray:
    """Which views name the two sides of a symmetric skeleton the other way round, per frame.

    A 2D keypoint detector that sees a person from behind or from above may swap every left and
    right keypoint of one view (the COCO pairs at once); triangulating each keypoint on its own
    then mixes the sides. Each assignment of "as detected" or "mirrored" to the views is scored
    per frame by triangulating the sided keypoints (``mirror[j] != j``) robustly ("consensus")
    under it: the cost is ``sum_j sum_c min(d(X_j, ray_jc), tau_m)`` over the frame's present
    sided views (``tau_m`` for a keypoint that does not triangulate). A mirror of every view is
    the same skeleton with its labels swapped, which the rays cannot tell (the caller decides
    it, e.g. from the chest cameras in ``reach triangulate``), so the answer is relative to
    view 0, which stays as detected.

    Up to :data:`EXHAUSTIVE_MAX_VIEWS` views every one of the ``2^(C-1)`` assignments is scored
    and the cheapest kept (ties: fewer mirrored views, so a frame without evidence stays as
    detected). Above, that count explodes (32768 for 16 cameras), and the search is a descent
    from "all as detected": each round toggles, per frame, the one view (view 0 included) that
    lowers the cost most, until no toggle helps; a frame that ends with view 0 mirrored is
    mirrored back whole. ``C`` triangulations per round, a few rounds.

    Args:
        origins, dirs: ``(Q, K, C, 3)`` world rays of K keypoints in C views over Q frames [m].
        weights: ``(Q, K, C)`` view weights; 0 or NaN = missing.
        mirror: ``(K,)`` the index of each keypoint's other-side twin (itself for a midline one).
        tau_m: [m] the agreement radius (as :func:`triangulate_robust`).
    Returns:
        ``(Q, C)`` bool: the views whose labels are to be mirrored in each frame.
    """
    Q, K, C = np.shape(weights)
    mirror_idx = np.asarray(mirror, dtype=np.int64)
    if np.shape(dirs) != (Q, K, C, 3) or np.shape(origins) != (Q, K, C, 3) or mirror_idx.shape != (K,):
        raise ValueError(
            f"origins, dirs: expected (Q, K, C, 3) = {(Q, K, C, 3)} and mirror ({K},), got "
            f"{np.shape(origins)}, {np.shape(dirs)}, {mirror_idx.shape}"
        )
    if sorted(mirror_idx.tolist()) != list(range(K)) or (mirror_idx[mirror_idx] != np.arange(K)).any():
        raise ValueError(
            f"mirror: expected a permutation of 0..{K - 1} that is its own inverse, got {mirror_idx.tolist()}"
        )
    sided = np.flatnonzero(mirror_idx != np.arange(K))
    present = np.isfinite(weights) & (weights > 0)
    qi, ci = np.arange(Q)[:, None, None], np.arange(C)[None, None, :]

    def cost(flip: np.ndarray) -> np.ndarray:
        """``(Q, C)`` bool assignment -> ``(Q,)`` cost [m]."""
        src = np.where(flip[:, None, :], mirror_idx[sided][None, :, None], sided[None, :, None])  # (Q, S, C)
        O, D, W = origins[qi, src, ci], dirs[qi, src, ci], weights[qi, src, ci]  # (Q, S, C, ...)
        res = triangulate_robust(
            O.reshape(-1, C, 3), D.reshape(-1, C, 3), W.reshape(-1, C), tau_m=tau_m, accept_m=tau_m, min_views=2
        )
        X = res.points.reshape(Q, len(sided), 3)
        dist = np.minimum(np.nan_to_num(ray_distances(X, O, D), nan=tau_m), tau_m)
        total: np.ndarray = np.where(present[qi, src, ci], dist, 0.0).sum((1, 2))
        return total

    if C <= EXHAUSTIVE_MAX_VIEWS:
        hyps = np.array(
            [[c > 0 and (h >> (c - 1)) & 1 for c in range(C)] for h in range(2 ** (C - 1))], bool
        )  # view 0 as detected
        hyps = hyps[np.argsort(hyps.sum(1), kind="stable")]  # fewer mirrored views first
        costs = np.stack([cost(np.broadcast_to(flip, (Q, C))) for flip in hyps], 1)  # (Q, H)
        chosen: np.ndarray = hyps[np.argmax(costs <= costs.min(1, keepdims=True) + TIE * tau_m, axis=1)]
        return chosen
    flip = np.zeros((Q, C), bool)
    current = cost(flip)
    for _ in range(C):
        toggled = np.stack([cost(flip ^ (np.arange(C) == c)) for c in range(C)], 1)  # (Q, C)
        best = toggled.argmin(1)
        better = toggled[np.arange(Q), best] < current - TIE * tau_m
        if not better.any():
            break
        flip[better, best[better]] ^= True
        current = np.where(better, toggled[np.arange(Q), best], current)
    flip ^= flip[:, :1]  # relative to view 0
    return flip
