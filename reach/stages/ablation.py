"""``reach ablation NAME`` (dvc stage ``ablations@NAME``): train one ablation of REACH-Net
(``params.ablations.NAME``) through both stages; writes ``pipeline/train/NAME/s{1,2}`` and
``reports/train/NAME_s{1,2}``. ``reach evaluate NAME`` scores it (dvc stage
``evaluate_ablations@NAME``)."""

from __future__ import annotations

from pathlib import Path

from reach import paths
from reach.body.hand_model import HAND_MODEL_PARAMS
from reach.params import Params, ParamsError
from reach.training import train_two_stages

PARAMS = ("base.seed", "ablations.{variant}", "reach_net", "train", *HAND_MODEL_PARAMS)


def run(cfg: Params, name: str, tokens_dir: Path) -> Path:
    """The stage: train the ablation ``name``; returns stage 2's ``model.pt``."""
    if name not in cfg.ablations:
        raise ParamsError(f"{name!r} is not an ablation of params.ablations ({', '.join(cfg.ablations)})")
    return train_two_stages(
        cfg, tokens_dir, paths.TRAIN / name, paths.TRAIN_CURVES / name, ablation_name=name, rooms=None
    )
