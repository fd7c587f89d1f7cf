"""Hand-pose evaluation metrics (numpy in, numpy out).

Units
-----
Every distance metric returns **metres** per sample (SI, like the rest of REACH); convert at the
report edge with :func:`to_mm`. Angle metrics return **degrees**. Acceleration error returns
m/frame² (or m/s² when ``fps`` is given).

Shapes and validity
-------------------
Joint arrays are float arrays shaped ``(..., J, 3)`` in any common frame (both arguments in the
same frame); the leading dims ``...`` index samples (hands/frames). A sample is *excluded* when any
of its joints in ``pred`` or ``gt`` is non-finite, or when its entry in the optional boolean
``valid`` mask (shape ``(...,)``) is False: its per-sample result is NaN. Reductions over samples
(:func:`summarize`, :func:`pck_curve`, :func:`auc_pck`) ignore NaNs. Joint order is the canonical
21-joint order of ``reach.body.joints`` (0 = wrist); metrics themselves accept any J.

Mean conventions: per-sample values are means over joints; dataset values are means over
samples of those (every valid sample weighs the same).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from reach.geometry.align import umeyama
from reach.geometry.rotations import axis_angle_to_matrix, geodesic_angle

N_FINGER_JOINTS = 15
M_TO_MM = 1000.0


# --------------------------------------------------------------------------- helpers


def to_mm(x: ArrayLike) -> np.ndarray:
    """Metres -> millimetres (for reports). Accepts any array; NaNs pass through."""
    return np.asarray(x, dtype=np.float64) * M_TO_MM


def _points(x: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-1] != 3 or arr.shape[-2] < 1:
        raise ValueError(f"{name}: expected shape (..., J, 3) with J >= 1, got {arr.shape}")
    return arr


def _pair(pred: ArrayLike, gt: ArrayLike, pred_name: str = "pred", gt_name: str = "gt"):
    p, g = _points(pred, pred_name), _points(gt, gt_name)
    if p.shape != g.shape:
        raise ValueError(f"{pred_name} and {gt_name} must have the same shape, got {p.shape} and {g.shape}")
    return p, g


def _valid_mask(valid: ArrayLike | None, shape: tuple[int, ...], name: str = "valid") -> np.ndarray:
    if valid is None:
        return np.ones(shape, dtype=bool)
    v = np.asarray(valid)
    if v.dtype != np.bool_:
        raise ValueError(f"{name}: expected a boolean mask of shape {shape}, got dtype {v.dtype} shape {v.shape}")
    if v.shape != shape:
        raise ValueError(f"{name}: expected shape {shape} (the sample dims), got {v.shape}")
    return v


def _sample_ok(p: np.ndarray, g: np.ndarray, valid: ArrayLike | None) -> np.ndarray:
    """(...,) bool: sample has finite pred and gt joints and is marked valid."""
    ok = np.isfinite(p).all(axis=(-2, -1)) & np.isfinite(g).all(axis=(-2, -1))
    return ok & _valid_mask(valid, p.shape[:-2])


def _nanmean(x: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Mean over finite entries; NaN where there are none (no RuntimeWarning)."""
    finite = np.isfinite(x)
    count = finite.sum(axis=axis)
    total = np.where(finite, x, 0.0).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _root_index(root: int, n_joints: int) -> int:
    if not isinstance(root, (int, np.integer)) or not 0 <= root < n_joints:
        raise ValueError(f"root: expected an integer joint index in [0, {n_joints}), got {root!r}")
    return int(root)


# --------------------------------------------------------------------------- alignments


def align_root(pts: ArrayLike, root: int = 0) -> np.ndarray:
    """Subtract the root joint (default 0 = wrist): ``(..., J, 3) -> (..., J, 3)``, same units."""
    p = _points(pts, "pts")
    r = _root_index(root, p.shape[-2])
    return p - p[..., r : r + 1, :]


def align_procrustes(
    pred: ArrayLike, gt: ArrayLike, allow_reflection: bool = False, valid: ArrayLike | None = None
) -> np.ndarray:
    """Similarity-align ``pred`` onto ``gt`` per sample (Umeyama with scale).

    pred, gt: (..., J, 3), same frame and units. Returns ``s·R·pred + t`` with (s, R, t)
    minimising the summed squared joint distance to ``gt``. ``allow_reflection=False`` (default)
    applies the det-sign fix so R is a proper rotation; ``True`` is FreiHAND's evaluator variant
    (orthogonal Procrustes, det(R) = ±1). Excluded samples (non-finite / ``valid`` False) and
    degenerate ones (fewer than 3 joints, coincident or collinear joints; see
    ``reach.geometry.align.umeyama``) come back as NaN.
    """
    p, g = _pair(pred, gt)
    ok = _sample_ok(p, g, valid)
    out = np.full_like(p, np.nan)
    if ok.any():
        sim = umeyama(p[ok], g[ok], with_scale=True, allow_reflection=allow_reflection, on_degenerate="nan")
        out[ok] = sim.apply(p[ok])
    return out


