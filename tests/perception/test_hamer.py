"""HaMeR (reach.perception.hamer) against the official release's layout and an independent ViT.

The official names and shapes are listed here from HaMeR's code (``hamer/models/backbones/vit.py``,
``heads/mano_head.py``, ``components/pose_transformer.py``), not from our module; a checkpoint is
written the way Lightning writes HaMeR's (``state_dict`` with ``backbone.``, ``mano_head.``,
``discriminator.``, ``mano.`` and ``initialized``, plus a yacs config in ``hyper_parameters``).
"""

from __future__ import annotations

import os
import sys
import types
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from body.mano_fixture import make_mano_arrays, write_mano_pkl

from reach.body.mano import UnsafePickleError
from reach.io.errors import FileFieldError
from reach.perception import backends
from reach.perception import hand_regressor as hr
from reach.perception.hamer import BOX_SCALE, HAMER_FILES, HaMeR, HaMeRConfig, load_hamer, read_checkpoint

TINY = HaMeRConfig(embed_dim=32, depth=2, mlp_dim=64, dim=16, head_depth=2, head_heads=2, dim_head=8, head_mlp_dim=24)


def official_keys(embed_dim: int, depth: int, mlp: int, dim: int, head_depth: int, inner: int, head_mlp: int) -> dict:
    """``backbone.*`` / ``mano_head.*`` of the official ``HAMER`` at these sizes (16 joints, 6D,
    a 256×192 input in 16-px patches with padding 2: 16×12 tokens + the class-token slot)."""
    D = embed_dim
    keys = {
        "backbone.pos_embed": (1, 1 + 16 * 12, D),
        "backbone.patch_embed.proj.weight": (D, 3, 16, 16),
        "backbone.patch_embed.proj.bias": (D,),
        "backbone.last_norm.weight": (D,),
        "backbone.last_norm.bias": (D,),
    }
    for i in range(depth):
        b = f"backbone.blocks.{i}."
        for n in ("norm1", "norm2"):
            keys |= {b + n + ".weight": (D,), b + n + ".bias": (D,)}
        keys |= {b + "attn.qkv.weight": (3 * D, D), b + "attn.qkv.bias": (3 * D,)}
        keys |= {b + "attn.proj.weight": (D, D), b + "attn.proj.bias": (D,)}
        keys |= {b + "mlp.fc1.weight": (mlp, D), b + "mlp.fc1.bias": (mlp,)}
        keys |= {b + "mlp.fc2.weight": (D, mlp), b + "mlp.fc2.bias": (D,)}
    t = "mano_head.transformer."
    keys |= {
        t + "to_token_embedding.weight": (dim, 1),
        t + "to_token_embedding.bias": (dim,),
        t + "pos_embedding": (1, 1, dim),
    }
    for i in range(head_depth):
        L = f"{t}transformer.layers.{i}."
        for j in range(3):  # PreNorm(self-attention), PreNorm(cross-attention), PreNorm(feed-forward)
            keys |= {f"{L}{j}.norm.weight": (dim,), f"{L}{j}.norm.bias": (dim,)}
        keys |= {L + "0.fn.to_qkv.weight": (3 * inner, dim), L + "0.fn.to_out.0.weight": (dim, inner)}
        keys |= {L + "0.fn.to_out.0.bias": (dim,), L + "1.fn.to_kv.weight": (2 * inner, D)}
        keys |= {L + "1.fn.to_q.weight": (inner, dim), L + "1.fn.to_out.0.weight": (dim, inner)}
        keys |= {L + "1.fn.to_out.0.bias": (dim,)}
        keys |= {L + "2.fn.net.0.weight": (head_mlp, dim), L + "2.fn.net.0.bias": (head_mlp,)}
        keys |= {L + "2.fn.net.3.weight": (dim, head_mlp), L + "2.fn.net.3.bias": (dim,)}
    for name, n in (("decpose", 96), ("decshape", 10), ("deccam", 3)):
        keys |= {f"mano_head.{name}.weight": (n, dim), f"mano_head.{name}.bias": (n,)}
    keys |= {"mano_head.init_hand_pose": (1, 96), "mano_head.init_betas": (1, 10), "mano_head.init_cam": (1, 3)}
    return keys


def _shapes(module: torch.nn.Module) -> dict:
    return {k: tuple(v.shape) for k, v in module.state_dict().items()}


