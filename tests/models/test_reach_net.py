"""REACH-Net: shapes, world-rotation invariance, MVU, autoregression, the paper config."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from fake_tokens import take_rows
from scipy.spatial.transform import Rotation

from reach.body.hand_model import HandModel
from reach.models.losses import reach_losses
from reach.models.reach_net import ReachNet, ReachNetConfig, multiview_unification
from reach.tokens.dataset import dense_take, take_batch

SMALL = ReachNetConfig(body_dim=16, hand_dim=8, pose_dim=16, pose_layers=1, pose_heads=2, dim=32, layers=2, heads=4)


def _randomise(model: ReachNet, seed: int = 0) -> ReachNet:
    """Non-zero heads (they start at zero), so that tests see every input's influence."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=g))
    return model.eval()


@pytest.fixture(scope="module")
def take():
    return dense_take(take_rows("t0", n_frames=8, n_cams=4), "t0")


def _batch(take, T, N, start=0):
    return take_batch(take, np.arange(start, start + T), np.arange(N))


@pytest.mark.parametrize("N", [1, 2, 3, 4])
@pytest.mark.parametrize("T", [1, 2, 8])
def test_output_shapes(take, N, T):
    torch.manual_seed(0)
    model = _randomise(ReachNet(SMALL))
    out, q = model(_batch(take, T, N))
    assert out["O_view"].shape == (1, T, N, 2, 3, 3) and out["O_cam"].shape == (1, T, N, 2, 3, 3)
    assert out["T_view"].shape == (1, T, N, 2, 3) and out["conf_logit"].shape == (1, T, N, 2)
    assert out["O_ref"].shape == (1, T, 2, 3, 3) and out["O_world"].shape == (1, T, 2, 3, 3)
    assert out["hand_pose"].shape == (1, T, 2, 45) and out["betas"].shape == (1, T, 2, 10)
    assert q.shape == (1, N + 1, SMALL.dim)
    for v in out.values():
        assert torch.isfinite(v).all()
    R = out["O_world"]
    assert torch.allclose(R @ R.transpose(-1, -2), torch.eye(3).expand_as(R), atol=1e-5)


def test_invariant_to_a_global_rotation_of_the_world(take):
    """Rotate all cameras and rays by Q: every camera-frame output is unchanged and the world
    orientation turns by Q (paper: only relative camera rotations matter)."""
    torch.manual_seed(1)
    model = _randomise(ReachNet(SMALL), 1)
    b = _batch(take, 4, 3)
    Q = torch.as_tensor(Rotation.from_rotvec([0.7, -1.2, 2.0]).as_matrix(), dtype=torch.float32)
    rb = dict(b)
    rb["cam_R"] = b["cam_R"] @ Q.T
    rb["ray"] = b["ray"] @ Q.T
    with torch.no_grad():
        o1, _ = model(b)
        o2, _ = model(rb)
    for k in ("O_view", "O_cam", "T_view", "conf_logit", "O_ref", "hand_pose", "betas"):
        assert torch.allclose(o1[k], o2[k], atol=2e-4), k
    assert torch.allclose(Q @ o1["O_world"], o2["O_world"], atol=2e-4)


def test_mvu_with_one_confident_view_returns_its_orientation():
    g = torch.Generator().manual_seed(3)
    O = torch.as_tensor(Rotation.random(1 * 3 * 2, random_state=3).as_matrix(), dtype=torch.float32).reshape(
        1, 3, 2, 3, 3
    )
    R_rel = torch.as_tensor(Rotation.random(3, random_state=4).as_matrix(), dtype=torch.float32)[None]
    logit = torch.full((1, 3, 2), -30.0)
    logit[0, 1] = 30.0
    ok = torch.ones(1, 3, dtype=torch.bool)
    out = multiview_unification(O, R_rel, logit, ok)
    expect = R_rel[0, 1].T @ O[0, 1]
    assert torch.allclose(out[0], expect, atol=1e-4)
    # a confident view that sees no person is ignored; equal weights give the plain 6D mean
    ok[0, 1] = False
    logit[:] = torch.randn(1, 3, 2, generator=g)
    out = multiview_unification(O, R_rel, logit, ok)
    w = torch.sigmoid(logit[0, [0, 2]])
    ref = R_rel[0, [0, 2]].transpose(-1, -2)[:, None] @ O[0, [0, 2]]
    g6 = torch.cat([ref[..., :, 0], ref[..., :, 1]], -1)
    mean = (g6 * w[..., None]).sum(0) / w.sum(0)[:, None]
    b1 = mean[:, :3] / mean[:, :3].norm(dim=-1, keepdim=True)
    assert torch.allclose(out[0][..., :, 0], b1, atol=1e-4)


