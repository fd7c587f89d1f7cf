"""Robust triangulation with camera selection, on known synthetic room geometry.

Rig: 640x480 pinhole cameras (f = 350 px) on the walls of a 6 x 5 x 2.6 m room looking in; points
uniform in the room. Outliers are rays aimed at a wrong 3D point: either on another camera's ray at
a wrong depth (an "epipolar" outlier: that pair meets exactly) or 0.3-1.5 m away from the truth.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

import reach.geometry.robust_triangulation as rt
from reach.geometry.cameras import PinholeCamera
from reach.geometry.robust_triangulation import DEFAULT_ACCEPT_M, DEFAULT_TAU_M, triangulate_robust
from reach.geometry.triangulate import ray_distances, triangulate_rays_dlt

ROOM = np.array([6.0, 5.0, 2.6])
F = 350.0


def look_at(center, target):
    z = (target - center) / np.linalg.norm(target - center)
    x = np.cross(z, [0.0, 0, 1])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ center


def wall_rig(rng, n_cams):
    K = np.array([[F, 0, 319.5], [0, F, 239.5], [0, 0, 1]])
    cams = []
    for i in range(n_cams):
        s, z = rng.uniform(0.1, 0.9), rng.uniform(1.8, 2.5)
        c = [
            np.array([s * ROOM[0], 0.05, z]),
            np.array([ROOM[0] - 0.05, s * ROOM[1], z]),
            np.array([s * ROOM[0], ROOM[1] - 0.05, z]),
            np.array([0.05, s * ROOM[1], z]),
        ][i % 4]
        target = ROOM / 2 * [1, 1, 0.7] + rng.normal(0, 0.4, 3)
        cams.append(PinholeCamera(640, 480, K, np.zeros(5), *look_at(c, target)))
    return cams


def scene(seed, n_cams, n_points, noise_px=0.0, outlier_frac=0.0):
    """origins, dirs (P, C, 3); weights (P, C) (0 = outside the image); truth X; outlier mask."""
    rng = np.random.default_rng(seed)
    cams = wall_rig(rng, n_cams)
    X = rng.uniform([0.5, 0.5, 0.3], ROOM - [0.5, 0.5, 0.6], (n_points, 3))
    P, C = n_points, n_cams
    O = np.broadcast_to(np.stack([c.center for c in cams]), (P, C, 3)).copy()
    D = np.zeros((P, C, 3))
    present = np.zeros((P, C), bool)
    for j, cam in enumerate(cams):
        uv, v = cam.project(X, return_valid=True)
        present[:, j] = v & cam.in_image(uv)
        D[:, j] = cam.pixel_rays_world(np.nan_to_num(uv) + rng.normal(0, noise_px, uv.shape))[1]
    outlier = present & (rng.random((P, C)) < outlier_frac)
    for p, j in zip(*np.nonzero(outlier)):
        others = np.flatnonzero(present[p] & ~outlier[p])
        if len(others) and rng.random() < 0.5:
            a = rng.choice(others)
            depth = np.dot(X[p] - O[p, a], D[p, a]) + rng.choice([-1, 1]) * rng.uniform(0.4, 1.5)
            Y = O[p, a] + max(depth, 0.3) * D[p, a]
        else:
            u = rng.normal(size=3)
            Y = X[p] + rng.uniform(0.3, 1.5) * u / np.linalg.norm(u)
        D[p, j] = (Y - O[p, j]) / np.linalg.norm(Y - O[p, j])
    W = np.where(present, rng.uniform(0.5, 1.0, (P, C)), 0.0)
    return O, D, W, X, outlier


# ---- naive per-point reference (plain Python loops, lstsq DLT, cross-product distances) ----------


def _dist(X, o, d):
    return float(np.linalg.norm(np.cross(d / np.linalg.norm(d), X - o)))


def _dlt(O, D, w, views):
    rows, rhs = [], []
    for c in views:
        d = D[c] / np.linalg.norm(D[c])
        A = np.sqrt(w[c]) * (np.eye(3) - np.outer(d, d))
        rows.append(A)
        rhs.append(A @ O[c])
    if len(views) < 2:
        return None
    A, b = np.vstack(rows), np.concatenate(rhs)
    if np.linalg.matrix_rank(A.T @ A, tol=1e-10 * np.abs(A.T @ A).max()) < 3:
        return None
    return np.linalg.lstsq(A, b, rcond=None)[0]


def naive(O, D, W, method, tau, accept, min_views=2, iters=3):
    P, C = W.shape
    pts, inl, err, ok = np.full((P, 3), np.nan), np.zeros((P, C), bool), np.full(P, np.nan), np.zeros(P, bool)
    for p in range(P):
        valid = [
            c
            for c in range(C)
            if np.isfinite(W[p, c]) and W[p, c] > 0 and np.isfinite(D[p, c]).all() and np.linalg.norm(D[p, c]) > 0
        ]
        w = np.nan_to_num(W[p])
        hyps = []
        for i in range(C):
            for j in range(i + 1, C):
                if i not in valid or j not in valid:
                    continue
                di, dj = D[p, i] / np.linalg.norm(D[p, i]), D[p, j] / np.linalg.norm(D[p, j])
                if np.linalg.norm(np.cross(di, dj)) ** 2 <= 1e-10:
                    continue
                s, t = np.linalg.lstsq(np.stack([di, -dj], 1), O[p, j] - O[p, i], rcond=None)[0]
                Xh = (O[p, i] + s * di + O[p, j] + t * dj) / 2
                hyps.append((i, j, Xh, (_dist(Xh, O[p, i], di) + _dist(Xh, O[p, j], dj)) / 2))
        unambiguous = True
        if method == "paper":
            sel = sorted({c for i, j, _, e in hyps if e < tau for c in (i, j)})
            X = _dlt(O[p], D[p], w, sel)
        else:
            scored = []
            for _, _, Xh, _ in hyps:
                sup = [c for c in valid if _dist(Xh, O[p, c], D[p, c]) < tau]
                if len(sup) >= 2:
                    key = len(sup) - np.mean([_dist(Xh, O[p, c], D[p, c]) ** 2 for c in sup]) / tau**2
                    scored.append((key, len(sup), Xh, sup))
            if not scored:
                continue
            top = max(s[0] for s in scored)
            best = next(s for s in scored if s[0] >= top - rt.TIE)  # the first pair of the tied
            unambiguous = not any(n == best[1] and np.linalg.norm(Xh - best[2]) > 2 * tau for _, n, Xh, _ in scored)
            sel = best[3]
            X = _dlt(O[p], D[p], w, sel)
            for _ in range(iters):
                d = {c: _dist(X, O[p, c], D[p, c]) for c in valid}
                S = [c for c in valid if d[c] < tau]
                rw = np.array([w[c] / (1 + (d[c] / (tau / 2)) ** 2) if c in S else 0.0 for c in range(C)])
                Xn = _dlt(O[p], D[p], rw, S)
                if Xn is not None:
                    X, sel = Xn, S
        if X is None:
            continue
        pts[p], inl[p, sel] = X, True
        err[p] = np.mean([_dist(X, O[p, c], D[p, c]) for c in sel])
        ok[p] = len(sel) >= min_views and err[p] < accept and unambiguous
    return pts, inl, err, ok


# ---- tests ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["paper", "consensus"])
@pytest.mark.parametrize("n_cams", [4, 16])
def test_exact_rays_give_exact_points(method, n_cams):
    O, D, W, X, _ = scene(0, n_cams, 300)
    r = triangulate_robust(O, D, W, method=method)
    two = (W > 0).sum(1) >= 2
    assert two.mean() > 0.8
    assert r.ok[two].all() and not r.ok[~two].any()
    np.testing.assert_allclose(r.points[two], X[two], atol=1e-9)
    np.testing.assert_array_equal(r.inliers[two], W[two] > 0)
    assert np.all(r.error_m[two] < 1e-9)
    np.testing.assert_array_equal(r.n_views[two], (W[two] > 0).sum(1))


def test_noisy_rays_error_of_expected_order():
    O, D, W, X, _ = scene(1, 8, 400, noise_px=2.0)
    r = triangulate_robust(O, D, W, method="consensus")
    dlt = triangulate_rays_dlt(O, D, W)
    good = (W > 0).sum(1) >= 3
    e = np.linalg.norm(r.points - X, axis=-1)[good & r.ok]
    e_dlt = np.linalg.norm(dlt - X, axis=-1)[good]
    assert r.ok[good].mean() > 0.97
    # lateral ray noise 2 px * depth / f, averaged over the views
    depth = np.linalg.norm(X[:, None] - O, axis=-1)
    expected = np.median(2.0 * depth[W > 0] / F / np.sqrt((W > 0).sum(1).mean()))
    assert 0.3 * expected < np.median(e) < 3 * expected
    assert np.median(e) < 1.1 * np.median(e_dlt)  # with no outliers, as good as the all-view DLT
    assert np.median(r.error_m[good]) < DEFAULT_ACCEPT_M / 2


def test_outliers_16_cameras_consensus_recovers_paper_rule_rejects():
    O, D, W, X, outlier = scene(2, 16, 300, noise_px=1.0, outlier_frac=0.2)
    assert outlier.sum() > 0.15 * (W > 0).sum()
    cons = triangulate_robust(O, D, W, method="consensus")
    paper = triangulate_robust(O, D, W, method="paper")
    e = np.linalg.norm(cons.points - X, axis=-1)
    dlt_e = np.linalg.norm(triangulate_rays_dlt(O, D, W) - X, axis=-1)
    assert np.median(dlt_e) > 0.05  # the outliers really hurt plain DLT
    assert cons.ok.mean() >= 0.98 and (e[cons.ok] < 0.05).mean() >= 0.98
    assert np.median(e[cons.ok]) < 0.015
    harmful = outlier & (ray_distances(X, O, D) > DEFAULT_TAU_M)  # the ray misses the truth
    assert cons.inliers[harmful].mean() < 0.01  # outlier views flagged as non-inliers
    assert cons.inliers[outlier].mean() < 0.06
    assert cons.inliers[(W > 0) & ~outlier].mean() > 0.98
    # the literal rule: a 2-view check lets outliers into the union; measured 17 % accepted
    assert paper.ok.mean() < 0.3
    assert paper.inliers[outlier].mean() > 0.5
    ep = np.linalg.norm(paper.points - X, axis=-1)
    assert np.median(ep[paper.ok]) < 0.05  # what it does accept is right


def test_outliers_4_cameras():
    O, D, W, X, outlier = scene(3, 4, 600, noise_px=1.0, outlier_frac=0.2)
    harmful = outlier & (ray_distances(X, O, D) > DEFAULT_TAU_M)  # the ray misses the truth
    cons = triangulate_robust(O, D, W, method="consensus")
    paper = triangulate_robust(O, D, W, method="paper")
    e = np.linalg.norm(cons.points - X, axis=-1)
    three = (cons.n_views >= 3) & cons.ok
    # measured: 78 % accepted by consensus, 60 % by the paper rule
    assert cons.ok.mean() > 0.7 and paper.ok.mean() < cons.ok.mean() - 0.1
    assert (e[three] < 0.05).mean() > 0.93  # measured 0.95
    # with <= 1 outlier of 4 and >= 3 inliers, outliers are flagged (measured 2.6 % slip through);
    # 2-view points and points with 2+ outliers of 4 cannot always be told apart (measured 27 %)
    one = outlier.sum(1) <= 1
    assert cons.inliers[harmful & (three & one)[:, None]].mean() < 0.06
    assert cons.inliers[harmful & cons.ok[:, None]].mean() < 0.35


def test_epipolar_outlier_exact():
    """Cam 3 sees a point on cam 0's ray 1 m behind the truth: pair (0, 3) meets exactly."""
    X = np.array([3.0, 2.5, 1.0])
    C = np.array([[0.05, 1.0, 2.4], [5.95, 1.5, 2.3], [3.5, 4.95, 2.2], [0.5, 4.9, 2.4]])
    D = (X - C) / np.linalg.norm(X - C, axis=-1, keepdims=True)
    Y = X + 1.0 * D[0]
    D[3] = (Y - C[3]) / np.linalg.norm(Y - C[3])
    paper = triangulate_robust(C[None], D[None], np.ones((1, 4)), method="paper")
    np.testing.assert_array_equal(paper.inliers[0], [True, True, True, True])
    assert not paper.ok[0] and paper.error_m[0] > DEFAULT_ACCEPT_M
    cons = triangulate_robust(C[None], D[None], np.ones((1, 4)), method="consensus")
    np.testing.assert_array_equal(cons.inliers[0], [True, True, True, False])
    assert cons.ok[0]
    np.testing.assert_allclose(cons.points[0], X, atol=1e-9)
    # drop cam 2: two hypotheses of 2 cameras each, 1 m apart -> ambiguous, not accepted
    amb = triangulate_robust(C[None, [0, 1, 3]], D[None, [0, 1, 3]], np.ones((1, 3)), method="consensus")
    assert not amb.ok[0]