def test_state_dict_follows_the_official_names_and_shapes():
    assert _shapes(HaMeR(TINY)) == official_keys(32, 2, 64, 16, 2, 16, 24)
    with torch.device("meta"):  # the released sizes, without allocating them
        full = HaMeR(HaMeRConfig())
    assert _shapes(full) == official_keys(1280, 32, 5120, 1024, 6, 512, 1024)
    vit_h = sum(p.numel() for p in full.backbone.parameters())
    assert 625e6 < vit_h < 640e6  # ViT-H/16: ~631 M parameters (FACTS.md)


class CfgNode(dict):
    """Stands for yacs' CfgNode in the checkpoint's hyper-parameters (a dict subclass with attributes)."""


CfgNode.__module__ = "yacs.config"


def _official_checkpoint(model: HaMeR, path: Path, mean: dict, extra_state: dict | None = None) -> dict:
    """Write random weights of ``model``'s shapes as Lightning writes HaMeR's ``hamer.ckpt`` (its
    ``init_*`` buffers are ``mean``, as the release's equal its npz); returns the state dict."""
    g = torch.Generator().manual_seed(3)
    state = OrderedDict((k, torch.randn(v.shape, generator=g) * 0.05) for k, v in model.state_dict().items())
    for name, key in (("init_hand_pose", "pose"), ("init_betas", "shape"), ("init_cam", "cam")):
        state[f"mano_head.{name}"] = torch.tensor(mean[key], dtype=torch.float32)[None]
    state |= {
        "discriminator.D_conv1.weight": torch.zeros(32, 9, 1, 1),
        "discriminator.betas_fc1.weight": torch.zeros(10, 10),
        "mano.shapedirs": torch.zeros(778, 3, 10),
        "mano.joint_map": torch.arange(21),
        "initialized": torch.tensor(True),
    }
    state |= extra_state or {}
    cfg = CfgNode(MODEL=CfgNode(IMAGE_SIZE=256))
    cfg.__dict__["__deprecated_keys__"] = set()
    ckpt = {
        "epoch": 9,
        "global_step": 1_000_000,
        "pytorch-lightning_version": "2.0.0",
        "state_dict": state,
        "hyper_parameters": {"cfg": cfg},
        "callbacks": {"ModelCheckpoint{'monitor': None}": {"best_model_score": None}},
    }
    yacs, config = types.ModuleType("yacs"), types.ModuleType("yacs.config")
    config.CfgNode, yacs.config = CfgNode, config  # type: ignore[attr-defined]
    sys.modules |= {"yacs": yacs, "yacs.config": config}  # pickle finds the class by name
    try:
        torch.save(ckpt, path)
    finally:
        del sys.modules["yacs"], sys.modules["yacs.config"]
    return dict(state)


def _release(tmp_path: Path, cfg: HaMeRConfig = TINY, **ckpt_kw) -> tuple[Path, dict, dict, dict]:
    """A HaMeR release directory at ``cfg``: (dir, state, mean params, MANO arrays)."""
    d = tmp_path / "hamer"
    d.mkdir()
    rng = np.random.default_rng(5)
    mean = {"pose": rng.normal(size=96), "shape": rng.normal(scale=0.5, size=10), "cam": np.array([0.9, 0.01, 0.2])}
    np.savez(d / "mano_mean_params.npz", **mean)
    state = _official_checkpoint(HaMeR(cfg), d / "hamer.ckpt", mean, **ckpt_kw)
    model_config = {
        "MODEL": {
            "IMAGE_SIZE": 256,
            "IMAGE_MEAN": [0.485, 0.456, 0.406],
            "IMAGE_STD": [0.229, 0.224, 0.225],
            "BACKBONE": {"TYPE": "vit"},
            "MANO_HEAD": {
                "TYPE": "transformer_decoder",
                "IN_CHANNELS": 2048,
                "TRANSFORMER_DECODER": {
                    "depth": cfg.head_depth,
                    "heads": cfg.head_heads,
                    "mlp_dim": cfg.head_mlp_dim,
                    "dim_head": cfg.dim_head,
                    "dim": cfg.dim,
                    "dropout": 0.0,
                    "emb_dropout": 0.0,
                    "norm": "layer",
                    "context_dim": cfg.embed_dim,
                },
            },
        },
        "MANO": {"NUM_HAND_JOINTS": 15, "GENDER": "neutral"},
        "EXTRA": {"FOCAL_LENGTH": 5000},
    }
    (d / "model_config.yaml").write_text(yaml.safe_dump(model_config))
    mano = make_mano_arrays(np.random.default_rng(7))
    write_mano_pkl(d / "MANO_RIGHT.pkl", mano)
    write_mano_pkl(d / "MANO_LEFT.pkl", make_mano_arrays(np.random.default_rng(8)))  # the labels' left hands
    return d, state, mean, mano


