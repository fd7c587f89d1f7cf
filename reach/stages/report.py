"""``reach report``: the paper's tables (Markdown, LaTeX, CSV), figures and ``reports/README.md``
from every evaluation (:mod:`reach.report`)."""

from __future__ import annotations

from pathlib import Path

from reach.params import Params
from reach.report.run import write_report

PARAMS = ("cross_room.test_room",)


def run(
    cfg: Params,
    metrics: Path,
    eval_dir: Path,
    captures: Path,
    curves: Path,
    twin_stats: Path,
    tokens_manifest: Path,
    tables: Path,
    figures: Path,
    readme: Path,
    *,
    take: str | None,
    n_frames: int,
    occluded_px: float,
) -> dict:
    """The stage; returns what was written (``tables``, ``figures``, ``warnings``)."""
    return write_report(
        metrics,
        eval_dir,
        captures,
        curves,
        twin_stats,
        tokens_manifest,
        tables,
        figures,
        readme,
        cross_room_test_room=cfg.cross_room.test_room,
        take=take,
        n_frames=n_frames,
        occluded_px=occluded_px,
    )