@pytest.mark.parametrize("method", ["paper", "consensus"])
def test_vectorised_equals_naive_loop(method):
    O, D, W, X, _ = scene(4, 6, 60, noise_px=2.0, outlier_frac=0.25)
    W[::7, 1] = np.nan
    D[::5, 2] = np.nan
    pts, inl, err, ok = naive(O, D, W, method, DEFAULT_TAU_M, DEFAULT_ACCEPT_M)
    r = triangulate_robust(O, D, W, method=method)
    np.testing.assert_array_equal(r.inliers, inl)
    np.testing.assert_array_equal(r.ok, ok)
    np.testing.assert_allclose(r.points, pts, atol=1e-8)
    np.testing.assert_allclose(r.error_m, err, atol=1e-8)
    assert ok.mean() > 0.3 and (~ok).any()  # the comparison covers both outcomes


@pytest.mark.parametrize("method", ["paper", "consensus"])
def test_missing_views_equal_dropped_camera(method):
    O, D, W, X, _ = scene(5, 6, 120, noise_px=2.0, outlier_frac=0.2)
    keep = [0, 1, 3, 4, 5]
    ref = triangulate_robust(O[:, keep], D[:, keep], W[:, keep], method=method)
    for kind in ("zero", "nan_weight", "nan_dir"):
        O2, D2, W2 = O.copy(), D.copy(), W.copy()
        if kind == "zero":
            W2[:, 2] = 0
        elif kind == "nan_weight":
            W2[:, 2] = np.nan
        else:
            D2[:, 2] = np.nan
        r = triangulate_robust(O2, D2, W2, method=method)
        assert not r.inliers[:, 2].any()
        np.testing.assert_array_equal(r.inliers[:, keep], ref.inliers)
        np.testing.assert_array_equal(r.ok, ref.ok)
        np.testing.assert_allclose(r.points, ref.points, atol=1e-9)