def test_an_official_checkpoint_loads_with_no_missing_or_unexpected_keys(tmp_path):
    d, state, _, _ = _release(tmp_path)
    model = load_hamer(d)
    got = model.state_dict()
    kept = {k: v for k, v in state.items() if k.startswith(("backbone.", "mano_head."))}
    assert got.keys() == kept.keys()
    assert all(torch.equal(got[k], kept[k]) for k in kept)
    assert model.cfg == TINY and not model.training


def test_with_zero_decoders_the_outputs_are_the_mean_parameters(tmp_path):
    """The head adds its decoded update to mano_mean_params.npz; the 6D is Zhou's (two columns,
    Gram–Schmidt); the camera is moved from MANO's origin to its wrist, J₀(β) of MANO_RIGHT."""
    d, _, mean, mano = _release(tmp_path)
    model = load_hamer(d)
    for layer in (model.mano_head.decpose, model.mano_head.decshape, model.mano_head.deccam):
        torch.nn.init.zeros_(layer.weight)
        torch.nn.init.zeros_(layer.bias)
    with torch.no_grad():
        out = model(torch.randn(2, 3, 256, 256))
    a1, a2 = mean["pose"][:3], mean["pose"][3:6]  # the global orientation's 6D: first, second column
    b1 = a1 / np.linalg.norm(a1)
    b2 = a2 - b1 @ a2 * b1
    b2 /= np.linalg.norm(b2)
    R0 = np.stack([b1, b2, np.cross(b1, b2)], axis=1)
    np.testing.assert_allclose(out["global_orient"][0].numpy(), R0, atol=1e-5)
    np.testing.assert_allclose(out["betas"][1].numpy(), mean["shape"], atol=1e-6)
    wrist = mano["J_regressor"][0] @ (mano["v_template"] + mano["shapedirs"] @ mean["shape"])
    np.testing.assert_allclose(out["cam"][0].numpy(), mean["cam"] + [0.0, wrist[0], wrist[1]], atol=1e-5)
    assert out["hand_pose"].shape == (2, 45) and out["features"].shape == (2, 32)
    assert out["feature_map"].shape == (2, 32, 16, 12)


