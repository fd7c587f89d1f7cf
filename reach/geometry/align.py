"""Similarity (Umeyama) alignment, trajectory errors (ATE, rotation error).

Convention
----------
:func:`umeyama` returns ``Similarity(s, R, t)`` with ``dst ≈ s R src + t`` (Umeyama 1991; also
evo's and pycolmap's convention). The REACH paper writes the chest-trajectory alignment as
``t_M ≈ s (R t_S + t_paper)``, hence ``t_paper = t / s``: see :func:`paper_translation` and
:func:`similarity_from_paper`.

All functions accept numpy arrays or torch tensors (batched over leading dims) and return the same
kind; torch inputs keep dtype/device and are differentiable (through an SVD: gradients are
ill-conditioned when singular values of the cross-covariance coincide).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import torch

from reach.geometry.rotations import (
    ArrayInput,
    ArrayOrTensor,
    ArrayT,
    _check_shape,
    _geodesic_angle_t,
    _restore,
    _shape,
    _to_torch,
)

__all__ = [
    "DegenerateAlignmentError",
    "Similarity",
    "umeyama",
    "apply_similarity",
    "paper_translation",
    "similarity_from_paper",
    "ate_rmse",
    "RotationErrorStats",
    "rotation_errors",
]

_ON_DEGENERATE = ("raise", "nan", "ignore")


class DegenerateAlignmentError(ValueError):
    """The similarity is not determined: < 3 weighted points, coincident or collinear points."""


@dataclass(frozen=True)
class Similarity:
    """``x -> s R x + t``. ``s (...)`` scale, ``R (..., 3, 3)`` rotation, ``t (..., 3)`` [m].

    Arrays are numpy or torch, matching the inputs that produced them.
    """

    s: Any
    R: Any
    t: Any

    def apply(self, X: ArrayInput) -> ArrayOrTensor:
        """Transform points ``X (..., N, 3)`` (leading dims broadcast with the batch) -> ``(..., N, 3)``."""
        return apply_similarity(self, X)

    def inverse(self) -> Similarity:
        """``x -> (1/s) R^T (x - t)``."""
        (s, R, t), is_np = _to_torch(self.s, self.R, self.t)
        Rt = R.transpose(-1, -2)
        t_inv = -(Rt @ t[..., None])[..., 0] / s[..., None]
        return Similarity(*_restore((1.0 / s, Rt, t_inv), is_np))

    def matrix(self) -> ArrayOrTensor:
        """Homogeneous ``(..., 4, 4)`` matrix ``[[s R, t], [0, 1]]``."""
        (s, R, t), is_np = _to_torch(self.s, self.R, self.t)
        top = torch.cat([s[..., None, None] * R, t[..., :, None]], dim=-1)
        bottom = torch.zeros(top.shape[:-2] + (1, 4), dtype=top.dtype, device=top.device)
        bottom[..., 0, 3] = 1.0
        return _restore(torch.cat([top, bottom], dim=-2), is_np)


def apply_similarity(sim: Similarity, X: ArrayInput) -> ArrayOrTensor:
    """``s R X + t`` for points ``X (..., N, 3)``; sim batch dims ``(...)`` broadcast with X's."""
    _check_shape(X, "X", (3,))
    if len(_shape(X)) < 2:
        raise ValueError(f"X: expected shape (..., N, 3), got {_shape(X)}")
    (Xt, s, R, t), is_np = _to_torch(X, sim.s, sim.R, sim.t)
    out: torch.Tensor = s[..., None, None] * (Xt @ R.transpose(-1, -2)) + t[..., None, :]
    return _restore(out, is_np)


def paper_translation(sim: Similarity) -> ArrayOrTensor:
    """The paper's translation ``t_paper = t / s`` (paper form: ``y = s (R x + t_paper)``), ``(..., 3)``."""
    (s, t), is_np = _to_torch(sim.s, sim.t)
    out: torch.Tensor = t / s[..., None]
    return _restore(out, is_np)


def similarity_from_paper(s: ArrayInput, R: ArrayInput, t_paper: ArrayInput) -> Similarity:
    """Build ``Similarity(s, R, s * t_paper)`` from the paper's ``y = s (R x + t_paper)``."""
    _check_shape(R, "R", (3, 3))
    _check_shape(t_paper, "t_paper", (3,))
    (st, Rt, tt), is_np = _to_torch(s, R, t_paper)
    return Similarity(*_restore((st, Rt, st[..., None] * tt), is_np))


