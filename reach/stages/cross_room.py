"""``reach cross-room``: REACH-Net trained (both stages) on ``cross_room.train_room`` only; writes
``pipeline/train/cross_room/s{1,2}`` and ``reports/train/cross_room_s{1,2}``. ``reach evaluate
cross_room --room <cross_room.test_room>`` scores it on the other room's test split (dvc stage
``evaluate_cross_room``)."""

from __future__ import annotations

from pathlib import Path

from reach import paths
from reach.body.hand_model import HAND_MODEL_PARAMS
from reach.params import Params
from reach.training import train_two_stages

PARAMS = ("base.seed", "cross_room.train_room", "reach_net", "train", *HAND_MODEL_PARAMS)
NAME = "cross_room"


def run(cfg: Params, tokens_dir: Path) -> Path:
    """The stage; returns stage 2's ``model.pt``."""
    c = cfg.cross_room
    return train_two_stages(
        cfg, tokens_dir, paths.TRAIN / NAME, paths.TRAIN_CURVES / NAME, ablation_name=None, rooms=(c.train_room,)
    )