def test_outputs_are_deterministic_and_left_crops_are_mirrored(tmp_path):
    d, _, _, _ = _release(tmp_path)
    model = load_hamer(d)
    crops = np.random.default_rng(0).integers(0, 256, (3, 256, 256, 3), dtype=np.uint8)
    right = hr.predict(model, crops, np.zeros(3, bool))
    again = hr.predict(model, crops, np.zeros(3, bool))
    assert all(np.array_equal(right[k], again[k]) for k in right)
    left = hr.predict(model, crops[:, :, ::-1], np.ones(3, bool))  # the same hands, flipped: left ones
    M = np.diag([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(left["global_orient"], M @ right["global_orient"] @ M, atol=1e-5)
    np.testing.assert_allclose(left["cam"], right["cam"] * [1, -1, 1], atol=1e-6)
    np.testing.assert_allclose(left["features"], right["features"], atol=1e-6)


def test_preprocess_is_rgb_imagenet_and_the_backbone_sees_the_centre_192_columns():
    model = HaMeR(TINY).eval()
    crops = np.zeros((1, 256, 256, 3), np.uint8)
    crops[0, 5, 7] = (10, 20, 200)  # BGR
    x = model.preprocess(crops)
    np.testing.assert_allclose(
        x[0, :, 5, 7].numpy(), (np.array([200, 20, 10]) / 255 - TINY.image_mean) / TINY.image_std
    )
    with torch.no_grad():
        base = model.backbone(model.preprocess(crops)[..., 32:224])
        noisy = crops.copy()
        noisy[:, :, :32] = 255
        noisy[:, :, 224:] = 255
        assert torch.equal(model(model.preprocess(noisy))["feature_map"], base)
    with pytest.raises(ValueError, match="HaMeR takes"):
        model.preprocess(np.zeros((1, 64, 64, 3), np.uint8))
    assert pytest.approx(2.0 * 256 / 192) == BOX_SCALE


def test_the_backbone_equals_transformers_vitpose_under_the_key_map():
    """An independent ViT: transformers' VitPoseBackbone loads our (= HaMeR's) backbone weights
    through the documented key map (split qkv; norm1/norm2/last_norm → layernorm_before/after,
    layernorm; patch_embed.proj → embeddings.patch_embeddings.projection) and gives the same map."""
    tf = pytest.importorskip("transformers", reason="the 'transformers' extra is not installed")
    cfg = tf.VitPoseBackboneConfig(
        image_size=[256, 192],
        patch_size=[16, 16],
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=16,
        mlp_ratio=2,
        layer_norm_eps=1e-6,
        hidden_act="gelu",
        out_indices=[2],
    )
    ref = tf.VitPoseBackbone(cfg).eval()
    ours = HaMeR(TINY).backbone.eval()
    sd, D = ours.state_dict(), 32
    mapped = {
        "embeddings.position_embeddings": sd["pos_embed"],
        "embeddings.patch_embeddings.projection.weight": sd["patch_embed.proj.weight"],
        "embeddings.patch_embeddings.projection.bias": sd["patch_embed.proj.bias"],
        "layernorm.weight": sd["last_norm.weight"],
        "layernorm.bias": sd["last_norm.bias"],
    }
    for i in range(2):
        b, h = f"blocks.{i}.", f"encoder.layer.{i}."
        for j, name in enumerate(("query", "key", "value")):
            mapped[f"{h}attention.attention.{name}.weight"] = sd[b + "attn.qkv.weight"][j * D : (j + 1) * D]
            mapped[f"{h}attention.attention.{name}.bias"] = sd[b + "attn.qkv.bias"][j * D : (j + 1) * D]
        for src, dst in (
            ("attn.proj", "attention.output.dense"),
            ("norm1", "layernorm_before"),
            ("norm2", "layernorm_after"),
            ("mlp.fc1", "mlp.fc1"),
            ("mlp.fc2", "mlp.fc2"),
        ):
            mapped[f"{h}{dst}.weight"], mapped[f"{h}{dst}.bias"] = sd[f"{b}{src}.weight"], sd[f"{b}{src}.bias"]
    assert ref.load_state_dict(mapped, strict=True) is not None
    x = torch.randn(2, 3, 256, 192)
    with torch.no_grad():
        want = ref(x).feature_maps[0]  # (N, tokens, D)
        got = ours(x)
    assert got.shape == (2, D, 16, 12)
    torch.testing.assert_close(got.flatten(2).transpose(1, 2), want, atol=2e-5, rtol=1e-4)


def test_a_checkpoint_that_does_not_match_names_the_file_and_keys(tmp_path):
    d, state, _, _ = _release(tmp_path, extra_state={"mano_head.decextra.weight": torch.zeros(3, 16)})
    with pytest.raises(FileFieldError, match=r"hamer\.ckpt.*unexpected HaMeR keys: mano_head\.decextra\.weight"):
        load_hamer(d)
    state.pop("mano_head.decextra.weight")
    state.pop("mano_head.decshape.bias")
    torch.save({"state_dict": state}, d / "hamer.ckpt")
    with pytest.raises(FileFieldError, match=r"missing HaMeR keys: mano_head\.decshape\.bias"):
        load_hamer(d)
    (d / "hamer.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(FileFieldError, match=r"hamer\.ckpt.*not a PyTorch checkpoint"):
        load_hamer(d)


class _RunsCode:
    def __reduce__(self):
        return (os.system, ("touch pwned",))


def test_a_checkpoint_cannot_run_code(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    torch.save({"state_dict": {"a": torch.zeros(1)}, "hyper_parameters": _RunsCode()}, tmp_path / "evil.ckpt")
    with pytest.raises(UnsafePickleError, match=r"evil\.ckpt.*refusing to unpickle global '(os|posix)\.system'"):
        read_checkpoint(tmp_path / "evil.ckpt")
    assert not (tmp_path / "pwned").exists()
    torch.save({"w": 1}, tmp_path / "plain.pt")
    with pytest.raises(FileFieldError, match="no state_dict of tensors"):
        read_checkpoint(tmp_path / "plain.pt")


def test_the_backend_needs_each_release_file_and_names_the_missing_one(tmp_path):
    d, _, _, _ = _release(tmp_path)
    spec = backends.backend_spec("hand_regressor", "hamer")
    assert spec.missing("models/perception", tmp_path) == []
    model = backends.load_backend("hand_regressor", "hamer", "models/perception", external=tmp_path)
    assert isinstance(model, backends.HandRegressorBackend) and model.box_scale == BOX_SCALE
    (d / HAMER_FILES[2]).unlink()
    with pytest.raises(backends.BackendUnavailable) as e:
        backends.load_backend("hand_regressor", "hamer", "models/perception", external=tmp_path)
    assert str(e.value) == f"hand_regressor backend 'hamer': weight file {d / HAMER_FILES[2]} does not exist"
    (d / "MANO_LEFT.pkl").unlink()  # HaMeR itself needs only the right hand; the labels' left hands need it
    assert spec.missing("models/perception", tmp_path)[-1] == f"weight file {d / 'MANO_LEFT.pkl'} does not exist"
