"""``reach train-perception``: train the perception stand-ins (person detector, body model, chest
hand detector, hand regressor; :mod:`reach.perception.run`) on the training subjects of the twin
and validate them on the validation subjects; writes ``pipeline/perception``."""

from __future__ import annotations

from pathlib import Path

from reach.params import Params
from reach.perception.run import train_perception, training_settings

PARAMS = ("base.seed", "split", "perception", "body2d.person_score_min", "annotate.box_scale")


def run(cfg: Params, captures: Path, truth: Path, out: Path, curves: Path, metrics: Path) -> dict:
    """The stage; returns the validation metrics."""
    return train_perception(captures, truth, out, curves, metrics, training_settings(cfg))
