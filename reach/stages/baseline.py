"""``reach baseline NAME`` (dvc stage ``baselines@NAME``): train one baseline of the paper
(:mod:`reach.models.baselines`) single-view on the same tokens and crops, from the pretrained
perception backbone it starts from, and score it on the test split; writes
``pipeline/train/NAME``, ``reports/train/NAME``, ``pipeline/eval/NAME`` and
``reports/metrics/NAME.json``."""

from __future__ import annotations

from pathlib import Path

from reach import paths
from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.evaluation import evaluate_checkpoint
from reach.params import Params, ParamsError
from reach.perception.backends import load_body_model, load_selected
from reach.training import MODEL_FILE, baseline_setup, train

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
    "evaluate",
)


def train_baseline(
    cfg: Params, name: str, tokens_dir: Path, perception_dir: Path, out: Path, curves: Path, *, resume: bool = False
) -> dict:
    """Train the baseline ``name`` from the pretrained perception stand-in it starts from;
    returns the training summary."""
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


def run(
    cfg: Params, name: str, tokens_dir: Path, perception: Path, captures: Path, truth: Path, sync_dir: Path
) -> dict:
    """The stage: train ``name`` and score it on the test split; returns the evaluation summary."""
    if name not in cfg.baselines.names:
        raise ParamsError(f"{name!r} is not a baseline of params.baselines.names ({', '.join(cfg.baselines.names)})")
    train_baseline(cfg, name, tokens_dir, perception, paths.TRAIN / name, paths.TRAIN_CURVES / name)
    e = cfg.evaluate
    return evaluate_checkpoint(
        name,
        paths.TRAIN / name / MODEL_FILE,
        tokens_dir,
        "test",
        None,
        e.n_cameras,
        e.clip_s,
        truth,
        sync_dir,
        captures,
        paths.EVAL / name,
        paths.METRICS / f"{name}.json",
        hand_model=labels_hand_model(cfg.perception),
    )
