"""Camera models: pinhole + OpenCV radial-tangential distortion, and OpenCV fisheye (Kannala–Brandt).

Frames and units
----------------
* Camera frame: OpenCV (x right, y down, z forward). Extrinsics are cam_from_world:
  ``x_cam = R @ x_world + t`` (metres). The camera centre in world is ``-R^T t``.
* Pixels: ``u`` = column, ``v`` = row, OpenCV pixel-centre convention: integer coordinates are
  pixel *centres*; the image spans ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.
* ``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` maps normalised (distorted) coordinates to
  pixels: ``u = fx x + s y + cx``, ``v = fy y + cy``. (OpenCV's projectPoints ignores skew ``s``;
  with ``s = 0`` our projections equal OpenCV's.)
* Distortion ``dist`` (pinhole): OpenCV order ``k1, k2, p1, p2[, k3[, k4, k5, k6]]`` (length 4,
  5 or 8; missing k3 is 0). Fisheye ``D = (k1, k2, k3, k4)`` as in ``cv2.fisheye``:
  ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)``, distorted normalised
  point ``= theta_d * (x, y) / sqrt(x^2 + y^2)``, with ``theta = atan2(sqrt(x^2 + y^2), z)``
  (the angle off the optical axis, valid beyond 90 degrees, unlike OpenCV's ``atan(r)``).

numpy / torch
-------------
Every function and method accepts numpy arrays or torch tensors and returns the same kind.
Torch inputs keep their dtype (float32/float64) and device and are differentiable; numpy inputs are
computed in float64. Camera dataclasses store their parameters as numpy float64 arrays, so
gradients flow to the points/pixels, not to the camera parameters (use the pure functions
:func:`distort_radtan` etc. with tensor coefficients to differentiate w.r.t. those).

Invalid points (behind a pinhole camera, beyond a fisheye's ``max_theta``, beyond the radius
where the radial distortion stops being monotonic, or pixels outside the lens circle) come back
as NaN; pass ``return_valid=True`` to also get the boolean mask.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar, Literal, Self, cast, overload

import numpy as np
import numpy.typing as npt
import torch

from reach.geometry.rotations import (
    ArrayInput,
    ArrayOrTensor,
    ArrayT,
    FloatArray,
    _check_shape,
    _restore,
    _shape,
    _to_torch,
)

__all__ = [
    "distort_radtan",
    "undistort_radtan",
    "fisheye_theta_d",
    "fisheye_theta",
    "fisheye_max_theta",
    "fisheye_distort",
    "fisheye_undistort",
    "radtan_max_radius",
    "rays_in_reference",
    "PinholeCamera",
    "FisheyeCamera",
]

_DIST_LENGTHS = (4, 5, 8)


# --------------------------------------------------------------------------------------------
# radial-tangential (OpenCV "plumb bob" / rational) distortion
# --------------------------------------------------------------------------------------------


def _check_dist(dist: ArrayInput) -> None:
    shape = _shape(dist)
    if len(shape) != 1 or shape[0] not in _DIST_LENGTHS:
        raise ValueError(f"dist: expected shape (4,), (5,) or (8,) (OpenCV k1,k2,p1,p2[,k3[,k4,k5,k6]]), got {shape}")


def _dist_coeffs(
    d: torch.Tensor,
) -> tuple[
    torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor
]:
    """(k1..k6, p1, p2) as 0-d tensors, missing ones zero."""
    z = torch.zeros((), dtype=d.dtype, device=d.device)
    k1, k2, p1, p2 = d[0], d[1], d[2], d[3]
    k3 = d[4] if d.shape[0] > 4 else z
    k4, k5, k6 = (d[5], d[6], d[7]) if d.shape[0] > 5 else (z, z, z)
    return k1, k2, k3, k4, k5, k6, p1, p2


@overload
def _radtan_t(xy: torch.Tensor, d: torch.Tensor, jacobian: Literal[False] = ...) -> torch.Tensor: ...
@overload
def _radtan_t(
    xy: torch.Tensor, d: torch.Tensor, jacobian: Literal[True]
) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]]: ...
def _radtan_t(
    xy: torch.Tensor, d: torch.Tensor, jacobian: bool = False
) -> torch.Tensor | tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]]:
    k1, k2, k3, k4, k5, k6, p1, p2 = _dist_coeffs(d)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    a = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    b = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    rad = a / b
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    out = torch.stack([xd, yd], dim=-1)
    if not jacobian:
        return out
    da = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    db = k4 + r2 * (2 * k5 + 3 * k6 * r2)
    drad = (da * b - a * db) / (b * b)  # d rad / d r2
    j00 = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
    j01 = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y
    j11 = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
    return out, (j00, j01, j01, j11)


def distort_radtan(xy_norm: ArrayT, dist: ArrayT) -> ArrayT:
    """Apply OpenCV radial-tangential distortion to normalised coordinates.

    Args:
        xy_norm: ``(..., 2)`` undistorted normalised coordinates ``(X/Z, Y/Z)``.
        dist: ``(4,)``, ``(5,)`` or ``(8,)`` OpenCV coefficients ``k1, k2, p1, p2[, k3[, k4, k5, k6]]``
            (8 = rational model: radial factor ``(1+k1 r^2+k2 r^4+k3 r^6)/(1+k4 r^2+k5 r^4+k6 r^6)``).
    Returns:
        ``(..., 2)`` distorted normalised coordinates (multiply by K to get pixels).
    """
    _check_shape(xy_norm, "xy_norm", (2,))
    _check_dist(dist)
    (xy, d), is_np = _to_torch(xy_norm, dist)
    return cast(ArrayT, _restore(_radtan_t(xy, d), is_np))


def _radtan_max_radius_np(d: FloatArray) -> float:
    """First normalised radius where r -> r * radial(r) stops increasing (inf if never, up to 89.9 deg)."""
    k = np.zeros(8)
    k[: d.shape[0]] = d
    k1, k2, p1, p2, k3, k4, k5, k6 = k
    r = np.tan(np.linspace(0.0, np.deg2rad(89.9), 20001))
    r2 = r * r
    a = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    b = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    da = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    db = k4 + r2 * (2 * k5 + 3 * k6 * r2)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = a / b + 2 * r2 * (da * b - a * db) / (b * b)  # d(r * rad)/dr
    bad = ~(g > 0) | ~(b > 0)
    if not bad.any():
        return math.inf
    i = int(np.argmax(bad))
    return float(r[max(i - 1, 0)])


def radtan_max_radius(dist: ArrayInput) -> float:
    """Largest undistorted normalised radius up to which ``r * radial(r)`` is increasing.

    Beyond it the distortion folds back (points outside the field of view land inside the image),
    so projections and unprojections there are marked invalid. ``inf`` when monotonic up to 89.9
    degrees off-axis. Tangential terms are ignored for this bound. Args: ``dist`` as in
    :func:`distort_radtan`. Returns a Python float.
    """
    _check_dist(dist)
    d = dist.detach().cpu().double().numpy() if isinstance(dist, torch.Tensor) else np.asarray(dist, float)
    return _radtan_max_radius_np(d)


def _newton_tol(dtype: torch.dtype) -> float:
    return 1e-15 if dtype == torch.float64 else 1e-6


def _undistort_radtan_t(xy_d: torch.Tensor, d: torch.Tensor, iters: int) -> tuple[torch.Tensor, torch.Tensor]:
    tol = _newton_tol(xy_d.dtype)
    with torch.no_grad():
        target = xy_d.detach()
        dd = d.detach()
        x = target.clone()
        for _ in range(iters):
            f, (j00, j01, j10, j11) = _radtan_t(x, dd, jacobian=True)
            e = f - target
            det = j00 * j11 - j01 * j10
            det = torch.where(det.abs() > 1e-300, det, torch.full_like(det, 1e-300))
            dx = (j11 * e[..., 0] - j01 * e[..., 1]) / det
            dy = (-j10 * e[..., 0] + j00 * e[..., 1]) / det
            step = torch.stack([dx, dy], dim=-1)
            # damp huge steps (keeps far-off starting points from exploding)
            n = torch.linalg.norm(step, dim=-1, keepdim=True)
            lim = 0.5 * (1 + torch.linalg.norm(x, dim=-1, keepdim=True))
            step = torch.where(n > lim, step * lim / n, step)
            x = x - step
            err = torch.where(torch.isfinite(e), e.abs(), torch.zeros_like(e))
            if e.numel() == 0 or float(err.max()) < tol:
                break
        f = _radtan_t(x, dd)
        residual = torch.linalg.norm(f - target, dim=-1)
        x = torch.where(torch.isfinite(x), x, torch.zeros_like(x))
    # one differentiable Newton step at the solution: exact first-order (implicit) gradients
    f, (j00, j01, j10, j11) = _radtan_t(x, d, jacobian=True)
    e = f - xy_d
    det = j00 * j11 - j01 * j10
    det = torch.where(det.detach().abs() > 1e-300, det, torch.ones_like(det))
    dx = (j11 * e[..., 0] - j01 * e[..., 1]) / det
    dy = (-j10 * e[..., 0] + j00 * e[..., 1]) / det
    x = x - torch.stack([dx, dy], dim=-1)
    return x, residual


@overload
def undistort_radtan(
    uv_norm_distorted: ArrayT, dist: ArrayT, iters: int = ..., return_valid: Literal[False] = ...
) -> ArrayT: ...
@overload
def undistort_radtan(
    uv_norm_distorted: ArrayT, dist: ArrayT, iters: int = ..., *, return_valid: Literal[True]
) -> tuple[ArrayT, ArrayT]: ...
def undistort_radtan(
    uv_norm_distorted: ArrayInput, dist: ArrayInput, iters: int = 50, return_valid: bool = False
) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
    """Invert :func:`distort_radtan` by Newton's method (analytic 2x2 Jacobian).

    Args:
        uv_norm_distorted: ``(..., 2)`` distorted normalised coordinates (``K^{-1}`` applied).
        dist: ``(4,)``, ``(5,)`` or ``(8,)`` OpenCV coefficients.
        iters: maximum Newton iterations (stops early once the residual is < 1e-15 in float64).
        return_valid: also return a ``(...)`` bool mask: converged (residual < 1e-10, 1e-5 in
            float32) and within :func:`radtan_max_radius`.
    Returns:
        ``(..., 2)`` undistorted normalised coordinates (NaN where invalid) [, valid].
        Typical convergence: < 1e-14 in a few iterations inside the image.
    """
    _check_shape(uv_norm_distorted, "uv_norm_distorted", (2,))
    _check_dist(dist)
    (xy_d, d), is_np = _to_torch(uv_norm_distorted, dist)
    x, residual = _undistort_radtan_t(xy_d, d, iters)
    rmax = radtan_max_radius(d)
    res_tol = 1e-10 if xy_d.dtype == torch.float64 else 1e-5
    valid = (residual < res_tol) & (torch.linalg.norm(x.detach(), dim=-1) <= rmax)
    x = torch.where(valid[..., None], x, torch.full_like(x, float("nan")))
    return _restore((x, valid) if return_valid else x, is_np)


# --------------------------------------------------------------------------------------------
# fisheye (Kannala–Brandt, OpenCV cv2.fisheye coefficients)
# --------------------------------------------------------------------------------------------


def _check_D(D: ArrayInput) -> None:
    shape = _shape(D)
    if shape != (4,):
        raise ValueError(f"D: expected shape (4,) (cv2.fisheye k1, k2, k3, k4), got {shape}")


@overload
def _theta_d_t(theta: torch.Tensor, D: torch.Tensor, derivative: Literal[False] = ...) -> torch.Tensor: ...
@overload
def _theta_d_t(
    theta: torch.Tensor, D: torch.Tensor, derivative: Literal[True]
) -> tuple[torch.Tensor, torch.Tensor]: ...
def _theta_d_t(
    theta: torch.Tensor, D: torch.Tensor, derivative: bool = False
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    k1, k2, k3, k4 = D[0], D[1], D[2], D[3]
    t2 = theta * theta
    poly = 1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    if not derivative:
        return theta * poly
    dpoly = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
    return theta * poly, dpoly


def fisheye_theta_d(theta: ArrayT, D: ArrayT) -> ArrayT:
    """Kannala–Brandt forward map ``theta_d = theta (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)``.

    Args: ``theta`` ``(...)`` off-axis angle [rad]; ``D`` ``(4,)``. Returns ``(...)`` theta_d
    (= distorted normalised radius).
    """
    _check_D(D)
    (t, d), is_np = _to_torch(theta, D)
    return cast(ArrayT, _restore(_theta_d_t(t, d), is_np))


def _fisheye_max_theta_np(D: FloatArray) -> float:
    k1, k2, k3, k4 = (float(v) for v in D)
    # d theta_d / d theta = 1 + 3k1 s + 5k2 s^2 + 7k3 s^3 + 9k4 s^4,  s = theta^2
    roots = np.roots([9 * k4, 7 * k3, 5 * k2, 3 * k1, 1.0]) if any((k1, k2, k3, k4)) else np.array([])
    s = [r.real for r in np.atleast_1d(roots) if abs(r.imag) <= 1e-12 * max(1.0, abs(r)) and r.real > 0]
    lim = math.sqrt(min(s)) if s else math.pi
    return min(lim, math.pi)


def fisheye_max_theta(D: ArrayInput) -> float:
    """Largest off-axis angle [rad] (at most pi) up to which ``theta_d(theta)`` is increasing,
    i.e. the largest angle for which the Kannala–Brandt map is invertible. Python float."""
    _check_D(D)
    d = D.detach().cpu().double().numpy() if isinstance(D, torch.Tensor) else np.asarray(D, float)
    return _fisheye_max_theta_np(d)


def _fisheye_theta_t(
    theta_d: torch.Tensor, D: torch.Tensor, theta_max: float, iters: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Safeguarded Newton (bracketed in [0, theta_max]) for theta_d(theta) = theta_d."""
    tol = _newton_tol(theta_d.dtype)
    with torch.no_grad():
        target = theta_d.detach()
        dd = D.detach()
        lo = torch.zeros_like(target)
        hi = torch.full_like(target, theta_max)
        th = torch.clamp(target, 0.0, theta_max)
        # beyond the lens circle there is no solution: settle at the bound (flagged by the residual)
        beyond = target >= _theta_d_t(torch.tensor(theta_max, dtype=target.dtype), dd.cpu()).item()
        th = torch.where(beyond, torch.full_like(th, theta_max), th)
        for _ in range(iters):
            f, df = _theta_d_t(th, dd, derivative=True)
            e = f - target
            lo = torch.where(e <= 0, th, lo)
            hi = torch.where(e >= 0, th, hi)
            new = th - e / torch.where(df > 0, df, torch.ones_like(df))
            outside = ~((new > lo) & (new < hi)) | ~(df > 0)
            new = torch.where(outside, 0.5 * (lo + hi), new)
            done = (e.abs() < tol) | ~torch.isfinite(target) | beyond
            th = torch.where(done, th, new)
            if done.numel() == 0 or bool(done.all()):
                break
        f = _theta_d_t(th, dd)
        residual = (f - target).abs()
        th = torch.where(torch.isfinite(th), th, torch.zeros_like(th))
    f, df = _theta_d_t(th, D, derivative=True)
    df = torch.where(df.detach() > 0, df, torch.ones_like(df))
    th = th - (f - theta_d) / df  # differentiable Newton step at the solution
    return th, residual