def test_autoregression_matches_stepwise_and_carries_state(take):
    torch.manual_seed(2)
    model = _randomise(ReachNet(SMALL), 2)
    b = _batch(take, 6, 3)
    with torch.no_grad():
        full, q_full = model(b)
        # frame by frame through step(), feeding each frame's decoder outputs to the next
        q, outs = None, []
        for t in range(6):
            o, q = model.step({k: v[:, t] for k, v in b.items()}, q, first=(t == 0))
            outs.append(o)
        # two windows, the second continuing from the first one's queries
        first, q3 = model({k: v[:, :3] for k, v in b.items()})
        second, q6 = model({k: v[:, 3:] for k, v in b.items()}, q3)
    for k in full:
        step = torch.stack([o[k] for o in outs], 1)
        assert torch.allclose(full[k], step, atol=1e-5), k
        assert torch.allclose(full[k], torch.cat([first[k], second[k]], 1), atol=1e-5), k
    assert torch.allclose(q_full, q6, atol=1e-5)


def test_autoregression_is_what_links_frames(take):
    """Without autoregression each frame's output depends on that frame only; with it, earlier
    frames change later outputs."""
    torch.manual_seed(4)
    b = _batch(take, 4, 2)
    alt = {k: v.clone() for k, v in b.items()}
    alt["hand_feat"][:, 0] += 1.0  # change frame 0 only
    for ar in (False, True):
        model = _randomise(ReachNet(replace(SMALL, autoregressive=ar)), 4)
        with torch.no_grad():
            o1, _ = model(b)
            o2, _ = model(alt)
        later = (o1["hand_pose"][:, 1:] - o2["hand_pose"][:, 1:]).abs().max()
        assert (later > 1e-4) == ar
        assert (o1["hand_pose"][:, 0] - o2["hand_pose"][:, 0]).abs().max() > 1e-4


def test_views_without_a_person_do_not_steer_the_others(take):
    torch.manual_seed(5)
    model = _randomise(ReachNet(SMALL), 5)
    b = _batch(take, 3, 3)
    b["view_ok"][:] = True
    b["view_ok"][:, :, 2] = False
    alt = {k: v.clone() for k, v in b.items()}
    alt["body_roi"][:, :, 2] += 3.0
    alt["hand_feat"][:, :, 2] -= 3.0
    with torch.no_grad():
        o1, _ = model(b)
        o2, _ = model(alt)
    assert torch.allclose(o1["O_ref"], o2["O_ref"], atol=1e-4)
    assert torch.allclose(o1["hand_pose"], o2["hand_pose"], atol=1e-5)


def test_ablation_configs_run(take):
    b = _batch(take, 3, 2)
    for cfg in (replace(SMALL, use_body=False), replace(SMALL, ray_after_first=False)):
        out, _ = ReachNet(cfg)(b)
        assert torch.isfinite(out["O_ref"]).all()
    # no body features: the body inputs are not read at all
    model = _randomise(ReachNet(replace(SMALL, use_body=False)), 6)
    alt = dict(b)
    alt["body_roi"] = b["body_roi"] + 5
    with torch.no_grad():
        assert torch.equal(model(b)[0]["hand_pose"], model(alt)[0]["hand_pose"])


def test_paper_config_runs_one_training_step():
    cfg = ReachNetConfig.paper()
    assert (cfg.dim, cfg.layers, cfg.heads, cfg.pose_dim, cfg.pose_layers, cfg.pose_heads) == (1024, 6, 4, 256, 6, 8)
    assert cfg.pose_dim + 2 * cfg.hand_dim == 2304  # paper: e_n^t = 256 + 1024 + 1024
    take = dense_take(take_rows("p", n_frames=2, n_cams=2, body_dim=cfg.body_dim, hand_dim=cfg.hand_dim), "p")
    b = take_batch(take, np.arange(2), np.arange(2))
    torch.manual_seed(0)
    model = ReachNet(cfg)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-5, weight_decay=1e-4)
    terms = reach_losses(model(b)[0], b, HandModel().layers())
    opt.zero_grad()
    terms["total"].backward()
    opt.step()
    assert torch.isfinite(terms["total"])
    assert all(p.grad is not None for p in model.parameters() if p.requires_grad)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="divisible"):
        ReachNetConfig(dim=30, heads=4)
    with pytest.raises(ValueError, match="positive integer"):
        ReachNetConfig(layers=0)