# --------------------------------------------------------------------------- distance metrics


def joint_errors(pred: ArrayLike, gt: ArrayLike, valid: ArrayLike | None = None) -> np.ndarray:
    """Per-joint L2 error ``|pred - gt|``: (..., J, 3) x2 -> (..., J), metres.

    Excluded samples are NaN for all their joints.
    """
    p, g = _pair(pred, gt)
    ok = _sample_ok(p, g, valid)
    err = np.linalg.norm(p - g, axis=-1)
    err[~ok] = np.nan
    return err


def mpjpe(pred: ArrayLike, gt: ArrayLike, valid: ArrayLike | None = None) -> np.ndarray:
    """Absolute MPJPE: mean over joints of the L2 error, per sample. (..., J, 3) x2 -> (...,), m."""
    return joint_errors(pred, gt, valid).mean(axis=-1)


def mpjpe_root_relative(pred: ArrayLike, gt: ArrayLike, root: int = 0, valid: ArrayLike | None = None) -> np.ndarray:
    """Root-relative MPJPE: subtract joint ``root`` (0 = wrist) from both, then :func:`mpjpe`.

    (..., J, 3) x2 -> (...,), metres.
    """
    p, g = _pair(pred, gt)
    return mpjpe(align_root(p, root), align_root(g, root), valid)


def pa_mpjpe(
    pred: ArrayLike, gt: ArrayLike, allow_reflection: bool = False, valid: ArrayLike | None = None
) -> np.ndarray:
    """Procrustes-aligned MPJPE (see :func:`align_procrustes`), per sample.

    (..., J, 3) x2 -> (...,), metres. Degenerate or excluded samples are NaN.
    """
    p, g = _pair(pred, gt)
    return mpjpe(align_procrustes(p, g, allow_reflection, valid), g)


def arctic_mpjpe_ra(
    pred_l: ArrayLike,
    gt_l: ArrayLike,
    pred_r: ArrayLike,
    gt_r: ArrayLike,
    valid_l: ArrayLike | None = None,
    valid_r: ArrayLike | None = None,
    root: int = 0,
) -> np.ndarray:
    """ARCTIC "mpjpe.ra": wrist-aligned MPJPE averaged over the valid hands of each frame.

    pred_*/gt_*: (..., J, 3) left/right joints (same leading dims for both hands); valid_*:
    optional (...,) bool. Per frame: root-relative MPJPE of each valid hand, then the mean over
    the valid hands (nanmean over hands). Returns (...,) metres; NaN where neither hand is valid.
    Reduce over frames with a nanmean (e.g. :func:`summarize`).
    """
    pl, gl = _pair(pred_l, gt_l, "pred_l", "gt_l")
    pr, gr = _pair(pred_r, gt_r, "pred_r", "gt_r")
    if pl.shape[:-2] != pr.shape[:-2]:
        raise ValueError(f"pred_l and pred_r must share the frame dims, got {pl.shape} and {pr.shape}")
    e_l = mpjpe_root_relative(pl, gl, root, _valid_mask(valid_l, pl.shape[:-2], "valid_l"))
    e_r = mpjpe_root_relative(pr, gr, root, _valid_mask(valid_r, pr.shape[:-2], "valid_r"))
    return _nanmean(np.stack([e_l, e_r], axis=-1), axis=-1)


def acceleration_error(
    pred_seq: ArrayLike, gt_seq: ArrayLike, fps: float | None = None, valid: ArrayLike | None = None
) -> np.ndarray:
    """Acceleration error of joint sequences.

    pred_seq, gt_seq: (..., T, J, 3), T >= 3, metres; valid: optional (..., T) bool per frame.
    The acceleration of each joint is the second finite difference x[t-1] - 2 x[t] + x[t+1];
    the error of frame t is the mean over joints of |a_pred - a_gt|. Returns (..., T-2), entry i
    centred on frame i+1, in m/frame² (m/s² when ``fps`` is given: multiplied by fps²). Only
    triples of three valid frames count: any excluded frame (non-finite joint or ``valid``
    False) makes the differences that use it NaN.
    """
    p, g = _pair(pred_seq, gt_seq, "pred_seq", "gt_seq")
    if p.ndim < 3 or p.shape[-3] < 3:
        raise ValueError(f"pred_seq: expected shape (..., T, J, 3) with T >= 3, got {p.shape}")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive finite frame rate, got {fps!r}")
    ok = _sample_ok(p, g, valid)  # (..., T)
    accel = lambda x: x[..., :-2, :, :] - 2.0 * x[..., 1:-1, :, :] + x[..., 2:, :, :]  # noqa: E731
    err = np.linalg.norm(accel(p) - accel(g), axis=-1).mean(axis=-1)
    err[~(ok[..., :-2] & ok[..., 1:-1] & ok[..., 2:])] = np.nan
    return err if fps is None else err * float(fps) ** 2


