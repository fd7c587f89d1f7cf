"""``reach infer``: both hands in world coordinates from any calibrated capture with a trained
REACH-Net (:mod:`reach.inference`), the perception backends and the sync as the pipeline runs
them; writes ``<out>/<take>/``."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from reach.body.hand_model import labels_hand_model
from reach.inference import InferOptions, infer_take
from reach.io.capture import find_captures
from reach.params import Params
from reach.perception.backends import load_selected
from reach.training import load_reach_net

PARAMS = (
    "sync",
    "perception.body",
    "perception.body_features",
    "perception.segmentation",
    "perception.hand_regressor",
    "perception.external",
    "body2d.person_score_min",
    "tokens.conf_min",
    "tokens.sides",
    "tokens.threads",
)


def run(
    cfg: Params,
    checkpoint: Path,
    captures: list[Path],
    perception: Path,
    out: Path,
    *,
    cameras: tuple[str, ...] | None,
    stride: int,
    assume_synchronised: bool,
    overlay: bool,
) -> Iterator[dict]:
    """Infer every take given by ``captures`` (take folders, or folders of them; take ids must be
    unique); yields one summary per take as it is written."""
    import torch

    takes = find_captures(*captures)  # checks the take ids before any model loads
    torch.set_num_threads(cfg.tokens.threads)
    net, _ = load_reach_net(checkpoint)
    body = load_selected("body", cfg.perception, perception, score_min=cfg.body2d.person_score_min)
    features = load_selected("body_features", cfg.perception, perception)
    segmentation = load_selected("segmentation", cfg.perception, perception)
    regressor = load_selected("hand_regressor", cfg.perception, perception)
    opts = InferOptions(
        conf_min=cfg.tokens.conf_min,
        sides=cfg.tokens.sides,
        sync=cfg.sync,
        cameras=cameras,
        stride=stride,
        assume_synchronised=assume_synchronised,
        overlay=overlay,
        hand_model=labels_hand_model(cfg.perception),
    )
    for take in takes:
        yield infer_take(take, net, body, features, regressor, out, opts, segmentation=segmentation)