@overload
def fisheye_theta(
    theta_d: ArrayT, D: ArrayT, max_theta: float | None = ..., iters: int = ..., return_valid: Literal[False] = ...
) -> ArrayT: ...
@overload
def fisheye_theta(
    theta_d: ArrayT, D: ArrayT, max_theta: float | None = ..., iters: int = ..., *, return_valid: Literal[True]
) -> tuple[ArrayT, ArrayT]: ...
def fisheye_theta(
    theta_d: ArrayInput,
    D: ArrayInput,
    max_theta: float | None = None,
    iters: int = 100,
    return_valid: bool = False,
) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
    """Invert :func:`fisheye_theta_d` (Newton on θ_d(θ), safeguarded by bisection).

    Works up to the lens edge and beyond 90 degrees (no clamping of θ_d to π/2, the cause of
    ``cv2.fisheye.undistortPoints`` failures near/after 87.5 degrees for lenses with θ_d > θ).

    Args:
        theta_d: ``(...)`` distorted radius (>= 0).
        D: ``(4,)`` coefficients.
        max_theta: search bound [rad]; default :func:`fisheye_max_theta` (must not exceed it).
        iters: maximum iterations (early stop at |residual| < 1e-15 in float64).
        return_valid: also return a ``(...)`` mask: ``theta_d <= theta_d(max_theta)``, converged.
    Returns:
        ``(...)`` θ [rad] (NaN where invalid) [, valid].
    """
    _check_D(D)
    (td, d), is_np = _to_torch(theta_d, D)
    mono = fisheye_max_theta(d)
    tmax = mono if max_theta is None else float(max_theta)
    if not (0 < tmax <= mono + 1e-12):
        raise ValueError(f"max_theta: must be in (0, {mono:.6f}] (monotonic range of D), got {max_theta}")
    th, residual = _fisheye_theta_t(td, d, tmax, iters)
    res_tol = 1e-10 if td.dtype == torch.float64 else 1e-5
    valid = (residual < res_tol) & (td >= 0) & (th.detach() <= tmax * (1 + 1e-12))
    th = torch.where(valid, th, torch.full_like(th, float("nan")))
    return _restore((th, valid) if return_valid else th, is_np)