def _naive_world_wrist(X: np.ndarray, centre: np.ndarray, w: np.ndarray, eps: float) -> np.ndarray:
    """The world wrist of one hand and frame as the stacked least-squares problem: for each view
    ``n`` the rows ``√w_n (I − d_n d_nᵀ)(p − c_n) = 0`` and ``√(w_n ε) (p − X_n) = 0``."""
    rows, rhs = [], []
    for x, c, wn in zip(X, centre, w):
        d = (x - c) / np.linalg.norm(x - c)
        P = np.eye(3) - np.outer(d, d)
        rows += [np.sqrt(wn) * P, np.sqrt(wn * eps) * np.eye(3)]
        rhs += [np.sqrt(wn) * P @ c, np.sqrt(wn * eps) * x]
    return np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]


def test_world_wrists_solve_the_rays_with_a_weak_depth_pull():
    """Against the stacked least-squares problem solved per frame and hand; right directions with
    depths 20–30 % wrong land within 2 cm of the wrist from three views; one view gives its own
    estimate; near-parallel rays give a point between the views' estimates, not metres away; no
    view gives NaN."""
    from reach.models.reach_net import DEPTH_PULL, world_wrists

    t = dense_take(take_rows("w", n_frames=5, n_cams=3, all_views_ok=True), "w")
    b = take_batch(t, np.arange(5), np.arange(3))
    wrist = b["label_joints"][..., 0, :]
    T = torch.einsum("btnij,bthj->btnhi", b["cam_R"], wrist) + b["cam_t"][:, :, :, None]
    depth = torch.tensor([1.3, 0.8, 1.2])[None, None, :, None, None]
    g = torch.Generator().manual_seed(0)
    out = {"T_view": T * depth + 0.05 * torch.randn(T.shape, generator=g), "conf_logit": torch.randn(1, 5, 3, 2)}
    got = world_wrists(out, b)
    R, tc = b["cam_R"][0].double().numpy(), b["cam_t"][0].double().numpy()
    X = np.einsum("fnji,fnhj->fnhi", R, out["T_view"][0].double().numpy() - tc[:, :, None])
    centre = -np.einsum("fnji,fnj->fni", R, tc)
    w = torch.sigmoid(out["conf_logit"][0]).double().numpy() + 1e-3
    for f in range(5):
        for h in range(2):
            ref = _naive_world_wrist(X[f, :, h], centre[f], w[f, :, h], DEPTH_PULL)
            np.testing.assert_allclose(got[0, f, h].numpy(), ref, atol=1e-4)
    out["T_view"] = T * depth
    assert (world_wrists(out, b) - wrist).norm(dim=-1).max() < 0.02
    # one view: its own estimate, wrong depth and all
    b["view_ok"][:, :, 1:] = False
    c0 = torch.as_tensor(centre[:, 0], dtype=torch.float32)[None, :, None]
    assert torch.allclose(world_wrists(out, b), c0 + 1.3 * (wrist - c0), atol=1e-4)
    # two views along (almost) the same ray: between their estimates
    b["view_ok"][:, :, 1] = True
    b["cam_R"][:, :, 1], b["cam_t"][:, :, 1] = b["cam_R"][:, :, 0], b["cam_t"][:, :, 0] + 1e-4
    T1 = torch.einsum("btij,bthj->bthi", b["cam_R"][:, :, 1], wrist) + b["cam_t"][:, :, 1, None]
    out["T_view"][:, :, 1] = 0.8 * T1
    dist = ((world_wrists(out, b) - c0).norm(dim=-1) / (wrist - c0).norm(dim=-1))[0]
    assert ((dist > 0.79) & (dist < 1.31)).all(), dist
    b["view_ok"][:, 2] = False
    assert torch.isnan(world_wrists(out, b)[0, 2]).all() and torch.isfinite(world_wrists(out, b)[0, 1]).all()
