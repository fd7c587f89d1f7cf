"""``reach baseline NAME`` (dvc stage ``baselines@NAME``): train one baseline of the paper
(:mod:`reach.models.baselines`) single-view on the same tokens and crops, from the pretrained
perception backbone it starts from; writes ``pipeline/train/NAME`` and ``reports/train/NAME``.
``reach evaluate NAME`` scores it (dvc stage ``evaluate_baselines@NAME``)."""

from __future__ import annotations

from pathlib import Path

from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.params import Params, ParamsError
from reach.perception.backends import load_body_model, load_selected
from reach.training import baseline_setup, train

PARAMS = (
    "base.seed",
    "baselines",
    *HAND_MODEL_PARAMS,
    "train.sequences",
    "train.frames",
    "train.lr",
    "train.weight_decay",
    "train.grad_clip",
    "train.val_every",
    "train.ckpt_every",
    "train.threads",
    "train.loss",
    "train.s2",
)


def run(
    cfg: Params, name: str, tokens_dir: Path, perception_dir: Path, out: Path, curves: Path, *, resume: bool = False
) -> dict:
    """Train the baseline ``name`` of ``params.baselines.names`` from the pretrained perception
    stand-in it starts from; returns the training summary."""
    if name not in cfg.baselines.names:
        raise ParamsError(f"{name!r} is not a baseline of params.baselines.names ({', '.join(cfg.baselines.names)})")
    regressor = body = None
    if name in ("hamer", "wilor"):
        regressor = load_selected("hand_regressor", cfg.perception, perception_dir)
    elif name.startswith("arcticnet"):
        body = load_body_model(perception_dir)
    net_cfg, s = baseline_setup(cfg, name, regressor, body)
    return train(
        tokens_dir,
        out,
        curves,
        net_cfg,
        s,
        resume=resume,
        model_name=name,
        pretrained=lambda m: m.load_pretrained(regressor=regressor, body=body),
        hand_model=labels_hand_model(cfg.perception),
    )