def test_chunking_torch_and_broadcast_origins(monkeypatch):
    O, D, W, X, _ = scene(6, 5, 200, noise_px=2.0, outlier_frac=0.2)
    ref = triangulate_robust(O, D, W)
    monkeypatch.setattr(rt, "_MAX_CHUNK_ELEMENTS", 500)  # chunks of 10 points
    r = triangulate_robust(O[0], D, W)  # (C, 3) origins broadcast
    np.testing.assert_array_equal(r.ok, ref.ok)
    np.testing.assert_allclose(r.points, ref.points, atol=1e-12, equal_nan=True)
    t = triangulate_robust(torch.from_numpy(O).float(), torch.from_numpy(D).float(), torch.from_numpy(W).float())
    assert isinstance(t.points, torch.Tensor) and t.points.dtype == torch.float32
    both = t.ok.numpy() & ref.ok
    assert both.mean() > 0.95 * ref.ok.mean()
    np.testing.assert_allclose(t.points.numpy()[both], ref.points[both], atol=1e-3)


def test_bad_input_raises():
    O, D, W = np.zeros((5, 3, 3)), np.ones((5, 3, 3)), np.ones((5, 3))
    for args, kw in [
        ((O, D[..., :2], W), {}),
        ((O, D[0], W), {}),
        ((O[:, :2], D, W), {}),
        ((O, D, W[:, :2]), {}),
        ((O, D, -W), {}),
        ((O, D, W), {"method": "ransac"}),
        ((O, D, W), {"tau_m": 0.0}),
        ((O, D, W), {"accept_m": -1.0}),
        ((O, D, W), {"min_views": 1}),
        ((O, D, W), {"refine_iters": -1}),
    ]:
        with pytest.raises(ValueError):
            triangulate_robust(*args, **kw)


