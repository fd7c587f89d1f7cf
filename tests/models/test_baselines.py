"""The baselines: they learn, they speak REACH-Net's output contract, their geometry matches the
project's references (the crop frame of ``virtual.aim``, the regressor's mirroring)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from fake_tokens import take_rows, write_tokens

from reach.geometry.rotations import matrix_to_6d, sixd_to_matrix
from reach.geometry.virtual import aim
from reach.models.baselines import BASELINES
from reach.models.baselines.common import PARAMS, crop_rotation, n_params, unmirror, view_outputs
from reach.models.baselines.hamer import Hamer, HamerConfig
from reach.models.registry import load_model
from reach.params import Params
from reach.perception.hand_regressor import HandRegressor, HandRegressorConfig, mirror_targets
from reach.tokens.dataset import collate, dense_take, take_batch
from reach.training import MODEL_FILE, stage_settings, train

TAKES = {"a": ("train", "room_a"), "b": ("train", "room_b"), "v": ("val", "room_a")}


def tiny_config(name: str):
    cls = BASELINES[name][0]
    if name in ("hamer", "wilor"):
        return cls(crop_px=16, patch=4, dim=32, depth=2, heads=2, head_layers=1, refine_dim=32)
    if name.startswith("arcticnet"):
        return cls(crop_px=16, widths=(4, 8, 8, 16), hidden=32, lstm_hidden=16)
    return cls(hidden=16, layers=2)


@pytest.fixture(scope="module")
def tokens(tmp_path_factory):
    return write_tokens(tmp_path_factory.mktemp("tokens"), TAKES, n_frames=16)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_each_baseline_trains_and_its_loss_falls(name, tokens, tmp_path):
    s = replace(
        stage_settings(Params(), 2),
        steps=40,
        sequences=4,
        frames=3,
        cameras=1,
        lr=3e-3,
        threads=1,
        val_every=40,
        ckpt_every=40,
        log_every=1,
    )
    summary = train(tokens, tmp_path / name, tmp_path / "curves", tiny_config(name), s, model_name=name, progress=False)
    lines = (tmp_path / "curves" / "plots" / "metrics" / "loss_total.tsv").read_text().splitlines()[1:]
    loss = [float(x.split("\t")[1]) for x in lines]
    assert np.mean(loss[-5:]) < 0.8 * np.mean(loss[:5]), (name, loss[:5], loss[-5:])
    model, got, meta = load_model(tmp_path / name / MODEL_FILE)
    assert got == name and summary["model"] == name and meta["settings"]["cameras"] == 1
    assert "val_pa_mpjpe_mm" in summary  # validated through the same predict path as REACH-Net


def test_crop_rotation_is_the_virtual_cameras():
    rng = np.random.default_rng(0)
    rays = rng.normal(size=(20, 3))
    rays[:, 2] = np.abs(rays[:, 2]) + 0.5
    R = crop_rotation(torch.as_tensor(rays)).numpy()
    for r, Rr in zip(rays, R):
        np.testing.assert_allclose(Rr, aim(r, 30.0, 16).R, atol=1e-12)


def test_unmirror_matches_the_regressors_mirroring():
    rng = np.random.default_rng(1)
    nb = 10
    p = torch.as_tensor(rng.normal(size=(1, 3, 2, n_params(nb))))
    p[..., :6] = matrix_to_6d(sixd_to_matrix(p[..., :6]))  # an orthonormal 6D
    out = unmirror(p, nb)

    O = sixd_to_matrix(p[0, :, 0, :6]).numpy()
    ref = mirror_targets(np.ones(3, bool), global_orient=O, hand_pose=p[0, :, 0, 6:PARAMS].numpy())
    np.testing.assert_allclose(sixd_to_matrix(out[0, :, 0, :6]).numpy(), ref["global_orient"], atol=1e-12)
    np.testing.assert_allclose(out[0, :, 0, 6:PARAMS].numpy(), ref["hand_pose"], atol=1e-12)
    assert torch.equal(out[:, :, 1], p[:, :, 1])  # right hands untouched
    assert torch.allclose(unmirror(out, nb), p, atol=1e-12)  # an involution


def test_view_outputs_place_the_hand_on_the_crop_axis():
    t = dense_take(take_rows("t", n_frames=4, all_views_ok=True), "t")
    b = take_batch(t, np.arange(4), np.array([1]))
    nb = 10
    p = torch.zeros(1, 4, 2, n_params(nb), dtype=torch.float64)
    p[..., :6] = torch.tensor([1.0, 0, 0, 0, 1, 0])
    b = {k: (v.double() if v.is_floating_point() else v) for k, v in b.items()}
    out = view_outputs(p, b, torch.zeros(2, 45, dtype=torch.float64), torch.zeros(2, nb, dtype=torch.float64))
    R = b["cam_R"][0, :, 0]
    ray_cam = torch.einsum("tij,thj->thi", R, b["ray"][0, :, 0])
    T = out["T_view"][0, :, 0]
    cos = (T * ray_cam).sum(-1) / T.norm(dim=-1) / ray_cam.norm(dim=-1)
    assert torch.allclose(cos, torch.ones_like(cos))  # b = 0: the wrist is on the crop's axis
    expect = 0.85 / b["crop_angle"][0, :, 0]
    assert torch.allclose(T.norm(dim=-1), expect[:, None].expand(-1, 2))  # a = 0: at d0
    # identity in the crop frame → the crop's rotation; world = camera Rᵀ
    assert torch.allclose(out["O_cam"][0, :, 0], crop_rotation(ray_cam).transpose(-1, -2))
    assert torch.allclose(out["O_world"][0], R.transpose(-1, -2)[:, None] @ out["O_cam"][0, :, 0])
    # a view without a person (zero rays) still gives rotations: the crop is the optical axis
    b["view_ok"][:] = False
    b["ray"][:] = 0.0
    O = view_outputs(p, b, torch.zeros(2, 45, dtype=torch.float64), torch.zeros(2, nb, dtype=torch.float64))["O_world"]
    assert torch.allclose(O @ O.transpose(-1, -2), torch.eye(3, dtype=torch.float64).expand_as(O), atol=1e-6)


def test_single_view_models_refuse_several_views():
    t = dense_take(take_rows("t", n_frames=4), "t")
    b = collate([take_batch(t, np.arange(3), np.array([0, 1]))])
    model = BASELINES["arcticnet_sf"][1](tiny_config("arcticnet_sf"))
    with pytest.raises(ValueError, match="single-view"):
        model(b)


def test_hamer_starts_from_the_hand_regressors_vit():
    rcfg = HandRegressorConfig(input_size=16, patch=4, dim=32, depth=2, heads=2, feature_dim=16)
    reg = HandRegressor(rcfg)
    cfg = HamerConfig(crop_px=16, patch=4, dim=32, depth=2, heads=2, mlp_ratio=rcfg.mlp_ratio)
    model = Hamer(cfg)
    assert model.load_pretrained(regressor=reg) == ["backbone"]
    for k, v in model.backbone.state_dict().items():
        assert torch.equal(v, reg.state_dict()[k]), k
    with pytest.raises(ValueError, match="does not match"):
        Hamer(replace(cfg, dim=16, heads=2)).load_pretrained(regressor=reg)


@pytest.mark.parametrize("name", ["hamer", "wilor"])
def test_hamer_and_wilor_start_from_a_cnn_hand_regressor(name):
    """With the CNN hand regressor, HaMeR and WiLoR take its encoder (the decoder attends to its
    stride-16 cells, WiLoR's refinement samples its stride-8 and -16 maps), and a ViT baseline
    refuses it by name."""
    rcfg = HandRegressorConfig(input_size=32, feature_dim=16, backbone="cnn", cnn_widths=(4, 8, 12, 16))
    reg = HandRegressor(rcfg)
    cfg = HamerConfig(crop_px=32, patch=4, dim=16, depth=1, heads=2, backbone="cnn", cnn_widths=(4, 8, 12, 16))
    model = BASELINES[name][1](cfg)
    assert model.load_pretrained(regressor=reg) == ["backbone"]
    for k, v in model.backbone.encoder.state_dict().items():
        assert torch.equal(v, reg.encoder.state_dict()[k]), k
    t = dense_take(take_rows("t", n_frames=3), "t")
    b = collate([take_batch(t, np.arange(3), np.array([0]))])
    out, _ = model(b)
    assert torch.isfinite(out["hand_pose"]).all() and out["hand_pose"].shape[:3] == (1, 3, 2)
    with pytest.raises(ValueError, match=r"\(cnn\) does not match the baseline's \(vit"):
        BASELINES[name][1](replace(cfg, backbone="vit")).load_pretrained(regressor=reg)
