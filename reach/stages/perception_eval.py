"""``reach perception-eval``: the frozen pretrained weights (``perception.weights``) on the twin's
validation and test people, whom no weight has seen (:func:`reach.perception.run.evaluate_perception`);
writes ``reports/metrics/perception.json``."""

from __future__ import annotations

from pathlib import Path

from reach.io.capture import find_captures, load_capture
from reach.params import Params
from reach.perception.run import evaluate_perception
from reach.split import assign_splits

PARAMS = ("base.seed", "split", "body2d.person_score_min")


def run(cfg: Params, weights: Path, captures: Path, truth: Path, metrics: Path) -> dict:
    """The stage; returns the metrics."""
    subjects = [load_capture(d).subject.subject_id for d in find_captures(captures)]
    s = cfg.split
    splits = assign_splits(subjects, s.n_val, s.n_test, method=s.method, seed=cfg.base.seed)
    return evaluate_perception(
        weights, captures, truth, splits, ("val", "test"), metrics, score_min=cfg.body2d.person_score_min
    )