# --------------------------------------------------------------------------- PCK / AUC


def _thresholds(thresholds: ArrayLike, name: str = "thresholds") -> np.ndarray:
    th = np.asarray(thresholds, dtype=np.float64)
    if th.ndim > 1 or th.size == 0 or not np.all(np.isfinite(th)) or np.any(th < 0):
        raise ValueError(f"{name}: expected a scalar or 1-D array of finite thresholds >= 0 (m), got shape {th.shape}")
    return th


def pck(pred: ArrayLike, gt: ArrayLike, thresholds: ArrayLike, valid: ArrayLike | None = None) -> np.ndarray:
    """Fraction of a sample's joints with L2 error <= threshold (metres).

    pred, gt: (..., J, 3); thresholds: scalar or (K,). Returns (...,) for a scalar threshold,
    (..., K) otherwise; excluded samples are NaN. The dataset PCK is the nanmean over samples.
    """
    th = _thresholds(thresholds)
    err = joint_errors(pred, gt, valid)
    out = (err[..., None] <= th.reshape(-1)).mean(axis=-2)
    out[np.isnan(err).any(axis=-1)] = np.nan
    return out[..., 0] if th.ndim == 0 else out


def pck_curve(errors: ArrayLike, thresholds: ArrayLike) -> np.ndarray:
    """Pooled PCK curve: fraction of all finite ``errors`` (any shape, metres) <= each threshold.

    thresholds: (K,) -> (K,). NaN errors (excluded samples) are ignored; all-NaN gives NaN.
    """
    th = np.atleast_1d(_thresholds(thresholds))
    e = np.asarray(errors, dtype=np.float64).reshape(-1)
    if np.any(e < 0):
        raise ValueError("errors: expected non-negative distances")
    e = e[np.isfinite(e)]
    if e.size == 0:
        return np.full(th.shape, np.nan)
    return (e[:, None] <= th).mean(axis=0)


def auc_pck(errors: ArrayLike, lo: float = 0.0, hi: float = 0.05, steps: int = 100) -> float:
    """Area under the PCK curve over [lo, hi] metres, normalised to [0, 1].

    errors: per-joint errors of any shape (e.g. :func:`joint_errors` of Procrustes-aligned
    joints), metres; NaNs ignored. As in the hand-pose literature (FreiHAND's evaluator:
    ``np.linspace(0, 0.05, 100)``, trapezoid rule divided by the trapezoid of 1): ``steps``
    uniformly spaced thresholds from lo to hi inclusive, trapezoid integral / (hi - lo).
    """
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise ValueError(f"lo, hi: expected 0 <= lo < hi (metres), got lo={lo!r}, hi={hi!r}")
    if not isinstance(steps, (int, np.integer)) or steps < 2:
        raise ValueError(f"steps: expected an integer >= 2, got {steps!r}")
    th = np.linspace(lo, hi, int(steps))
    y = pck_curve(errors, th)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(th)) / (hi - lo))


# --------------------------------------------------------------------------- rotations


def _check_rotmats(R: np.ndarray, name: str, atol: float = 1e-3) -> None:
    finite = np.isfinite(R).all(axis=(-2, -1))
    Rf = R[finite]
    eye = np.eye(3)
    ortho = np.abs(np.einsum("...ji,...jk->...ik", Rf, Rf) - eye).max(axis=(-2, -1)) <= atol
    proper = np.linalg.det(Rf) > 0
    if not np.all(ortho & proper):
        raise ValueError(f"{name}: expected rotation matrices (orthonormal, det +1) of shape {R.shape}")


def _rotvec_to_rotmat(v: np.ndarray) -> np.ndarray:
    finite = np.isfinite(v).all(axis=-1, keepdims=True)
    R = np.asarray(axis_angle_to_matrix(np.where(finite, v, 0.0)), dtype=np.float64)
    return np.where(finite[..., None], R, np.nan)


