"""Rotation conversions and averages in plain torch (numpy and torch, batched over leading dims).

Conventions
-----------
* Rotation matrices act on column vectors: ``x' = R @ x``. Shapes ``(..., 3, 3)``.
* Axis-angle (rotation vector) ``aa = angle * axis``, shape ``(..., 3)``, angle in radians.
* Quaternions are **XYZW** (scalar last, scipy's order), shape ``(..., 4)``.
* Euler angles ``(..., 3)`` are intrinsic XYZ: ``R = Rx(a) Ry(b) Rz(c)``.
* 6D representation (Zhou et al., CVPR 2019): the first two **columns** of R concatenated,
  ``[R[:, 0]; R[:, 1]]`` (shape ``(..., 6)``). Note that PyTorch3D's ``matrix_to_rotation_6d``
  uses the first two *rows* instead; the two are not interchangeable.

Every public function accepts a numpy array or a torch tensor. Torch inputs stay torch (dtype,
device and autograd preserved); numpy inputs are computed in float64 and returned as numpy
float64. The math is written once, against torch, and stays differentiable: small-angle
branches use Taylor series, and the branches not taken see safe values, so no NaN gradient
leaks from them. (No rotation library is imported: `roma` costs each process 1.3 s of
``torch._dynamo`` imports, and the tests check every conversion against scipy.)

This module also hosts the small numpy/torch bridge (`_to_torch`, `_restore`) that the other
`reach.geometry` modules share.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeAlias, TypeVar, cast, overload

import numpy as np
import numpy.typing as npt
import torch

__all__ = [
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "quat_to_matrix",
    "matrix_to_quat",
    "euler_xyz_to_matrix",
    "matrix_to_euler_xyz",
    "matrix_to_6d",
    "sixd_to_matrix",
    "geodesic_angle",
    "weighted_rotation_average_6d",
    "chordal_l2_mean",
    "mirror_rotation",
    "mirror_axis_angle",
]


# --------------------------------------------------------------------------------------------
# numpy/torch bridge shared by reach.geometry
# --------------------------------------------------------------------------------------------

#: numpy float64 array (what numpy inputs come back as).
FloatArray: TypeAlias = npt.NDArray[np.float64]
#: numpy bool array (validity masks of numpy inputs).
BoolArray: TypeAlias = npt.NDArray[np.bool_]
#: any input but a torch tensor: converted by ``np.asarray(x, float64)``, the result is numpy.
NumpyLike: TypeAlias = npt.NDArray[Any] | np.generic | Sequence[Any] | float
#: what the public functions accept: numpy-convertible values or torch tensors.
ArrayInput: TypeAlias = NumpyLike | torch.Tensor
#: a numpy array or a torch tensor, where which one depends on the inputs' kind at runtime.
ArrayOrTensor: TypeAlias = npt.NDArray[Any] | torch.Tensor
#: numpy in, numpy out; torch in, torch out (all array arguments of one call of the same kind).
ArrayT = TypeVar("ArrayT", npt.NDArray[Any], torch.Tensor)


# None inputs come back as None: `Tensor | Any` (typeshed's "Any trick") keeps the tensors checked
# as tensors without forcing a None check on the required ones.
def _to_torch(*arrays: ArrayInput | None) -> tuple[list[torch.Tensor | Any], bool]:
    """Convert inputs to torch tensors of one floating dtype/device.

    If any input is a torch tensor, the result uses the promoted floating dtype of the torch
    inputs (non-floating torch inputs count as the default dtype) and the device of the first
    torch input; non-torch inputs are converted to it. Otherwise everything becomes float64 on
    the CPU. ``None`` passes through. Returns ``(tensors, inputs_were_numpy)``.
    """
    torch_inputs = [a for a in arrays if isinstance(a, torch.Tensor)]
    a: ArrayInput | None
    if torch_inputs:
        dtype = None
        for a in torch_inputs:
            d = a.dtype if a.is_floating_point() else torch.get_default_dtype()
            dtype = d if dtype is None else torch.promote_types(dtype, d)
        device = torch_inputs[0].device
        is_numpy = False
    else:
        dtype, device, is_numpy = torch.float64, torch.device("cpu"), True
    out: list[torch.Tensor | None] = []
    for a in arrays:
        if a is None:
            out.append(None)
        elif isinstance(a, torch.Tensor):
            out.append(a.to(dtype=dtype, device=device))
        else:
            arr = np.asarray(a, dtype=np.float64)
            if not arr.flags.writeable:
                arr = arr.copy()
            out.append(torch.as_tensor(arr, dtype=dtype, device=device))
    return out, is_numpy


@overload
def _restore(x: ArrayOrTensor, is_numpy: bool) -> ArrayOrTensor: ...
@overload
def _restore(x: tuple[ArrayOrTensor, ...], is_numpy: bool) -> tuple[ArrayOrTensor, ...]: ...
def _restore(x: Any, is_numpy: bool) -> Any:
    """Return torch results unchanged, or as numpy arrays (recursing into tuples/lists)."""
    if not is_numpy:
        return x
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    if isinstance(x, tuple):
        return tuple(_restore(v, True) for v in x)
    if isinstance(x, list):
        return [_restore(v, True) for v in x]
    return x


def _shape(x: Any) -> tuple[int, ...]:
    return tuple(x.shape) if hasattr(x, "shape") else tuple(np.shape(x))


def _check_shape(x: Any, name: str, trailing: tuple[int, ...]) -> None:
    """Raise ValueError unless ``x`` has shape ``(..., *trailing)``."""
    shape = _shape(x)
    n = len(trailing)
    if len(shape) < n or shape[len(shape) - n :] != trailing:
        want = ", ".join(["..."] + [str(t) for t in trailing])
        raise ValueError(f"{name}: expected shape ({want}), got {shape}")


# --------------------------------------------------------------------------------------------
# conversions
# --------------------------------------------------------------------------------------------


def _skew(v: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` -> the cross-product matrices ``[v]x`` ``(..., 3, 3)``."""
    z = torch.zeros_like(v[..., 0])
    x, y, w = v.unbind(-1)
    return torch.stack([z, -w, y, w, z, -x, -y, x, z], dim=-1).reshape(*v.shape, 3)