def _safe_norm2(x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """sqrt(x^2 + y^2) with finite gradients at 0; returns (r, r_positive_mask)."""
    r2 = x * x + y * y
    pos = r2 > 0
    r = torch.where(pos, torch.sqrt(torch.where(pos, r2, torch.ones_like(r2))), torch.zeros_like(r2))
    return r, pos


def _fisheye_distort_t(X: torch.Tensor, D: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    x, y, z = X[..., 0], X[..., 1], X[..., 2]
    r, pos = _safe_norm2(x, y)
    theta = torch.atan2(r, z)
    t2 = theta * theta
    k1, k2, k3, k4 = D[0], D[1], D[2], D[3]
    poly = 1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    # theta / r, with its limit 1/z on the axis (z > 0)
    safe_r = torch.where(pos, r, torch.ones_like(r))
    safe_z = torch.where(z > 0, z, torch.ones_like(z))
    ratio = torch.where(pos, theta / safe_r, 1.0 / safe_z)
    xy_d = (poly * ratio)[..., None] * X[..., :2]
    return xy_d, theta


@overload
def fisheye_distort(X_cam: ArrayT, D: ArrayT, return_theta: Literal[False] = ...) -> ArrayT: ...
@overload
def fisheye_distort(X_cam: ArrayT, D: ArrayT, return_theta: Literal[True]) -> tuple[ArrayT, ArrayT]: ...
def fisheye_distort(
    X_cam: ArrayInput, D: ArrayInput, return_theta: bool = False
) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
    """Kannala–Brandt projection of camera-frame points/directions to distorted normalised coords.

    Args:
        X_cam: ``(..., 3)`` points or directions in the camera frame (any positive scale).
        D: ``(4,)`` coefficients.
        return_theta: also return θ ``(...)`` [rad], the off-axis angle.
    Returns:
        ``(..., 2)``: ``theta_d * (x, y) / sqrt(x^2 + y^2)`` (apply K for pixels) [, theta].
        Points on the negative optical axis (θ = π, direction undefined) give ``(0, 0)``.
        Equals ``cv2.fisheye.projectPoints`` with K = I for points in front of the camera.
    """
    _check_shape(X_cam, "X_cam", (3,))
    _check_D(D)
    (X, d), is_np = _to_torch(X_cam, D)
    xy_d, theta = _fisheye_distort_t(X, d)
    return _restore((xy_d, theta) if return_theta else xy_d, is_np)


def _fisheye_undistort_t(
    xy_d: torch.Tensor, D: torch.Tensor, max_theta: float, iters: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    rd, pos = _safe_norm2(xy_d[..., 0], xy_d[..., 1])
    theta, residual = _fisheye_theta_t(rd, D, max_theta, iters)
    safe_rd = torch.where(pos, rd, torch.ones_like(rd))
    # sin(theta)/rd, with its limit 1 on the axis (theta ~ rd there)
    s = torch.where(pos, torch.sin(theta) / safe_rd, torch.ones_like(rd))
    dirs = torch.cat([s[..., None] * xy_d, torch.cos(theta)[..., None]], dim=-1)
    return dirs, theta, residual


@overload
def fisheye_undistort(
    xy_distorted: ArrayT, D: ArrayT, max_theta: float | None = ..., iters: int = ..., return_valid: Literal[False] = ...
) -> ArrayT: ...
@overload
def fisheye_undistort(
    xy_distorted: ArrayT, D: ArrayT, max_theta: float | None = ..., iters: int = ..., *, return_valid: Literal[True]
) -> tuple[ArrayT, ArrayT]: ...
def fisheye_undistort(
    xy_distorted: ArrayInput,
    D: ArrayInput,
    max_theta: float | None = None,
    iters: int = 100,
    return_valid: bool = False,
) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
    """Inverse of :func:`fisheye_distort`: distorted normalised coords -> unit camera-frame rays.

    Args:
        xy_distorted: ``(..., 2)`` distorted normalised coordinates (``K^{-1}`` applied to pixels).
        D: ``(4,)`` coefficients.
        max_theta: largest valid off-axis angle [rad] (default :func:`fisheye_max_theta`).
        iters: maximum Newton iterations.
        return_valid: also return the ``(...)`` validity mask.
    Returns:
        ``(..., 3)`` unit directions ``(sin θ cos φ, sin θ sin φ, cos θ)`` in the camera frame,
        valid for θ beyond 90 degrees; NaN outside the lens circle ``theta_d(max_theta)`` [, valid].
    """
    _check_shape(xy_distorted, "xy_distorted", (2,))
    _check_D(D)
    (xy, d), is_np = _to_torch(xy_distorted, D)
    mono = fisheye_max_theta(d)
    tmax = mono if max_theta is None else float(max_theta)
    if not (0 < tmax <= mono + 1e-12):
        raise ValueError(f"max_theta: must be in (0, {mono:.6f}] (monotonic range of D), got {max_theta}")
    dirs, theta, residual = _fisheye_undistort_t(xy, d, tmax, iters)
    res_tol = 1e-10 if xy.dtype == torch.float64 else 1e-5
    valid = (residual < res_tol) & (theta.detach() <= tmax * (1 + 1e-12))
    dirs = torch.where(valid[..., None], dirs, torch.full_like(dirs, float("nan")))
    return _restore((dirs, valid) if return_valid else dirs, is_np)


# --------------------------------------------------------------------------------------------
# frames
# --------------------------------------------------------------------------------------------


def rays_in_reference(dirs_world: ArrayT, R_ref: ArrayT) -> ArrayT:
    """Express world-frame ray directions in a reference camera's frame: ``d_ref = R_ref @ d_world``.

    Args:
        dirs_world: ``(..., 3)`` directions in the world frame.
        R_ref: ``(3, 3)`` or ``(..., 3, 3)`` (broadcast) cam_from_world rotation of the reference
            camera (REACH-Net cancels the first camera's rotation this way).
    Returns:
        ``(..., 3)`` directions in the reference camera frame (translation does not apply).
    """
    _check_shape(dirs_world, "dirs_world", (3,))
    _check_shape(R_ref, "R_ref", (3, 3))
    (d, R), is_np = _to_torch(dirs_world, R_ref)
    return cast(ArrayT, _restore((R @ d[..., None])[..., 0], is_np))


# --------------------------------------------------------------------------------------------
# camera dataclasses
# --------------------------------------------------------------------------------------------


def _as_f64(value: Any, name: str, shape: tuple[int, ...]) -> FloatArray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"field '{name}': expected a numeric array of shape {shape}, got {type(value).__name__}"
        ) from None
    if arr.shape != shape:
        raise ValueError(f"field '{name}': expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"field '{name}': contains non-finite values")
    arr.setflags(write=False)
    return arr


def _param(arr: FloatArray, like: torch.Tensor) -> torch.Tensor:
    """Copy a (read-only) numpy camera parameter to a tensor with ``like``'s dtype/device."""
    return torch.tensor(arr, dtype=like.dtype, device=like.device)


class _CameraBase:
    """Shared pose/intrinsics logic; subclasses define `_normalised_from_cam`/`_cam_from_normalised`."""

    # set by @dataclass on the camera models (lets dataclasses.replace accept `self`)
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]
    width: int
    height: int
    K: FloatArray
    R: FloatArray
    t: FloatArray
    # defined by each camera model: camera-frame points (..., 3) <-> normalised distorted
    # coordinates (..., 2), each with its (...) validity mask
    _normalised_from_cam: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
    _cam_from_normalised: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]

    def _validate_common(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise ValueError(f"field '{name}': expected a positive int, got {v!r}")
            object.__setattr__(self, name, int(v))
        K = _as_f64(self.K, "K", (3, 3))
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"field 'K': focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}")
        if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
            raise ValueError(f"field 'K': expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
        R = _as_f64(self.R, "R", (3, 3))
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6, rtol=0) or abs(np.linalg.det(R) - 1) > 1e-6:
            raise ValueError(f"field 'R': not a rotation matrix (orthonormal, det +1 within 1e-6), got {R.tolist()}")
        t = _as_f64(self.t, "t", (3,))
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)

    # ---- pose ------------------------------------------------------------------------------
    @property
    def center(self) -> FloatArray:
        """Camera centre in world coordinates ``-R^T t``, ``(3,)`` [m]."""
        return -self.R.T @ self.t

    def world_to_cam(self, X: ArrayT) -> ArrayT:
        """World points ``(..., 3)`` -> camera frame ``(..., 3)``: ``R X + t``."""
        _check_shape(X, "X", (3,))
        (Xt,), is_np = _to_torch(X)
        R = _param(self.R, Xt)
        t = _param(self.t, Xt)
        return cast(ArrayT, _restore(Xt @ R.T + t, is_np))

    def cam_to_world(self, X_cam: ArrayT) -> ArrayT:
        """Camera-frame points ``(..., 3)`` -> world ``(..., 3)``: ``R^T (X - t)``."""
        _check_shape(X_cam, "X_cam", (3,))
        (Xt,), is_np = _to_torch(X_cam)
        R = _param(self.R, Xt)
        t = _param(self.t, Xt)
        return cast(ArrayT, _restore((Xt - t) @ R, is_np))

    def with_pose(self, R: ArrayInput, t: ArrayInput) -> Self:
        """Same intrinsics, new cam_from_world pose ``R (3, 3)``, ``t (3,)``."""
        return dataclasses.replace(self, R=R, t=t)

    # ---- intrinsics ------------------------------------------------------------------------
    def resized(self, width: int, height: int) -> Self:
        """Camera for the same lens imaged at ``width x height`` pixels.

        Pixel-centre convention: the continuous coordinate ``u + 0.5`` scales by
        ``sx = width / self.width``, so ``fx' = sx fx``, ``s' = sx s``, ``cx' = sx (cx + 0.5) - 0.5``
        (same in y with ``sy``). Distortion coefficients are unchanged (they act on normalised
        coordinates). Note: scaling ``cx`` by ``sx`` alone (corner convention) is off by
        ``(sx - 1)/2`` px.
        """
        if width <= 0 or height <= 0:
            raise ValueError(f"width/height: expected positive ints, got {width}x{height}")
        sx, sy = width / self.width, height / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[0, 2] = sx * (K[0, 2] + 0.5) - 0.5
        K[1, 1] *= sy
        K[1, 2] = sy * (K[1, 2] + 0.5) - 0.5
        return dataclasses.replace(self, width=int(width), height=int(height), K=K)

    def scaled(self, factor: float) -> Self:
        """:meth:`resized` to ``round(factor * width) x round(factor * height)`` (per-axis exact ratio)."""
        if not factor > 0:
            raise ValueError(f"factor: expected > 0, got {factor}")
        return self.resized(max(1, round(self.width * factor)), max(1, round(self.height * factor)))

    # ---- projection ------------------------------------------------------------------------
    def _K_t(self, like: torch.Tensor) -> torch.Tensor:
        return _param(self.K, like)

    def _apply_K(self, xy: torch.Tensor) -> torch.Tensor:
        K = self._K_t(xy)
        u = K[0, 0] * xy[..., 0] + K[0, 1] * xy[..., 1] + K[0, 2]
        v = K[1, 1] * xy[..., 1] + K[1, 2]
        return torch.stack([u, v], dim=-1)

    def _apply_K_inv(self, uv: torch.Tensor) -> torch.Tensor:
        K = self._K_t(uv)
        y = (uv[..., 1] - K[1, 2]) / K[1, 1]
        x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return torch.stack([x, y], dim=-1)

    @overload
    def project_cam(self, X_cam: ArrayT, return_valid: Literal[False] = ...) -> ArrayT: ...
    @overload
    def project_cam(self, X_cam: ArrayT, return_valid: Literal[True]) -> tuple[ArrayT, ArrayT]: ...
    def project_cam(self, X_cam: ArrayInput, return_valid: bool = False) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
        """Camera-frame points ``(..., 3)`` [m] -> pixels ``(..., 2)``; NaN where invalid [, valid (...)].

        Valid does not mean inside the image; see :meth:`in_image`.
        """
        _check_shape(X_cam, "X_cam", (3,))
        (X,), is_np = _to_torch(X_cam)
        xy, valid = self._normalised_from_cam(X)
        uv = self._apply_K(xy)
        uv = torch.where(valid[..., None], uv, torch.full_like(uv, float("nan")))
        return _restore((uv, valid) if return_valid else uv, is_np)

    @overload
    def project(self, X: ArrayT, return_valid: Literal[False] = ...) -> ArrayT: ...
    @overload
    def project(self, X: ArrayT, return_valid: Literal[True]) -> tuple[ArrayT, ArrayT]: ...
    def project(
        self,
        X: ArrayInput,
        return_valid: Literal[True, False] = False,  # = bool, as literals: mypy resolves project_cam's overloads
    ) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
        """World points ``(..., 3)`` [m] -> pixels ``(..., 2)``; NaN where invalid [, valid (...)]."""
        _check_shape(X, "X", (3,))
        (Xt,), is_np = _to_torch(X)
        R = _param(self.R, Xt)
        t = _param(self.t, Xt)
        out = self.project_cam(Xt @ R.T + t, return_valid=return_valid)
        return _restore(out, is_np)

    def in_image(self, uv: ArrayT) -> ArrayT:
        """``(...)`` bool: pixel ``(..., 2)`` lies in ``[-0.5, W-0.5] x [-0.5, H-0.5]`` (False for NaN)."""
        _check_shape(uv, "uv", (2,))
        (p,), is_np = _to_torch(uv)
        ok = (
            (p[..., 0] >= -0.5)
            & (p[..., 0] <= self.width - 0.5)
            & (p[..., 1] >= -0.5)
            & (p[..., 1] <= self.height - 0.5)
        )
        return cast(ArrayT, _restore(ok, is_np))

    @overload
    def pixel_rays_cam(self, uv: ArrayT, return_valid: Literal[False] = ...) -> ArrayT: ...
    @overload
    def pixel_rays_cam(self, uv: ArrayT, return_valid: Literal[True]) -> tuple[ArrayT, ArrayT]: ...
    def pixel_rays_cam(self, uv: ArrayInput, return_valid: bool = False) -> ArrayOrTensor | tuple[ArrayOrTensor, ...]:
        """Pixels ``(..., 2)`` -> unit ray directions ``(..., 3)`` in the camera frame; NaN where invalid."""
        _check_shape(uv, "uv", (2,))
        (p,), is_np = _to_torch(uv)
        dirs, valid = self._cam_from_normalised(self._apply_K_inv(p))
        dirs = torch.where(valid[..., None], dirs, torch.full_like(dirs, float("nan")))
        return _restore((dirs, valid) if return_valid else dirs, is_np)

    @overload
    def pixel_rays_world(self, uv: ArrayT, return_valid: Literal[False] = ...) -> tuple[ArrayT, ArrayT]: ...
    @overload
    def pixel_rays_world(self, uv: ArrayT, return_valid: Literal[True]) -> tuple[ArrayT, ArrayT, ArrayT]: ...
    def pixel_rays_world(self, uv: ArrayInput, return_valid: bool = False) -> tuple[ArrayOrTensor, ...]:
        """Pixels ``(..., 2)`` -> ``(origin (3,), unit dirs (..., 3))`` in world; NaN dirs where invalid."""
        _check_shape(uv, "uv", (2,))
        (p,), is_np = _to_torch(uv)
        dirs, valid = self.pixel_rays_cam(p, return_valid=True)
        R = _param(self.R, p)
        origin = _param(self.center, p)
        out = (origin, dirs @ R) + ((valid,) if return_valid else ())
        return _restore(out, is_np)

    def pixel_grid(self, stride: int = 1) -> FloatArray:
        """Pixel-centre coordinates ``(H', W', 2)`` (u = column, v = row) every ``stride`` pixels."""
        if int(stride) != stride or stride < 1:
            raise ValueError(f"stride: expected a positive int, got {stride!r}")
        u = np.arange(0, self.width, stride, dtype=np.float64)
        v = np.arange(0, self.height, stride, dtype=np.float64)
        uu, vv = np.meshgrid(u, v, indexing="xy")
        return np.stack([uu, vv], axis=-1)

    def pixel_grid_rays_world(
        self,
        stride: int = 1,
        return_valid: Literal[True, False] = False,  # = bool, as literals: mypy resolves pixel_rays_world's overloads
    ) -> tuple[npt.NDArray[Any], ...]:
        """World rays through :meth:`pixel_grid` pixels: ``(origin (3,), dirs (H', W', 3))`` numpy float64."""
        return self.pixel_rays_world(self.pixel_grid(stride), return_valid=return_valid)