def _spread_flags(
    P: torch.Tensor, wn: torch.Tensor, rank_tol: float, coincident_tol: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """(coincident, collinear) masks (...) from the weighted principal spreads of P (..., N, 3)."""
    mu = (wn[..., None] * P).sum(-2)
    C = P - mu[..., None, :]
    cov = (C * wn[..., None]).transpose(-1, -2) @ C
    ev = torch.linalg.eigvalsh(cov.detach()).clamp_min(0).sqrt()  # ascending principal std devs
    scale = 1.0 + ((wn * (P.detach() ** 2).sum(-1)).sum(-1)).sqrt()
    coincident = ~(ev[..., 2] > coincident_tol * scale)
    collinear = ~coincident & ~(ev[..., 1] > rank_tol * ev[..., 2])
    return coincident, collinear


def umeyama(
    src: ArrayInput,
    dst: ArrayInput,
    weights: ArrayInput | None = None,
    with_scale: bool = True,
    allow_reflection: bool = False,
    on_degenerate: str = "raise",
    rank_tol: float = 1e-6,
    coincident_tol: float = 1e-12,
) -> Similarity:
    """Least-squares similarity ``dst ≈ s R src + t`` (Umeyama 1991), batched.

    Minimises ``sum_i w_i |dst_i - (s R src_i + t)|^2``.

    Args:
        src, dst: ``(..., N, 3)`` corresponding points (leading dims broadcast).
        weights: optional ``(..., N)`` non-negative weights; zero-weight points are ignored (their
            coordinates may be NaN).
        with_scale: estimate ``s`` (else ``s = 1``, a rigid fit).
        allow_reflection: skip the det-sign fix, so ``R`` may have det -1 (FreiHAND evaluator
            style). Default: proper rotation (det +1). With reflections allowed, coplanar inputs
            leave the handedness arbitrary.
        on_degenerate: what to do for batch entries with < 3 positively weighted points, or
            coincident / collinear ``src`` or ``dst`` (second principal spread <= ``rank_tol``
            times the first; first <= ``coincident_tol * (1 + rms |p|)``): ``'raise'``
            :class:`DegenerateAlignmentError`; ``'nan'``: NaN ``s, R, t`` for those entries only;
            ``'ignore'``: return whatever the SVD gives.
    Returns:
        :class:`Similarity` with ``s (...)``, ``R (..., 3, 3)``, ``t (..., 3)``.
    """
    if on_degenerate not in _ON_DEGENERATE:
        raise ValueError(f"on_degenerate: expected one of {_ON_DEGENERATE}, got {on_degenerate!r}")
    for name, a in (("src", src), ("dst", dst)):
        _check_shape(a, name, (3,))
        if len(_shape(a)) < 2:
            raise ValueError(f"{name}: expected shape (..., N, 3), got {_shape(a)}")
    (S, D, W), is_np = _to_torch(src, dst, weights)
    try:
        S, D = torch.broadcast_tensors(S, D)  # type: ignore[no-untyped-call]  # unannotated in torch
    except RuntimeError:
        raise ValueError(f"src, dst: shapes {tuple(S.shape)} and {tuple(D.shape)} do not broadcast") from None
    batch, n = S.shape[:-2], S.shape[-2]
    if W is None:
        W = torch.ones(S.shape[:-1], dtype=S.dtype, device=S.device)
    else:
        try:
            W = torch.broadcast_to(W, S.shape[:-1])
        except RuntimeError:
            raise ValueError(
                f"weights: expected shape broadcastable to {tuple(S.shape[:-1])}, got {tuple(W.shape)}"
            ) from None
        if bool((W < 0).any()) or bool(torch.isnan(W).any()):
            raise ValueError("weights: must be non-negative and not NaN")
    use = W > 0
    S = torch.where(use[..., None], S, torch.zeros_like(S))
    D = torch.where(use[..., None], D, torch.zeros_like(D))
    count = use.sum(-1)
    wsum = W.sum(-1)
    wn = W / torch.where(wsum > 0, wsum, torch.ones_like(wsum))[..., None]

    mu_s = (wn[..., None] * S).sum(-2)
    mu_d = (wn[..., None] * D).sum(-2)
    Sc = S - mu_s[..., None, :]
    Dc = D - mu_d[..., None, :]
    var_s = (wn * (Sc * Sc).sum(-1)).sum(-1)
    sigma = (Dc * wn[..., None]).transpose(-1, -2) @ Sc  # (..., 3, 3) = sum_i w_i dst_i src_i^T
    U, sv, Vh = torch.linalg.svd(sigma)
    fix = torch.ones_like(sv)
    if not allow_reflection:
        sign = torch.sign(torch.linalg.det(U.detach()) * torch.linalg.det(Vh.detach()))
        fix = torch.cat([fix[..., :2], torch.where(sign[..., None] < 0, -fix[..., 2:], fix[..., 2:])], dim=-1)
    R = (U * fix[..., None, :]) @ Vh
    if with_scale:
        s = (sv * fix).sum(-1) / torch.where(var_s > 0, var_s, torch.ones_like(var_s))
    else:
        s = torch.ones_like(var_s)
    t = mu_d - s[..., None] * (R @ mu_s[..., None])[..., 0]

    if on_degenerate != "ignore":
        few = count < 3
        s_coin, s_col = _spread_flags(S, wn, rank_tol, coincident_tol)
        d_coin, d_col = _spread_flags(D, wn, rank_tol, coincident_tol)
        bad = few | s_coin | s_col | d_coin | d_col
        if on_degenerate == "raise" and bool(bad.any()):
            idx = torch.nonzero(bad)[0].tolist() if bad.dim() else []
            at = f" (batch entry {tuple(idx)}, {int(bad.sum())} of {bad.numel()} degenerate)" if batch else ""
            first = tuple(idx)
            if bool(few[first]):
                why = f"fewer than 3 points with positive weight (N={n})"
            elif bool(s_coin[first] | d_coin[first]):
                why = f"{'src' if bool(s_coin[first]) else 'dst'} points are (nearly) coincident"
            else:
                why = f"{'src' if bool(s_col[first]) else 'dst'} points are (nearly) collinear: rotation about the line is undetermined"
            raise DegenerateAlignmentError(f"umeyama: {why}{at}")
        if on_degenerate == "nan":
            nan = float("nan")
            s = torch.where(bad, torch.full_like(s, nan), s)
            R = torch.where(bad[..., None, None], torch.full_like(R, nan), R)
            t = torch.where(bad[..., None], torch.full_like(t, nan), t)
    return Similarity(*_restore((s, R, t), is_np))


def ate_rmse(aligned: ArrayT, ref: ArrayT, mask: ArrayInput | None = None) -> ArrayT:
    """Absolute trajectory error: ``sqrt(mean_i |aligned_i - ref_i|^2)`` over N positions.

    Args:
        aligned, ref: ``(..., N, 3)`` positions [m] in the same frame (``aligned`` already mapped
            through the alignment, e.g. ``sim.apply(est)``).
        mask: optional ``(..., N)`` bool; only True positions count (all False -> NaN).
    Returns:
        ``(...)`` RMSE [m].
    """
    _check_shape(aligned, "aligned", (3,))
    _check_shape(ref, "ref", (3,))
    if _shape(aligned) != _shape(ref):
        raise ValueError(f"aligned, ref: shapes differ, {_shape(aligned)} vs {_shape(ref)}")
    if len(_shape(aligned)) < 2:
        raise ValueError(f"aligned: expected shape (..., N, 3), got {_shape(aligned)}")
    (A, B), is_np = _to_torch(aligned, ref)
    if mask is None:
        m = torch.ones(A.shape[:-1], dtype=torch.bool, device=A.device)
    else:
        m = torch.as_tensor(mask, device=A.device).to(torch.bool)
        if tuple(m.shape) != tuple(A.shape[:-1]):
            raise ValueError(f"mask: expected shape {tuple(A.shape[:-1])}, got {tuple(m.shape)}")
    e2 = torch.where(m, ((A - B) ** 2).sum(-1), torch.zeros_like(A[..., 0]))
    cnt = m.sum(-1).to(A.dtype)
    out = torch.sqrt(e2.sum(-1) / cnt)
    return cast(ArrayT, _restore(out, is_np))


@dataclass(frozen=True)
class RotationErrorStats:
    """Per-frame geodesic errors ``(..., N)`` and their mean / median ``(...)``, in degrees."""

    per_frame_deg: Any
    mean_deg: Any
    median_deg: Any


def rotation_errors(R_est: ArrayInput, R_ref: ArrayInput, R_align: ArrayInput | None = None) -> RotationErrorStats:
    """Orientation error of a trajectory after alignment (like evo's APE rotation part).

    Args:
        R_est, R_ref: ``(..., N, 3, 3)`` orientations as world_from_body rotations (body axes in
            world). For cam_from_world extrinsics pass their transposes.
        R_align: optional ``(..., 3, 3)`` rotation of the similarity mapping the estimate's world
            to the reference world (``sim.R`` from ``umeyama(est_pos, ref_pos)``); the aligned
            orientation is ``R_align @ R_est``.
    Returns:
        :class:`RotationErrorStats` with the geodesic angle of ``R_ref^T R_align R_est`` per frame
        and its mean and median (median interpolates for even N, like numpy) [deg].
    """
    _check_shape(R_est, "R_est", (3, 3))
    _check_shape(R_ref, "R_ref", (3, 3))
    if R_align is not None:
        _check_shape(R_align, "R_align", (3, 3))
    (A, B, G), is_np = _to_torch(R_est, R_ref, R_align)
    if G is not None:
        A = G[..., None, :, :] @ A
    ang = torch.rad2deg(_geodesic_angle_t(A, B))
    if ang.dim() == 0:
        ang = ang[None]
    return RotationErrorStats(*_restore((ang, ang.mean(-1), torch.quantile(ang, 0.5, dim=-1)), is_np))
