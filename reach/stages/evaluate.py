"""``reach evaluate NAME``: score a model (``--checkpoint``: REACH-Net, an ablation or a baseline)
or the trivial mean pose (``--mean-pose``: the training labels' mean placed at the annotated hand
keypoints) on a split against the twin's truth (:mod:`reach.evaluation`); writes
``pipeline/eval/NAME`` and ``reports/metrics/NAME.json``."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from reach import evaluation as E
from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.io.errors import CaptureError
from reach.params import Params
from reach.prediction import mean_pose_model, predict_mean_pose, reference_views
from reach.tokens.dataset import load_tokens

PARAMS = ("evaluate", *HAND_MODEL_PARAMS)


def run(
    cfg: Params,
    name: str,
    *,
    checkpoint: Path | None,
    ann_dir: Path | None,
    tokens_dir: Path,
    captures: Path,
    truth: Path,
    sync_dir: Path,
    split: str,
    rooms: tuple[str, ...] | None,
    out: Path,
    metrics: Path,
) -> dict:
    """Score ``checkpoint``, or with ``checkpoint`` None the mean pose at the hand keypoints of
    ``ann_dir``; returns the summary."""
    e = cfg.evaluate
    hand_model = labels_hand_model(cfg.perception)
    if checkpoint is not None:
        return E.evaluate_checkpoint(
            name,
            checkpoint,
            tokens_dir,
            split,
            rooms,
            e.n_cameras,
            e.clip_s,
            truth,
            sync_dir,
            captures,
            out,
            metrics,
            hand_model=hand_model,
        )
    if ann_dir is None:
        raise ValueError("ann_dir: the mean pose needs the annotations (their hand keypoints)")
    takes = load_tokens(tokens_dir, (split,), rooms)
    try:
        mean = mean_pose_model(load_tokens(tokens_dir, ("train",), rooms))
    except ValueError as err:
        raise CaptureError(tokens_dir / "train", str(err)) from None
    preds = [predict_mean_pose(mean, t, ann_dir, e.n_cameras) for t in takes]
    # it looks at no camera: the distance breakdown places the same estimate in every view set
    by_camera = [
        [dataclasses.replace(p, cameras=views.tolist()) for views in reference_views(t, e.n_cameras)]
        for p, t in zip(preds, takes)
    ]
    return E.evaluate_predictions(
        name,
        [[p] for p in preds],
        by_camera,
        takes,
        truth,
        sync_dir,
        captures,
        e.clip_s,
        out,
        metrics,
        hand_model=hand_model,
    )
