"""Every trainable hand-pose model by name: REACH-Net and the baselines, built fresh or from a
checkpoint (whose ``meta["model"]`` names the model; REACH-Net checkpoints without it are
REACH-Net's)."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path

from torch import nn

from reach.io.errors import CheckpointError
from reach.models.baselines import BASELINES
from reach.models.reach_net import MODEL_NAME, ReachNet, ReachNetConfig
from reach.perception.checkpoint import build_from_checkpoint, config_from_dict, load_checkpoint

#: name → (config class, model class)
MODELS = {MODEL_NAME: (ReachNetConfig, ReachNet), **BASELINES}

#: the input widths a model takes from the tokens (where its config has the field); image models
#: resample the stored crops to their own ``crop_px``
INPUT_DIMS = ("body_dim", "hand_dim")


def with_input_dims(cfg, dims: dict[str, int]):
    """``cfg`` with the input widths of the tokens (only the fields it has)."""
    names = {f.name for f in fields(cfg)}
    return replace(cfg, **{k: v for k, v in dims.items() if k in names})


def token_dims(take) -> dict[str, int]:
    """The :data:`INPUT_DIMS` a :class:`reach.tokens.dataset.TakeTokens` holds."""
    v = take.views
    return dict(zip(INPUT_DIMS, (int(v["body_roi"].shape[-1]), int(v["hand_feat"].shape[-1]))))


def check_input_dims(cfg, dims: dict[str, int], path: str | Path, hint: str = "") -> None:
    """``CheckpointError`` naming ``path`` where the model ``cfg`` and the inputs ``dims``
    disagree on a width (only the fields ``cfg`` has count)."""
    bad = {k: (getattr(cfg, k), v) for k, v in dims.items() if hasattr(cfg, k) and getattr(cfg, k) != v}
    if bad:
        raise CheckpointError(
            Path(path),
            "model and inputs disagree on the input widths "
            + ", ".join(f"{k} {m} vs {t}" for k, (m, t) in bad.items())
            + (f": {hint}" if hint else ""),
        )


def build_model(name: str, cfg) -> nn.Module:
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r} (expected one of {sorted(MODELS)})")
    return MODELS[name][1](cfg)


def load_model(path: str | Path) -> tuple[nn.Module, str, dict]:
    """``(model in eval mode, its name, meta)`` from a ``model.pt``; ``CheckpointError`` naming
    the file on a bad one."""
    _, _, meta = load_checkpoint(path)
    name = meta.get("model", MODEL_NAME)
    if name not in MODELS:
        raise CheckpointError(Path(path), f"holds an unknown model {name!r}")
    config_cls, module_cls = MODELS[name]
    model, _, meta = build_from_checkpoint(path, name, module_cls, config_cls)
    return model, name, meta


def config_for(name: str, stored: dict):
    """A model's config from a stored dict (training states)."""
    return config_from_dict(MODELS[name][0], stored)