def test_tied_hypotheses_go_to_the_first_camera_pair_in_both_paths():
    """Two pairs of exact rays meet at two points 3 m apart: their scores tie up to float noise, which
    once let the vectorised and the naive path pick different pairs on another CPU. The first pair
    wins, in both, whichever way the noise falls (the tie leaves the point ambiguous, not ok)."""
    X, Y = np.array([0.0, 0.0, 1.0]), np.array([3.0, 0.0, 1.0])
    for order in ((0, 1, 2, 3), (2, 3, 0, 1)):
        eyes = np.array([[-3.0, -3, 2.5], [-3, 3, 2.8], [6, -2, 3.0], [6, 3.5, 2.6]])[list(order)]
        targets = np.array([X, X, Y, Y])[list(order)]
        O, D, W = eyes[None], (targets - eyes)[None], np.ones((1, 4))
        for jitter in (0.0, 1e-13, -1e-13):  # noise far below TIE must not move the choice
            Dj = D + jitter * np.array([[[1.0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]])
            r = triangulate_robust(O, Dj, W, method="consensus")
            _, inl, _, ok = naive(O, Dj, W, "consensus", DEFAULT_TAU_M, DEFAULT_ACCEPT_M)
            np.testing.assert_array_equal(r.inliers, inl)
            np.testing.assert_array_equal(r.inliers[0], [True, True, False, False])  # the pair (0, 1)
            assert not r.ok[0] and not ok[0]


def _skeletons(rng, Q):
    """``(Q, 7, 3)`` symmetric stick people in the room: a midline point (index 0) and three
    left/right pairs 0.3-0.4 m apart, each frame at its own place and heading."""
    base = np.array([[0, 0.1, 1.6], [0.18, 0, 1.45], [-0.18, 0, 1.45], [0.15, 0, 0.95], [-0.15, 0, 0.95]])
    arms = np.array([[0.2, 0.3, 1.1], [-0.2, 0.3, 1.1]])
    pts = np.concatenate([base, arms])  # nose, shoulders, hips, wrists (left has +x)
    out = np.empty((Q, 7, 3))
    for q in range(Q):
        a = rng.uniform(0, 2 * np.pi)
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        out[q] = pts @ R.T + [*rng.uniform([1.5, 1.5], ROOM[:2] - 1.5), 0]
    return out


MIRROR7 = [0, 2, 1, 4, 3, 6, 5]


@pytest.mark.parametrize(
    "n_cams, noise_px, outlier_frac, search",
    [
        (5, 0.0, 0.0, "exhaustive"),
        (5, 1.0, 0.1, "exhaustive"),
        (5, 1.0, 0.1, "descent"),
        (12, 1.0, 0.1, "descent"),
        (16, 1.0, 0.1, "descent"),
    ],
)
def test_mirrored_views_finds_the_views_that_swapped_sides(monkeypatch, n_cams, noise_px, outlier_frac, search):
    """Known geometry: wall cameras; in each frame a random set of views has every left and
    right keypoint's ray trade places (view 0 among them, sometimes). The answer is that set up to
    a mirror of all views, which is the same skeleton with its labels swapped: relative to view 0.
    Past EXHAUSTIVE_MAX_VIEWS (16 cameras: 32768 assignments) the search descends instead; forced
    to descend on 5 cameras, it finds what the exhaustive search finds."""
    if search == "descent":
        monkeypatch.setattr(rt, "EXHAUSTIVE_MAX_VIEWS", 0)
    assert (n_cams <= rt.EXHAUSTIVE_MAX_VIEWS) == (search == "exhaustive")
    rng = np.random.default_rng(7)
    Q, C = 40, n_cams
    cams = wall_rig(rng, C)
    X = _skeletons(rng, Q)
    O = np.broadcast_to(np.stack([c.center for c in cams]), (Q, 7, C, 3)).copy()
    D = np.stack(
        [c.pixel_rays_world(c.project(X.reshape(-1, 3)) + rng.normal(0, noise_px, (Q * 7, 2)))[1] for c in cams], 1
    )
    D = D.reshape(Q, 7, C, 3)
    W = np.ones((Q, 7, C))
    bad = rng.random((Q, 7, C)) < outlier_frac  # wrong detections: a ray 0.5 m off the point
    for q, j, c in zip(*np.nonzero(bad)):
        D[q, j, c] = X[q, j] + rng.choice([-0.5, 0.5], 3) - O[q, j, c]
    flips = rng.random((Q, C)) < 0.4
    for q, c in zip(*np.nonzero(flips)):
        D[q, :, c] = D[q, MIRROR7, c]
    W[-1] = 0.0  # a frame without any detection stays as detected
    got = rt.mirrored_views(O, D, W, MIRROR7)
    want = flips ^ flips[:, :1]
    assert got.shape == (Q, C) and got.dtype == bool
    np.testing.assert_array_equal(got[:-1], want[:-1])
    assert not got[-1].any()


def test_mirrored_views_rejects_a_mirror_that_is_not_a_swap():
    O = D = np.zeros((1, 3, 2, 3))
    with pytest.raises(ValueError, match="own inverse"):
        rt.mirrored_views(O, D, np.ones((1, 3, 2)), [1, 2, 0])
    with pytest.raises(ValueError, match=r"\(Q, K, C, 3\)"):
        rt.mirrored_views(O, D[..., :2], np.ones((1, 3, 2)), [0, 2, 1])