def _finger_rotmats(x: ArrayLike, name: str) -> np.ndarray:
    """Local finger-joint rotations as (..., 15, 3, 3) matrices from matrices/axis-angle/θ."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim >= 3 and a.shape[-3:] == (N_FINGER_JOINTS, 3, 3):
        _check_rotmats(a, name)
        return a
    if a.ndim >= 2 and a.shape[-2:] == (N_FINGER_JOINTS, 3):
        return _rotvec_to_rotmat(a)
    if a.ndim >= 1 and a.shape[-1] == 3 * N_FINGER_JOINTS:
        return _rotvec_to_rotmat(a.reshape(*a.shape[:-1], N_FINGER_JOINTS, 3))
    raise ValueError(
        f"{name}: expected (..., 15, 3, 3) rotation matrices, (..., 15, 3) axis-angle or "
        f"(..., 45) MANO finger pose, got {a.shape}"
    )


def _angle_deg(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """Geodesic angle in degrees, NaN where either input is non-finite."""
    finite = np.isfinite(R1).all(axis=(-2, -1)) & np.isfinite(R2).all(axis=(-2, -1))
    safe = lambda R: np.where(finite[..., None, None], R, np.eye(3))  # noqa: E731
    ang = np.asarray(geodesic_angle(safe(R1), safe(R2)), dtype=np.float64)
    return np.where(finite, np.degrees(ang), np.nan)


def joint_angle_error(pred_local_rot: ArrayLike, gt_local_rot: ArrayLike, valid: ArrayLike | None = None) -> np.ndarray:
    """Mean joint-angle error of the 15 finger joints, per sample, degrees.

    Inputs: local (parent-relative) rotations of the 15 MANO finger joints, each as
    (..., 15, 3, 3) matrices, (..., 15, 3) axis-angle (radians) or (..., 45) MANO θ; the two
    may use different representations but must share the sample dims ``...``. The error of a
    joint is the geodesic angle arccos((tr(R̂ᵀR) - 1) / 2). Mean convention: mean over the 15
    joints per sample (returned, shape (...,)), then mean over samples (:func:`summarize`).
    A sample with any non-finite rotation, or ``valid`` False, is NaN. The global (root)
    orientation is excluded; report it with :func:`global_orientation_error`.
    """
    Rp = _finger_rotmats(pred_local_rot, "pred_local_rot")
    Rg = _finger_rotmats(gt_local_rot, "gt_local_rot")
    if Rp.shape != Rg.shape:
        raise ValueError(
            f"pred_local_rot and gt_local_rot must share the sample dims, got "
            f"{np.shape(pred_local_rot)} and {np.shape(gt_local_rot)}"
        )
    err = _angle_deg(Rp, Rg).mean(axis=-1)
    return np.where(_valid_mask(valid, err.shape), err, np.nan)


def global_orientation_error(
    pred_R: ArrayLike, gt_R: ArrayLike, rotvec: bool = False, valid: ArrayLike | None = None
) -> np.ndarray:
    """Geodesic angle between global hand orientations, per sample, degrees.

    pred_R, gt_R: (..., 3, 3) rotation matrices, or (..., 3) axis-angle (radians) when
    ``rotvec=True`` (explicit, since a (3, 3) array would otherwise be ambiguous).
    Returns (...,); NaN for non-finite inputs or ``valid`` False.
    """
    mats = []
    for x, name in ((pred_R, "pred_R"), (gt_R, "gt_R")):
        a = np.asarray(x, dtype=np.float64)
        if rotvec:
            if a.ndim < 1 or a.shape[-1] != 3:
                raise ValueError(f"{name}: expected (..., 3) axis-angle, got {a.shape}")
            a = _rotvec_to_rotmat(a)
        else:
            if a.ndim < 2 or a.shape[-2:] != (3, 3):
                raise ValueError(f"{name}: expected (..., 3, 3) rotation matrices, got {a.shape}")
            _check_rotmats(a, name)
        mats.append(a)
    if mats[0].shape != mats[1].shape:
        raise ValueError(f"pred_R and gt_R must have the same shape, got {np.shape(pred_R)} and {np.shape(gt_R)}")
    err = _angle_deg(*mats)
    return np.where(_valid_mask(valid, err.shape), err, np.nan)


# --------------------------------------------------------------------------- reduction


def summarize(per_sample: Mapping[str, ArrayLike], median: bool = True) -> dict[str, float | int]:
    """Flat, NaN-safe summary of per-sample metrics (for ``dvc metrics diff`` / JSON reports).

    per_sample: name -> array of per-sample values of any shape (already in report units, e.g.
    ``to_mm(pa_mpjpe(...))``). For each name: ``{name}_mean`` (mean over finite samples),
    ``{name}_median`` (if ``median``) and ``{name}_count`` (number of finite samples, int).
    Mean/median are NaN when the count is 0.
    """
    out: dict[str, float | int] = {}
    for name, values in per_sample.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"per_sample: keys must be non-empty strings, got {name!r}")
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        v = v[np.isfinite(v)]
        out[f"{name}_mean"] = float(v.mean()) if v.size else float("nan")
        if median:
            out[f"{name}_median"] = float(np.median(v)) if v.size else float("nan")
        out[f"{name}_count"] = int(v.size)
    return out
