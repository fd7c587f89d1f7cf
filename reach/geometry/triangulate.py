"""Multi-view triangulation: weighted ray midpoint (ray-form DLT), pixel DLT, ray distances.

Work on undistorted rays (``camera.pixel_rays_world``), not on distorted pixels. All functions
are vectorised over leading dims (no Python loop over points), accept numpy arrays or torch
tensors and return the same kind (torch: differentiable, dtype/device kept).

Invalid views — weight 0, or NaN/inf in a view's origin, direction or pixel — are ignored. A point
with fewer than 2 valid views, or whose valid rays are (nearly) parallel, comes back as NaN
(no exception), so batched callers can filter afterwards.
"""

from __future__ import annotations

from typing import Literal, cast, overload

import torch

from reach.geometry.rotations import (
    ArrayInput,
    ArrayOrTensor,
    ArrayT,
    _check_shape,
    _restore,
    _shape,
    _to_torch,
)

__all__ = ["triangulate_rays_dlt", "triangulate_pixels_dlt", "ray_distances"]


def _view_weights(
    w: torch.Tensor | None, shape: torch.Size, dtype: torch.dtype, device: torch.device, finite: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    if w is None:
        w = torch.ones(shape, dtype=dtype, device=device)
    else:
        try:
            w = torch.broadcast_to(w, shape)
        except RuntimeError:
            raise ValueError(
                f"weights: expected shape broadcastable to {tuple(shape)} (..., V), got {tuple(w.shape)}"
            ) from None
        if bool((w < 0).any()):
            raise ValueError("weights: must be non-negative")
    ok = finite & (w > 0) & torch.isfinite(w)
    return torch.where(ok, w, torch.zeros_like(w)), ok


def _unit(d: torch.Tensor) -> torch.Tensor:
    n = torch.linalg.norm(d, dim=-1, keepdim=True)
    return d / torch.where(n > 0, n, torch.ones_like(n))


@overload
def triangulate_rays_dlt(
    origins: ArrayT,
    dirs: ArrayT,
    weights: ArrayT | None = ...,
    cond_tol: float = ...,
    return_valid: Literal[False] = ...,
) -> ArrayT: ...
@overload
def triangulate_rays_dlt(
    origins: ArrayT, dirs: ArrayT, weights: ArrayT | None = ..., cond_tol: float = ..., *, return_valid: Literal[True]
) -> tuple[ArrayT, ArrayT]: ...
def triangulate_rays_dlt(
    origins: ArrayInput,
    dirs: ArrayInput,
    weights: ArrayInput | None = None,
    cond_tol: float = 1e-10,
    return_valid: bool = False,
) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
    """Weighted least-squares point nearest to V rays (ray form of the DLT).

    Minimises ``sum_v w_v |(I - d_v d_v^T)(X - o_v)|^2`` (squared perpendicular distances), i.e.
    solves ``(sum_v w_v A_v) X = sum_v w_v A_v o_v`` with ``A_v = I - d_v d_v^T``.

    Args:
        origins: ``(..., V, 3)`` ray origins (camera centres) [m], broadcast with ``dirs``.
        dirs: ``(..., V, 3)`` ray directions (normalised internally; zero-length = invalid).
        weights: optional ``(..., V)`` non-negative weights (0 = ignore the view).
        cond_tol: a point is invalid when the smallest eigenvalue of the normal matrix is below
            ``cond_tol`` times its largest (parallel rays).
        return_valid: also return the ``(...)`` bool mask.
    Returns:
        ``X (..., 3)`` [m]; NaN where fewer than 2 valid views or the rays are parallel [, valid].
    """
    _check_shape(origins, "origins", (3,))
    _check_shape(dirs, "dirs", (3,))
    for name, a in (("origins", origins), ("dirs", dirs)):
        if len(_shape(a)) < 2:
            raise ValueError(f"{name}: expected shape (..., V, 3), got {_shape(a)}")
    (O, Dr, W), is_np = _to_torch(origins, dirs, weights)
    try:
        O, Dr = torch.broadcast_tensors(O, Dr)  # type: ignore[no-untyped-call]  # unannotated in torch
    except RuntimeError:
        raise ValueError(f"origins, dirs: shapes {tuple(O.shape)} and {tuple(Dr.shape)} do not broadcast") from None
    finite = torch.isfinite(O).all(-1) & torch.isfinite(Dr).all(-1) & (torch.linalg.norm(Dr, dim=-1) > 0)
    W, ok = _view_weights(W, O.shape[:-1], O.dtype, O.device, finite)
    O = torch.where(ok[..., None], O, torch.zeros_like(O))
    d = _unit(torch.where(ok[..., None], Dr, torch.zeros_like(Dr)))
    eye = torch.eye(3, dtype=O.dtype, device=O.device)
    A = eye - d[..., :, None] * d[..., None, :]  # (..., V, 3, 3)
    A = A * W[..., None, None]
    M = A.sum(-3)
    b = (A @ O[..., None])[..., 0].sum(-2)
    ev = torch.linalg.eigvalsh(M.detach())
    valid = (ok.sum(-1) >= 2) & (ev[..., 0] > cond_tol * ev[..., 2])
    M = torch.where(valid[..., None, None], M, eye.expand_as(M))
    X = torch.linalg.solve(M, b)
    X = torch.where(valid[..., None], X, torch.full_like(X, float("nan")))
    return _restore((X, valid) if return_valid else X, is_np)


@overload
def triangulate_pixels_dlt(
    P: ArrayT, uv: ArrayT, weights: ArrayT | None = ..., return_valid: Literal[False] = ...
) -> ArrayT: ...
@overload
def triangulate_pixels_dlt(
    P: ArrayT, uv: ArrayT, weights: ArrayT | None = ..., *, return_valid: Literal[True]
) -> tuple[ArrayT, ArrayT]: ...
def triangulate_pixels_dlt(
    P: ArrayInput, uv: ArrayInput, weights: ArrayInput | None = None, return_valid: bool = False
) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
    """Classic homogeneous DLT from undistorted pixels and 3x4 projection matrices.

    Each valid view contributes the rows ``sqrt(w) (u P_3 - P_1)`` and ``sqrt(w) (v P_3 - P_2)``;
    X is the right singular vector of the smallest singular value, dehomogenised. (Algebraic
    error: prefer :func:`triangulate_rays_dlt` for wide-angle/fisheye cameras.)

    Args:
        P: ``(..., V, 3, 4)`` projection matrices ``K [R | t]`` (undistorted pixels), broadcast
            with ``uv``'s leading dims.
        uv: ``(..., V, 2)`` undistorted pixel coordinates (NaN = view missing).
        weights: optional ``(..., V)`` non-negative weights.
        return_valid: also return the ``(...)`` bool mask.
    Returns:
        ``X (..., 3)``; NaN with fewer than 2 valid views or a point at infinity [, valid].
    """
    _check_shape(P, "P", (3, 4))
    _check_shape(uv, "uv", (2,))
    if len(_shape(P)) < 3:
        raise ValueError(f"P: expected shape (..., V, 3, 4), got {_shape(P)}")
    if len(_shape(uv)) < 2:
        raise ValueError(f"uv: expected shape (..., V, 2), got {_shape(uv)}")
    (Pt, x, W), is_np = _to_torch(P, uv, weights)
    batch = torch.broadcast_shapes(Pt.shape[:-2], x.shape[:-1])  # type: ignore[no-untyped-call]  # unannotated in torch
    Pt = torch.broadcast_to(Pt, batch + (3, 4))
    x = torch.broadcast_to(x, batch + (2,))
    finite = torch.isfinite(x).all(-1) & torch.isfinite(Pt).flatten(-2).all(-1)
    W, ok = _view_weights(W, batch, x.dtype, x.device, finite)
    x = torch.where(ok[..., None], x, torch.zeros_like(x))
    Pt = torch.where(ok[..., None, None], Pt, torch.zeros_like(Pt))
    sw = torch.sqrt(W)[..., None]
    r1 = (x[..., 0:1] * Pt[..., 2, :] - Pt[..., 0, :]) * sw
    r2 = (x[..., 1:2] * Pt[..., 2, :] - Pt[..., 1, :]) * sw
    A = torch.stack([r1, r2], dim=-2).flatten(-3, -2)  # (..., 2V, 4)
    # normalise row scale per point for conditioning (does not change the null vector)
    scale = A.detach().abs().amax(dim=(-1, -2), keepdim=True)
    A = A / torch.where(scale > 0, scale, torch.ones_like(scale))
    _, _, Vh = torch.linalg.svd(A, full_matrices=True)
    Xh = Vh[..., -1, :]
    wh = Xh[..., 3:4]
    valid = (ok.sum(-1) >= 2) & (wh[..., 0].detach().abs() > 1e-12 * torch.linalg.norm(Xh.detach(), dim=-1))
    X = Xh[..., :3] / torch.where(valid[..., None], wh, torch.ones_like(wh))
    X = torch.where(valid[..., None], X, torch.full_like(X, float("nan")))
    return _restore((X, valid) if return_valid else X, is_np)


def ray_distances(X: ArrayT, origins: ArrayT, dirs: ArrayT) -> ArrayT:
    """Perpendicular distance of points to rays (treated as infinite lines).

    Args:
        X: ``(..., 3)`` points [m].
        origins: ``(..., V, 3)`` ray origins, broadcast with ``X[..., None, :]``.
        dirs: ``(..., V, 3)`` ray directions (normalised internally).
    Returns:
        ``(..., V)`` distances ``|d x (X - o)|`` [m] (NaN for NaN inputs or zero-length dirs).
    """
    _check_shape(X, "X", (3,))
    _check_shape(origins, "origins", (3,))
    _check_shape(dirs, "dirs", (3,))
    (Xt, O, Dr), is_np = _to_torch(X, origins, dirs)
    n = torch.linalg.norm(Dr, dim=-1, keepdim=True)
    d = Dr / torch.where(n > 0, n, torch.full_like(n, float("nan")))
    v = Xt[..., None, :] - O
    dist = torch.linalg.norm(torch.linalg.cross(*torch.broadcast_tensors(d, v), dim=-1), dim=-1)  # type: ignore[no-untyped-call]  # unannotated in torch
    return cast(ArrayT, _restore(dist, is_np))
