"""``reach synth``: render the synthetic twin of the REACH capture (:mod:`reach.synth`) — takes in
the capture layout and the ground truth — then measure it and draw one take's contact sheet."""

from __future__ import annotations

from pathlib import Path

from reach.params import Params
from reach.synth.twin import run_synth

PARAMS = ("base.seed", "split", "synth")


def run(cfg: Params, captures: Path, truth: Path, stats: Path, figure: Path, hands_figure: Path, workers: int) -> None:
    """The stage."""
    run_synth(
        cfg.synth,
        cfg.split,
        cfg.base.seed,
        captures=captures,
        truth=truth,
        stats=stats,
        figure=figure,
        hands_figure=hands_figure,
        workers=workers,
    )