_SMALL_ANGLE = 1e-3  # rad: below it the Taylor series are exact to float64 precision


def _axis_angle_to_matrix_t(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues ``I + a [v]x + b [v]x^2`` with ``a = sin t / t``, ``b = 2 sin^2(t/2) / t^2``."""
    t2 = (aa * aa).sum(-1)
    small = t2 < _SMALL_ANGLE**2
    t = torch.sqrt(torch.where(small, torch.ones_like(t2), t2))
    a = torch.where(small, 1.0 - t2 / 6.0, torch.sin(t) / t)
    b = torch.where(small, 0.5 - t2 / 24.0, 2.0 * torch.sin(0.5 * t) ** 2 / (t * t))
    K = _skew(aa)
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def _matrix_to_quat_t(R: torch.Tensor) -> torch.Tensor:
    """Shepperd's method: of the four ways to read q from R, take the one with the largest
    pivot (``1 + 2 R_ii - tr`` or ``1 + tr``), which is always >= 1; XYZW, normalised, ``w >= 0``."""
    r = R.reshape(*R.shape[:-2], 9)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = r.unbind(-1)
    tr = m00 + m11 + m22
    cand = torch.stack(
        [
            torch.stack([1 + 2 * m00 - tr, m01 + m10, m02 + m20, m21 - m12], -1),
            torch.stack([m01 + m10, 1 + 2 * m11 - tr, m12 + m21, m02 - m20], -1),
            torch.stack([m02 + m20, m12 + m21, 1 + 2 * m22 - tr, m10 - m01], -1),
            torch.stack([m21 - m12, m02 - m20, m10 - m01, 1 + tr], -1),
        ],
        -2,
    )  # (..., 4, 4): candidate k has pivot cand[..., k, k]
    best = torch.stack([m00, m11, m22, tr], -1).argmax(-1)
    q = torch.take_along_dim(cand, best[..., None, None].expand(*best.shape, 1, 4), dim=-2)[..., 0, :]
    q = torch.where(q[..., 3:4] < 0, -q, q)
    norm: torch.Tensor = torch.linalg.norm(q, dim=-1, keepdim=True)  # (torch.linalg is unannotated)
    return q / norm


def _quat_to_matrix_t(q: torch.Tensor) -> torch.Tensor:
    """Unit XYZW quaternion -> rotation matrix."""
    x, y, z, w = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - z * w),
            2 * (x * z + y * w),
            2 * (x * y + z * w),
            1 - 2 * (x * x + z * z),
            2 * (y * z - x * w),
            2 * (x * z - y * w),
            2 * (y * z + x * w),
            1 - 2 * (x * x + y * y),
        ],
        -1,
    ).reshape(*q.shape[:-1], 3, 3)


def _matrix_to_axis_angle_t(R: torch.Tensor) -> torch.Tensor:
    """Through the quaternion with ``w >= 0``: ``t = 2 atan2(|xyz|, w)`` in ``[0, pi]``, and
    ``aa = xyz * t / |xyz|`` (``t/|xyz| = 2 asin(n)/n = 2 + n^2/3 + O(n^4)`` for small ``n = |xyz|``)."""
    q = _matrix_to_quat_t(R)
    xyz, w = q[..., :3], q[..., 3]
    n2 = (xyz * xyz).sum(-1)
    small = n2 < (0.5 * _SMALL_ANGLE) ** 2
    n = torch.sqrt(torch.where(small, torch.ones_like(n2), n2))
    t = 2.0 * torch.atan2(n, w)
    scale = torch.where(small, 2.0 + n2 / 3.0, t / n)
    return xyz * scale[..., None]


def axis_angle_to_matrix(aa: ArrayT) -> ArrayT:
    """Axis-angle ``(..., 3)`` [rad] -> rotation matrix ``(..., 3, 3)`` (Rodrigues)."""
    _check_shape(aa, "aa", (3,))
    (t,), is_np = _to_torch(aa)
    return cast(ArrayT, _restore(_axis_angle_to_matrix_t(t), is_np))


def matrix_to_axis_angle(R: ArrayT) -> ArrayT:
    """Rotation matrix ``(..., 3, 3)`` -> axis-angle ``(..., 3)``, angle in ``[0, pi]`` [rad]."""
    _check_shape(R, "R", (3, 3))
    (t,), is_np = _to_torch(R)
    return cast(ArrayT, _restore(_matrix_to_axis_angle_t(t), is_np))


def quat_to_matrix(q: ArrayT) -> ArrayT:
    """Quaternion ``(..., 4)`` in **XYZW** order -> rotation matrix ``(..., 3, 3)``.

    The quaternion is normalised first (any non-zero scale is accepted).
    """
    _check_shape(q, "q", (4,))
    (t,), is_np = _to_torch(q)
    return cast(ArrayT, _restore(_quat_to_matrix_t(t / torch.linalg.norm(t, dim=-1, keepdim=True)), is_np))


def matrix_to_quat(R: ArrayT) -> ArrayT:
    """Rotation matrix ``(..., 3, 3)`` -> unit quaternion ``(..., 4)``, **XYZW**, with ``w >= 0``."""
    _check_shape(R, "R", (3, 3))
    (t,), is_np = _to_torch(R)
    return cast(ArrayT, _restore(_matrix_to_quat_t(t), is_np))


def euler_xyz_to_matrix(angles: ArrayT) -> ArrayT:
    """Intrinsic XYZ Euler angles ``(..., 3)`` [rad] -> ``Rx(a) Ry(b) Rz(c)`` ``(..., 3, 3)``."""
    _check_shape(angles, "angles", (3,))
    (t,), is_np = _to_torch(angles)
    ca, cb, cc = torch.cos(t).unbind(-1)
    sa, sb, sc = torch.sin(t).unbind(-1)
    R = torch.stack(
        [
            cb * cc,
            -cb * sc,
            sb,
            ca * sc + sa * sb * cc,
            ca * cc - sa * sb * sc,
            -sa * cb,
            sa * sc - ca * sb * cc,
            sa * cc + ca * sb * sc,
            ca * cb,
        ],
        -1,
    ).reshape(*t.shape[:-1], 3, 3)
    return cast(ArrayT, _restore(R, is_np))


def matrix_to_euler_xyz(R: ArrayT) -> ArrayT:
    """Rotation matrix ``(..., 3, 3)`` -> intrinsic XYZ Euler angles ``(..., 3)`` [rad], the
    inverse of :func:`euler_xyz_to_matrix` for ``|b| < pi/2``: ``a, c`` in ``(-pi, pi]``.

    ``b = atan2(R02, hypot(R00, R01))`` rather than ``asin(R02)``: exact and with a finite
    gradient up to gimbal lock. At gimbal lock (``cos b = 0``) ``c = 0`` and ``a`` takes the rest.
    """
    _check_shape(R, "R", (3, 3))
    (t,), is_np = _to_torch(R)
    cb = torch.hypot(t[..., 0, 0], t[..., 0, 1])
    b = torch.atan2(t[..., 0, 2], cb)
    lock = cb < 1e-9 if t.dtype == torch.float64 else cb < 1e-6
    a = torch.where(lock, torch.atan2(t[..., 2, 1], t[..., 1, 1]), torch.atan2(-t[..., 1, 2], t[..., 2, 2]))
    c = torch.where(lock, torch.zeros_like(b), torch.atan2(-t[..., 0, 1], t[..., 0, 0]))
    return cast(ArrayT, _restore(torch.stack([a, b, c], -1), is_np))


def matrix_to_6d(R: ArrayT) -> ArrayT:
    """Rotation matrix ``(..., 3, 3)`` -> 6D ``(..., 6)`` = ``[first column; second column]``."""
    _check_shape(R, "R", (3, 3))
    (t,), is_np = _to_torch(R)
    return cast(ArrayT, _restore(torch.cat([t[..., :, 0], t[..., :, 1]], dim=-1), is_np))


def _sixd_to_matrix_t(x: torch.Tensor) -> torch.Tensor:
    b1 = x[..., 0:3] / torch.linalg.norm(x[..., 0:3], dim=-1, keepdim=True)
    a2 = x[..., 3:6]
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = b2 / torch.linalg.norm(b2, dim=-1, keepdim=True)
    return torch.stack([b1, b2, torch.linalg.cross(b1, b2)], dim=-1)


def sixd_to_matrix(x: ArrayT) -> ArrayT:
    """6D ``(..., 6)`` -> rotation matrix ``(..., 3, 3)`` by Gram–Schmidt (Zhou et al.).

    ``b1 = a1/|a1|``, ``b2 = normalise(a2 - (b1.a2) b1)``, ``b3 = b1 x b2``; ``R = [b1 b2 b3]``
    (columns). Exact inverse of :func:`matrix_to_6d` on rotation matrices. Collinear or zero
    input vectors give NaN.
    """
    _check_shape(x, "x", (6,))
    (t,), is_np = _to_torch(x)
    return cast(ArrayT, _restore(_sixd_to_matrix_t(t), is_np))


def _geodesic_angle_t(R1: torch.Tensor, R2: torch.Tensor) -> torch.Tensor:
    Rr = R1.transpose(-1, -2) @ R2
    cos = (Rr[..., 0, 0] + Rr[..., 1, 1] + Rr[..., 2, 2] - 1.0) * 0.5
    v = torch.stack(
        [Rr[..., 2, 1] - Rr[..., 1, 2], Rr[..., 0, 2] - Rr[..., 2, 0], Rr[..., 1, 0] - Rr[..., 0, 1]],
        dim=-1,
    )
    s2 = (v * v).sum(-1)
    pos = s2 > 0
    sin = torch.where(pos, torch.sqrt(torch.where(pos, s2, torch.ones_like(s2))), torch.zeros_like(s2)) * 0.5
    return torch.atan2(sin, cos)


def geodesic_angle(R1: ArrayT, R2: ArrayT) -> ArrayT:
    """Geodesic angle between rotations ``(..., 3, 3)`` (broadcast) -> ``(...)`` in ``[0, pi]`` rad.

    Computed as ``atan2(|vee(A - A^T)|/2, (tr A - 1)/2)`` with ``A = R1^T R2``, which is accurate
    near 0 and near pi (unlike arccos of the trace, or arcsin of the skew part). Differentiable, with
    a zero (sub)gradient at identical inputs.
    """
    _check_shape(R1, "R1", (3, 3))
    _check_shape(R2, "R2", (3, 3))
    (a, b), is_np = _to_torch(R1, R2)
    return cast(ArrayT, _restore(_geodesic_angle_t(a, b), is_np))


# --------------------------------------------------------------------------------------------
# averaging
# --------------------------------------------------------------------------------------------


def _prepare_weights(
    R: torch.Tensor, w: torch.Tensor | None, on_zero_weight: str
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    if on_zero_weight not in ("raise", "nan"):
        raise ValueError(f"on_zero_weight: expected 'raise' or 'nan', got {on_zero_weight!r}")
    batch = R.shape[:-2]
    if w is None:
        w = torch.ones(batch, dtype=R.dtype, device=R.device)
    else:
        try:
            w = torch.broadcast_to(w, batch)
        except RuntimeError:
            raise ValueError(
                f"w: expected shape broadcastable to {tuple(batch)} (R's (..., N)), got {tuple(w.shape)}"
            ) from None
    if bool((w < 0).any()) or bool(torch.isnan(w).any()):
        raise ValueError("w: weights must be non-negative and not NaN")
    total = w.sum(-1)
    empty = total <= 0
    if on_zero_weight == "raise" and bool(empty.any()):
        idx = torch.nonzero(empty).tolist()[:5]
        raise ValueError(f"w: all weights are zero for batch entries {idx}")
    return w, total, empty


def weighted_rotation_average_6d(R: ArrayT, w: ArrayT, on_zero_weight: str = "raise") -> ArrayT:
    """Paper's Multiview Unification: ``G^{-1}(sum_n c_n G(R_n) / sum_n c_n)``, G = 6D map.

    Args:
        R: ``(..., N, 3, 3)`` rotations of the N views (expressed in one common frame).
        w: ``(..., N)`` non-negative confidences ``c_n`` (broadcastable). Zero-weight views are
            ignored entirely (their R may be NaN/garbage). Equal weights give the plain 6D mean.
        on_zero_weight: ``'raise'`` (ValueError if all weights of an entry are zero) or
            ``'nan'`` (such entries return NaN).
    Returns:
        ``(..., 3, 3)`` rotation (Gram–Schmidt of the weighted mean 6D vector).
    """
    _check_shape(R, "R", (3, 3))
    if len(_shape(R)) < 3:
        raise ValueError(f"R: expected shape (..., N, 3, 3), got {_shape(R)}")
    (Rt, wt), is_np = _to_torch(R, w)
    wt, total, empty = _prepare_weights(Rt, wt, on_zero_weight)
    g = torch.cat([Rt[..., :, 0], Rt[..., :, 1]], dim=-1)  # (..., N, 6)
    use = (wt > 0)[..., None]
    g = torch.where(use, g, torch.zeros_like(g))
    mean = (g * wt[..., None]).sum(-2) / torch.where(empty, torch.ones_like(total), total)[..., None]
    out = _sixd_to_matrix_t(mean)
    out = torch.where(empty[..., None, None], torch.full_like(out, float("nan")), out)
    return cast(ArrayT, _restore(out, is_np))


def chordal_l2_mean(R: ArrayT, w: ArrayT | None = None, on_zero_weight: str = "raise") -> ArrayT:
    """Chordal L2 mean: rotation nearest (Frobenius) to the weighted mean matrix.

    Args:
        R: ``(..., N, 3, 3)`` rotations.
        w: optional ``(..., N)`` non-negative weights (default: equal). Zero-weight views are
            ignored. ``on_zero_weight`` as in :func:`weighted_rotation_average_6d`.
    Returns:
        ``(..., 3, 3)``: ``U diag(1, 1, det(U V^T)) V^T`` for ``svd(sum w R / sum w) = U S V^T``.
    """
    _check_shape(R, "R", (3, 3))
    if len(_shape(R)) < 3:
        raise ValueError(f"R: expected shape (..., N, 3, 3), got {_shape(R)}")
    (Rt, wt), is_np = _to_torch(R, w)
    wt, total, empty = _prepare_weights(Rt, wt, on_zero_weight)
    Ru = torch.where((wt > 0)[..., None, None], Rt, torch.zeros_like(Rt))
    M = (Ru * wt[..., None, None]).sum(-3) / torch.where(empty, torch.ones_like(total), total)[..., None, None]
    M = torch.where(empty[..., None, None], torch.eye(3, dtype=M.dtype, device=M.device).expand_as(M), M)
    U, _, Vh = torch.linalg.svd(M)
    d = torch.linalg.det(U @ Vh)
    U = torch.cat([U[..., :2], U[..., 2:] * d[..., None, None]], dim=-1)
    out = U @ Vh
    out = torch.where(empty[..., None, None], torch.full_like(out, float("nan")), out)
    return cast(ArrayT, _restore(out, is_np))


# --------------------------------------------------------------------------------------------
# left/right mirroring (HaMeR-style estimators mirror left hands about the camera's x axis)
# --------------------------------------------------------------------------------------------


def mirror_rotation(R: ArrayT) -> ArrayT:
    """``M R M`` with ``M = diag(-1, 1, 1)`` for ``R (..., 3, 3)``: the rotation seen in a mirror
    that flips x (e.g. un-mirroring a left hand processed as a right hand). An involution."""
    _check_shape(R, "R", (3, 3))
    (t,), is_np = _to_torch(R)
    m = torch.tensor([-1.0, 1.0, 1.0], dtype=t.dtype, device=t.device)
    return cast(ArrayT, _restore(t * m[:, None] * m[None, :], is_np))


def mirror_axis_angle(aa: ArrayT) -> ArrayT:
    """Axis-angle counterpart of :func:`mirror_rotation`: negate the y and z components."""
    _check_shape(aa, "aa", (3,))
    (t,), is_np = _to_torch(aa)
    m = torch.tensor([1.0, -1.0, -1.0], dtype=t.dtype, device=t.device)
    return cast(ArrayT, _restore(t * m, is_np))
