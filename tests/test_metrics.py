"""Tests for reach.metrics against naive per-sample loops and known synthetic geometry."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.linalg import orthogonal_procrustes
from scipy.spatial.transform import Rotation

from reach import metrics as M


def _rng(seed=0):
    return np.random.default_rng(seed)


def _joints(rng, shape=(3, 4), J=21):
    return rng.normal(scale=0.05, size=(*shape, J, 3))


def _corrupt(rng, pred, gt):
    """Inject NaNs into some samples of pred/gt and return a random valid mask."""
    pred, gt = pred.copy(), gt.copy()
    lead = pred.shape[:-2]
    flat_p, flat_g = pred.reshape(-1, *pred.shape[-2:]), gt.reshape(-1, *gt.shape[-2:])
    n = flat_p.shape[0]
    flat_p[rng.integers(n), rng.integers(pred.shape[-2]), 1] = np.nan
    flat_g[rng.integers(n), rng.integers(pred.shape[-2]), 0] = np.nan
    valid = rng.random(lead) > 0.25
    return flat_p.reshape(pred.shape), flat_g.reshape(gt.shape), valid


def _sample_ok(p, g, v):
    return bool(v) and np.all(np.isfinite(p)) and np.all(np.isfinite(g))


def _loop_mpjpe(pred, gt, valid):
    out = np.full(pred.shape[:-2], np.nan)
    for idx in np.ndindex(*pred.shape[:-2]):
        p, g = pred[idx], gt[idx]
        if not _sample_ok(p, g, valid[idx]):
            continue
        out[idx] = sum(math.dist(p[j], g[j]) for j in range(p.shape[0])) / p.shape[0]
    return out


def _ref_umeyama_align(X, Y):
    """Textbook Umeyama (1991) with scale and det fix: returns aligned X."""
    mx, my = X.mean(0), Y.mean(0)
    Xc, Yc = X - mx, Y - my
    U, D, Vt = np.linalg.svd(Yc.T @ Xc / len(X))
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    s = np.trace(np.diag(D) @ S) / ((Xc**2).sum() / len(X))
    return (s * (R @ X.T)).T + (my - s * R @ mx)


def _ref_freihand_align(pred, gt):
    """FreiHAND-evaluator-style alignment (orthogonal Procrustes, reflections allowed)."""
    cg, cp = gt.mean(0), pred.mean(0)
    g, p = gt - cg, pred - cp
    ng, np_ = np.linalg.norm(g), np.linalg.norm(p)
    R, s = orthogonal_procrustes(g / ng, p / np_)
    return (p / np_) @ R.T * s * ng + cg


def _rand_rotmats(rng, n):
    return Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()


# --------------------------------------------------------------------------- loops


def test_mpjpe_matches_loop_with_nans_and_mask():
    rng = _rng(1)
    pred, gt, valid = _corrupt(rng, _joints(rng), _joints(rng))
    got = M.mpjpe(pred, gt, valid)
    assert got.shape == (3, 4)
    np.testing.assert_allclose(got, _loop_mpjpe(pred, gt, valid), rtol=1e-12, equal_nan=True)
    assert np.isnan(got).any() and np.isfinite(got).any()


def test_root_relative_matches_loop():
    rng = _rng(2)
    pred, gt, valid = _corrupt(rng, _joints(rng), _joints(rng))
    ref = _loop_mpjpe(pred - pred[..., :1, :], gt - gt[..., :1, :], valid)
    np.testing.assert_allclose(M.mpjpe_root_relative(pred, gt, valid=valid), ref, rtol=1e-12, equal_nan=True)
    ref5 = _loop_mpjpe(pred - pred[..., 5:6, :], gt - gt[..., 5:6, :], valid)
    np.testing.assert_allclose(M.mpjpe_root_relative(pred, gt, 5, valid), ref5, rtol=1e-12, equal_nan=True)


@pytest.mark.parametrize("allow_reflection", [False, True])
def test_pa_mpjpe_matches_loop(allow_reflection):
    rng = _rng(3)
    gt = _joints(rng, (5, 6))
    pred = gt + rng.normal(scale=0.02, size=gt.shape)
    pred[0, 0] = gt[0, 0] * [-1.0, 1.0, 1.0] + 0.01 * rng.normal(size=(21, 3))  # reflection case
    pred, gt, valid = _corrupt(rng, pred, gt)
    ref = np.full(gt.shape[:-2], np.nan)
    align = _ref_freihand_align if allow_reflection else (lambda p, g: _ref_umeyama_align(p, g))
    for idx in np.ndindex(*gt.shape[:-2]):
        if _sample_ok(pred[idx], gt[idx], valid[idx]):
            ref[idx] = np.mean(np.linalg.norm(align(pred[idx], gt[idx]) - gt[idx], axis=-1))
    got = M.pa_mpjpe(pred, gt, allow_reflection=allow_reflection, valid=valid)
    np.testing.assert_allclose(got, ref, rtol=1e-6, atol=1e-10, equal_nan=True)


def test_joint_angle_error_matches_loop():
    rng = _rng(4)
    n = 6
    gt = _rand_rotmats(rng, n * 15).reshape(n, 15, 3, 3)
    pred = _rand_rotmats(rng, n * 15).reshape(n, 15, 3, 3)
    pred[2, 7] = np.nan
    valid = np.array([True, True, True, False, True, True])
    ref = np.full(n, np.nan)
    for i in range(n):
        if not valid[i] or not np.all(np.isfinite(pred[i])):
            continue
        angles = [
            (Rotation.from_matrix(pred[i, j]).inv() * Rotation.from_matrix(gt[i, j])).magnitude() for j in range(15)
        ]
        ref[i] = np.degrees(sum(angles) / 15)
    got = M.joint_angle_error(pred, gt, valid)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-6, equal_nan=True)


def test_global_orientation_error_matches_loop_and_rotvec():
    rng = _rng(5)
    gt, pred = _rand_rotmats(rng, 8), _rand_rotmats(rng, 8)
    ref = [np.degrees((Rotation.from_matrix(p).inv() * Rotation.from_matrix(g)).magnitude()) for p, g in zip(pred, gt)]
    np.testing.assert_allclose(M.global_orientation_error(pred, gt), ref, atol=1e-6)
    rv = lambda R: Rotation.from_matrix(R).as_rotvec()  # noqa: E731
    np.testing.assert_allclose(M.global_orientation_error(rv(pred), rv(gt), rotvec=True), ref, atol=1e-6)
    valid = np.ones(8, bool)
    valid[3] = False
    got = M.global_orientation_error(pred, gt, valid=valid)
    assert np.isnan(got[3]) and np.isfinite(np.delete(got, 3)).all()


def test_acceleration_error_matches_loop():
    rng = _rng(6)
    B, T, J = 2, 9, 21
    pred, gt = rng.normal(size=(B, T, J, 3)), rng.normal(size=(B, T, J, 3))
    pred[0, 4, 3, 2] = np.nan
    valid = np.ones((B, T), bool)
    valid[1, 0] = False
    ref = np.full((B, T - 2), np.nan)
    for b in range(B):
        for t in range(1, T - 1):
            frames = (t - 1, t, t + 1)
            if not all(valid[b, f] and np.isfinite(pred[b, f]).all() and np.isfinite(gt[b, f]).all() for f in frames):
                continue
            errs = []
            for j in range(J):
                ap = pred[b, t - 1, j] - 2 * pred[b, t, j] + pred[b, t + 1, j]
                ag = gt[b, t - 1, j] - 2 * gt[b, t, j] + gt[b, t + 1, j]
                errs.append(math.dist(ap, ag))
            ref[b, t - 1] = sum(errs) / J
    got = M.acceleration_error(pred, gt, valid=valid)
    np.testing.assert_allclose(got, ref, rtol=1e-12, equal_nan=True)
    assert np.isnan(got[0, 2:5]).all() and np.isnan(got[1, 0]) and np.isfinite(got[1, 1])
    np.testing.assert_allclose(
        M.acceleration_error(pred, gt, fps=30.0, valid=valid), ref * 900.0, rtol=1e-12, equal_nan=True
    )


def test_pck_matches_loop():
    rng = _rng(7)
    pred, gt, valid = _corrupt(rng, _joints(rng), _joints(rng))
    th = np.array([0.0, 0.02, 0.05, 0.1])
    got = M.pck(pred, gt, th, valid)
    assert got.shape == (3, 4, 4)
    for idx in np.ndindex(3, 4):
        if not _sample_ok(pred[idx], gt[idx], valid[idx]):
            assert np.isnan(got[idx]).all()
            continue
        for k, t in enumerate(th):
            hits = sum(math.dist(pred[idx][j], gt[idx][j]) <= t for j in range(21))
            assert got[idx][k] == pytest.approx(hits / 21)
    np.testing.assert_array_equal(M.pck(pred, gt, 0.05, valid), got[..., 2])


def test_auc_matches_loop():
    rng = _rng(8)
    errors = rng.uniform(0, 0.07, size=(50, 21))
    errors[3] = np.nan
    finite = errors[np.isfinite(errors)]
    th = np.linspace(0.0, 0.05, 100)
    curve = [sum(e <= t for e in finite) / finite.size for t in th]
    ref = np.trapezoid(curve, th) / np.trapezoid(np.ones_like(th), th)
    assert M.auc_pck(errors) == pytest.approx(ref, rel=1e-12)
    np.testing.assert_allclose(M.pck_curve(errors, th), curve)


def test_arctic_mpjpe_ra_matches_loop():
    rng = _rng(9)
    pl, gl, pr, gr = (_joints(rng, (7,)) for _ in range(4))
    vl = np.array([1, 1, 0, 0, 1, 1, 1], bool)
    vr = np.array([1, 0, 1, 0, 1, 1, 1], bool)
    pr[5, 2] = np.nan
    ref = np.full(7, np.nan)
    for f in range(7):
        vals = [
            np.mean(np.linalg.norm((p[f] - p[f, 0]) - (g[f] - g[f, 0]), axis=-1))
            for p, g, v in ((pl, gl, vl), (pr, gr, vr))
            if v[f] and np.isfinite(p[f]).all()
        ]
        if vals:
            ref[f] = sum(vals) / len(vals)
    np.testing.assert_allclose(M.arctic_mpjpe_ra(pl, gl, pr, gr, vl, vr), ref, rtol=1e-12, equal_nan=True)


# --------------------------------------------------------------------------- known geometry


def test_identical_is_zero():
    rng = _rng(10)
    x = _joints(rng)
    for f in (M.mpjpe, M.mpjpe_root_relative, M.pa_mpjpe):
        np.testing.assert_allclose(f(x, x), 0.0, atol=1e-12)
    R = _rand_rotmats(rng, 30).reshape(2, 15, 3, 3)
    np.testing.assert_allclose(M.joint_angle_error(R, R), 0.0, atol=1e-5)
    assert M.auc_pck(M.joint_errors(x, x)) == 1.0


def test_similarity_copy_has_zero_pa_but_large_mpjpe():
    rng = _rng(11)
    gt = _joints(rng, (10,))
    R = _rand_rotmats(rng, 10)
    s = rng.uniform(0.5, 2.0, size=10)
    t = rng.normal(scale=0.5, size=(10, 3))
    pred = s[:, None, None] * np.einsum("nij,nkj->nki", R, gt) + t[:, None, :]
    assert np.all(M.pa_mpjpe(pred, gt) < 1e-9)
    assert np.all(M.mpjpe(pred, gt) > 0.02)
    aligned = M.align_procrustes(pred, gt)
    np.testing.assert_allclose(aligned, gt, atol=1e-9)


def test_reflection_needs_allow_reflection():
    rng = _rng(12)
    gt = _joints(rng, (5,))
    pred = gt * np.array([1.0, -1.0, 1.0])  # mirror copy
    assert np.all(M.pa_mpjpe(pred, gt, allow_reflection=True) < 1e-9)
    assert np.all(M.pa_mpjpe(pred, gt) > 5e-3)


def test_degenerate_sample_is_nan():
    rng = _rng(13)
    gt = _joints(rng, (3,))
    pred = gt.copy()
    pred[1] = 0.1  # all joints coincide
    got = M.pa_mpjpe(pred, gt)
    assert np.isnan(got[1]) and np.all(got[[0, 2]] < 1e-9)


def test_one_joint_rotated_90_deg_gives_6_deg():
    rng = _rng(14)
    gt = _rand_rotmats(rng, 15)
    pred = gt.copy()
    pred[6] = gt[6] @ Rotation.from_euler("z", 90, degrees=True).as_matrix()
    assert M.joint_angle_error(pred, gt) == pytest.approx(6.0, abs=1e-6)
    batched = M.joint_angle_error(np.stack([pred, gt]), np.stack([gt, gt]))
    np.testing.assert_allclose(batched, [6.0, 0.0], atol=1e-6)


def test_joint_angle_representations_agree():
    rng = _rng(15)
    Rp = _rand_rotmats(rng, 4 * 15).reshape(4, 15, 3, 3)
    Rg = _rand_rotmats(rng, 4 * 15).reshape(4, 15, 3, 3)
    aa = lambda R: Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(4, 15, 3)  # noqa: E731
    ref = M.joint_angle_error(Rp, Rg)
    np.testing.assert_allclose(M.joint_angle_error(aa(Rp), aa(Rg)), ref, atol=1e-6)
    np.testing.assert_allclose(M.joint_angle_error(aa(Rp).reshape(4, 45), Rg), ref, atol=1e-6)


def test_translation_gives_d_and_zero_root_relative():
    rng = _rng(16)
    gt = _joints(rng)
    d = 0.037
    direction = np.array([2.0, -1.0, 2.0]) / 3.0
    pred = gt + d * direction
    np.testing.assert_allclose(M.mpjpe(pred, gt), d, rtol=1e-12)
    np.testing.assert_allclose(M.mpjpe_root_relative(pred, gt), 0.0, atol=1e-15)


def test_constant_velocity_offset_has_zero_accel_error_and_quadratic_gives_c():
    rng = _rng(17)
    T = 12
    gt = rng.normal(size=(T, 21, 3))
    t = np.arange(T)[:, None, None]
    v, c0 = rng.normal(size=(21, 3)), rng.normal(size=(21, 3))
    np.testing.assert_allclose(M.acceleration_error(gt + c0 + v * t, gt), 0.0, atol=1e-12)
    acc = np.array([0.0, 0.0, 0.004])  # 4 mm/frame^2 on every joint
    got = M.acceleration_error(gt + 0.5 * acc * t**2, gt)
    np.testing.assert_allclose(got, 0.004, rtol=1e-9)
    np.testing.assert_allclose(M.acceleration_error(gt + 0.5 * acc * t**2, gt, fps=10), 0.4, rtol=1e-9)


def test_pck_threshold_above_max_is_one_and_auc_perfect_is_one():
    rng = _rng(18)
    pred, gt = _joints(rng), _joints(rng)
    emax = np.nanmax(M.joint_errors(pred, gt))
    np.testing.assert_array_equal(M.pck(pred, gt, emax + 1e-9), 1.0)
    assert M.auc_pck(np.zeros((10, 21))) == 1.0
    assert M.auc_pck(np.full(5, 1.0)) == 0.0
    # single error e: the curve steps at e, so AUC ~ (hi - e) / hi up to half a threshold step
    assert M.auc_pck(np.array([0.02])) == pytest.approx(0.6, abs=0.5 / 99)


def test_arctic_invalid_hand_averages_only_valid_one():
    rng = _rng(19)
    pl, gl, pr, gr = (_joints(rng, (2,)) for _ in range(4))
    right_only = M.mpjpe_root_relative(pr, gr)
    got = M.arctic_mpjpe_ra(pl, gl, pr, gr, np.array([False, False]), np.array([True, False]))
    assert got[0] == pytest.approx(right_only[0]) and np.isnan(got[1])
    both = M.arctic_mpjpe_ra(pl, gl, pr, gr)
    np.testing.assert_allclose(both, 0.5 * (M.mpjpe_root_relative(pl, gl) + right_only))


def test_summarize_flat_nan_safe():
    vals = np.array([1.0, np.nan, 3.0, 8.0])
    out = M.summarize({"pa_mpjpe_mm": vals, "empty": np.full(3, np.nan)})
    assert out["pa_mpjpe_mm_mean"] == 4.0 and out["pa_mpjpe_mm_median"] == 3.0
    assert out["pa_mpjpe_mm_count"] == 3 and out["empty_count"] == 0
    assert math.isnan(out["empty_mean"])
    assert all(isinstance(v, (int, float)) for v in out.values())
    json.dumps(out)  # flat and serialisable
    assert set(M.summarize({"x": [1.0]}, median=False)) == {"x_mean", "x_count"}
    np.testing.assert_allclose(M.to_mm([0.001, np.nan]), [1.0, np.nan])


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: M.mpjpe(np.zeros((4, 21, 2)), np.zeros((4, 21, 2))), "pred"),
        (lambda: M.mpjpe(np.zeros((4, 21, 3)), np.zeros((4, 20, 3))), "pred and gt"),
        (lambda: M.mpjpe(np.zeros((4, 21, 3)), np.zeros((4, 21, 3)), np.ones(3, bool)), "valid"),
        (lambda: M.mpjpe(np.zeros((4, 21, 3)), np.zeros((4, 21, 3)), np.ones(4)), "valid"),
        (lambda: M.mpjpe_root_relative(np.zeros((21, 3)), np.zeros((21, 3)), root=21), "root"),
        (lambda: M.pa_mpjpe(np.zeros(3), np.zeros(3)), "pred"),
        (lambda: M.joint_angle_error(np.zeros((2, 16, 3)), np.zeros((2, 16, 3))), "pred_local_rot"),
        (lambda: M.joint_angle_error(np.zeros((2, 15, 3)), np.zeros((3, 15, 3))), "pred_local_rot and gt_local_rot"),
        (lambda: M.joint_angle_error(np.ones((15, 3, 3)), np.ones((15, 3, 3))), "pred_local_rot"),
        (lambda: M.global_orientation_error(np.zeros((4, 3)), np.zeros((4, 3))), "pred_R"),
        (lambda: M.acceleration_error(np.zeros((2, 21, 3)), np.zeros((2, 21, 3))), "pred_seq"),
        (lambda: M.acceleration_error(np.zeros((5, 21, 3)), np.zeros((5, 21, 3)), fps=0), "fps"),
        (lambda: M.pck(np.zeros((21, 3)), np.zeros((21, 3)), [[0.1]]), "thresholds"),
        (lambda: M.auc_pck(np.zeros(3), lo=0.05, hi=0.0), "lo, hi"),
        (lambda: M.auc_pck(np.zeros(3), steps=1), "steps"),
        (lambda: M.arctic_mpjpe_ra(*(np.zeros((2, 21, 3)),) * 2, *(np.zeros((3, 21, 3)),) * 2), "pred_l and pred_r"),
        (lambda: M.arctic_mpjpe_ra(*(np.zeros((2, 21, 3)),) * 4, valid_l=np.ones(3, bool)), "valid_l"),
    ],
)
def test_bad_input_raises_naming_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
