"""``reach arctic``: REACH-Net zero-shot on ARCTIC (:mod:`reach.arctic.zero_shot`): MPJPE.ra
(wrist-aligned, mm) from the allocentric views ``arctic.views``, beside the mean pose of the REACH
training labels; writes ``pipeline/eval/arctic`` and ``reports/metrics/arctic.json``."""

from __future__ import annotations

from pathlib import Path

from reach.arctic import reader as A
from reach.arctic.zero_shot import run_arctic, training_mean_pose
from reach.body.hand_model import labels_hand_model
from reach.params import Params
from reach.perception.backends import load_selected
from reach.training import load_reach_net

PARAMS = (
    "arctic",
    "perception.body",
    "perception.body_features",
    "perception.hand_regressor",
    "perception.external",
    "body2d.person_score_min",
    "tokens.conf_min",
    "tokens.crop_px",
    "tokens.threads",
)


def run(
    cfg: Params,
    root: Path | None,
    checkpoint: Path,
    perception: Path,
    tokens_dir: Path,
    out: Path,
    metrics: Path,
    subjects: list[str] | None,
) -> dict:
    """The stage (``root`` None: ``arctic.root``); the dataset is checked before any model loads.
    Returns the summary."""
    import torch

    a = cfg.arctic
    root = root or Path(a.root)
    A.read_misc(root)
    A.list_sequences(root, subjects)
    hands = A.hand_models(a.mano_dir)
    torch.set_num_threads(cfg.tokens.threads)
    net, _ = load_reach_net(checkpoint)
    body = load_selected("body", cfg.perception, perception, score_min=cfg.body2d.person_score_min)
    features = load_selected("body_features", cfg.perception, perception)
    regressor = load_selected("hand_regressor", cfg.perception, perception)
    mean = training_mean_pose(tokens_dir)
    return run_arctic(
        root,
        net,
        body,
        features,
        regressor,
        mean,
        out,
        metrics,
        views=a.views,
        hands=hands,
        prediction_hands=labels_hand_model(cfg.perception).models(),
        subjects=subjects,
        conf_min=cfg.tokens.conf_min,
        crop_px=cfg.tokens.crop_px,
        trim=a.trim_frames,
        images=a.images,
        checkpoint=checkpoint,
    )
