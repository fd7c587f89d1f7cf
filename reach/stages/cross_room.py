"""``reach cross-room``: REACH-Net trained (both stages) on ``cross_room.train_room`` only and
scored on the test split of ``cross_room.test_room``; writes ``pipeline/train/cross_room``,
``reports/train/cross_room_s{1,2}``, ``pipeline/eval/cross_room`` and
``reports/metrics/cross_room.json``."""

from __future__ import annotations

from pathlib import Path

from reach import paths
from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.evaluation import evaluate_checkpoint
from reach.params import Params
from reach.training import train_two_stages

PARAMS = ("base.seed", "cross_room", "reach_net", "train", "evaluate", *HAND_MODEL_PARAMS)
NAME = "cross_room"


def run(cfg: Params, tokens_dir: Path, captures: Path, truth: Path, sync_dir: Path) -> dict:
    """The stage; returns the evaluation summary."""
    c, e = cfg.cross_room, cfg.evaluate
    checkpoint = train_two_stages(
        cfg, tokens_dir, paths.TRAIN / NAME, paths.TRAIN_CURVES / NAME, ablation_name=None, rooms=(c.train_room,)
    )
    return evaluate_checkpoint(
        NAME,
        checkpoint,
        tokens_dir,
        "test",
        (c.test_room,),
        e.n_cameras,
        e.clip_s,
        truth,
        sync_dir,
        captures,
        paths.EVAL / NAME,
        paths.METRICS / f"{NAME}.json",
        hand_model=labels_hand_model(cfg.perception),
    )
