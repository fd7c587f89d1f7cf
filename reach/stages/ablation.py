"""``reach ablation NAME`` (dvc stage ``ablations@NAME``): train one ablation of REACH-Net
(``params.ablations.NAME``) through both stages and score it on the test split; writes
``pipeline/train/NAME/s{1,2}``, ``reports/train/NAME_s{1,2}``, ``pipeline/eval/NAME`` and
``reports/metrics/NAME.json``."""

from __future__ import annotations

from pathlib import Path

from reach import paths
from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.evaluation import evaluate_checkpoint
from reach.params import Params, ParamsError
from reach.training import train_two_stages

PARAMS = ("base.seed", "ablations.{variant}", "reach_net", "train", "evaluate", *HAND_MODEL_PARAMS)


def run(cfg: Params, name: str, tokens_dir: Path, captures: Path, truth: Path, sync_dir: Path) -> dict:
    """The stage: train the ablation ``name`` and score it; returns the evaluation summary."""
    if name not in cfg.ablations:
        raise ParamsError(f"{name!r} is not an ablation of params.ablations ({', '.join(cfg.ablations)})")
    checkpoint = train_two_stages(
        cfg, tokens_dir, paths.TRAIN / name, paths.TRAIN_CURVES / name, ablation_name=name, rooms=None
    )
    e = cfg.evaluate
    return evaluate_checkpoint(
        name,
        checkpoint,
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
