"""``reach pretrain``: train every perception model on the pretraining corpus and score it on the
corpus's held-out people (:func:`reach.perception.run.pretrain`); writes the weights the
pipeline uses frozen (``perception.weights``) with their model cards."""

from __future__ import annotations

from pathlib import Path

from reach.params import Params
from reach.perception.run import pretrain, pretrain_settings

PARAMS = ("pretrain", "body2d.person_score_min", "annotate.box_scale")


def run(cfg: Params, captures: Path, truth: Path, out: Path, curves: Path, metrics: Path, work: Path) -> dict:
    """The stage; returns the held-out metrics."""
    return pretrain(captures, truth, out, curves, metrics, work, pretrain_settings(cfg))