@dataclass(frozen=True, eq=False)
class PinholeCamera(_CameraBase):
    """Pinhole camera with OpenCV radial-tangential distortion.

    Fields: ``width, height`` [px]; ``K (3, 3)``; ``dist`` ``(5,)`` OpenCV ``k1, k2, p1, p2, k3``
    (``(4,)`` and ``(8,)`` accepted too; default zeros); ``R (3, 3)``, ``t (3,)`` cam_from_world
    [m]. Stored as read-only float64 numpy arrays. Points are valid when ``z > 0`` and their
    normalised radius is below :func:`radtan_max_radius`.
    """

    width: int
    height: int
    K: FloatArray
    dist: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(5))
    R: FloatArray = dataclasses.field(default_factory=lambda: np.eye(3))
    t: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        self._validate_common()
        d = self.dist.detach().cpu().numpy() if isinstance(self.dist, torch.Tensor) else np.asarray(self.dist)
        if d.ndim != 1 or d.shape[0] not in _DIST_LENGTHS:
            raise ValueError(f"field 'dist': expected shape (4,), (5,) or (8,), got {d.shape}")
        object.__setattr__(self, "dist", _as_f64(d, "dist", d.shape))

    @cached_property
    def max_radius(self) -> float:
        """Normalised radius limit of the distortion's monotonic range (see :func:`radtan_max_radius`)."""
        return _radtan_max_radius_np(self.dist)

    def _normalised_from_cam(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = X[..., 2]
        valid = z > 0
        zs = torch.where(valid, z, torch.ones_like(z))
        xy = X[..., :2] / zs[..., None]
        d = _param(self.dist, X)
        valid = valid & (torch.linalg.norm(xy.detach(), dim=-1) <= self.max_radius)
        return _radtan_t(xy, d), valid

    def _cam_from_normalised(self, xy_d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        d = _param(self.dist, xy_d)
        xy, residual = _undistort_radtan_t(xy_d, d, iters=50)
        res_tol = 1e-10 if xy_d.dtype == torch.float64 else 1e-5
        valid = (residual < res_tol) & (torch.linalg.norm(xy.detach(), dim=-1) <= self.max_radius)
        ray = torch.cat([xy, torch.ones_like(xy[..., :1])], dim=-1)
        return ray / torch.linalg.norm(ray, dim=-1, keepdim=True), valid

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view [deg] between the outer pixel edges through the
        principal point's row/column (distortion included)."""
        v0, u0 = self.K[1, 2], self.K[0, 2]
        uv = np.array([[-0.5, v0], [self.width - 0.5, v0], [u0, -0.5], [u0, self.height - 0.5]])
        d = self.pixel_rays_cam(uv)
        h = np.degrees(np.arccos(np.clip(d[0] @ d[1], -1, 1)))
        v = np.degrees(np.arccos(np.clip(d[2] @ d[3], -1, 1)))
        return float(h), float(v)


@dataclass(frozen=True, eq=False)
class FisheyeCamera(_CameraBase):
    """Fisheye camera, OpenCV ``cv2.fisheye`` (Kannala–Brandt, 4 coefficients) model.

    Fields: ``width, height`` [px]; ``K (3, 3)``; ``D (4,)``; ``R (3, 3)``, ``t (3,)``
    cam_from_world [m]; ``max_theta`` [rad] largest valid off-axis angle (the lens edge, e.g.
    ``radians(87.5)`` for a 175 degree lens); default: the monotonic limit
    :func:`fisheye_max_theta` of D (at most pi). Points with θ > max_theta are invalid.
    """

    width: int
    height: int
    K: FloatArray
    D: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(4))
    R: FloatArray = dataclasses.field(default_factory=lambda: np.eye(3))
    t: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(3))
    max_theta: float | None = None

    def __post_init__(self) -> None:
        self._validate_common()
        D = _as_f64(self.D, "D", (4,))
        object.__setattr__(self, "D", D)
        mono = _fisheye_max_theta_np(D)
        if self.max_theta is None:
            object.__setattr__(self, "max_theta", mono)
        else:
            mt = float(self.max_theta)
            if not (0 < mt <= mono + 1e-12):
                raise ValueError(
                    f"field 'max_theta': must be in (0, {mono:.6f}] rad (where theta_d(theta) of D is increasing), got {mt}"
                )
            object.__setattr__(self, "max_theta", mt)

    @property
    def fov_deg(self) -> float:
        """Full field of view of the lens circle [deg] = 2 * max_theta."""
        return math.degrees(2 * cast(float, self.max_theta))  # a float once __post_init__ has run

    def _normalised_from_cam(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        d = _param(self.D, X)
        xy_d, theta = _fisheye_distort_t(X, d)
        norm = torch.linalg.norm(X.detach(), dim=-1)
        valid = (theta.detach() <= cast(float, self.max_theta) * (1 + 1e-12)) & (norm > 0)
        return xy_d, valid

    def _cam_from_normalised(self, xy_d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        d = _param(self.D, xy_d)
        max_theta = cast(float, self.max_theta)  # a float once __post_init__ has run
        dirs, theta, residual = _fisheye_undistort_t(xy_d, d, max_theta, iters=100)
        res_tol = 1e-10 if xy_d.dtype == torch.float64 else 1e-5
        valid = (residual < res_tol) & (theta.detach() <= max_theta * (1 + 1e-12))
        return dirs, valid
