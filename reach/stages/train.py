"""``reach train --stage 1|2``: one REACH-Net training stage (:mod:`reach.training`), stage 2 from
stage 1's weights; writes ``pipeline/train/s<stage>/`` and ``reports/train/s<stage>/``."""

from __future__ import annotations

from pathlib import Path

from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.params import Params
from reach.training import MODEL_FILE, ablation, model_config, stage_settings, train

PARAMS = (
    "base.seed",
    "reach_net",
    "train.sequences",
    "train.frames",
    "train.lr",
    "train.weight_decay",
    "train.grad_clip",
    "train.val_every",
    "train.ckpt_every",
    "train.threads",
    "train.loss",
    "train.s{variant}",
    *HAND_MODEL_PARAMS,
)


def train_stage(
    cfg: Params,
    stage: int,
    tokens_dir: Path,
    out: Path,
    curves: Path,
    *,
    ablation_name: str | None = None,
    rooms: tuple[str, ...] | None = None,
    init: Path | None = None,
    resume: bool = False,
) -> dict:
    """One REACH-Net stage as the params say (optionally an ablation of ``params.ablations``, or
    some rooms only); stage 2 starts from ``s1/model.pt`` beside ``out`` unless ``init`` or
    ``resume`` is given. Returns the training summary."""
    net_cfg, s = ablation(cfg, ablation_name, model_config(cfg), stage_settings(cfg, stage, rooms))
    if init is None and stage == 2 and not resume:
        init = out.parent / "s1" / MODEL_FILE
    return train(
        tokens_dir, out, curves, net_cfg, s, init=init, resume=resume, hand_model=labels_hand_model(cfg.perception)
    )


run = train_stage
