"""``reach pretrain-corpus``: render the perception models' own training corpus
(``pretrain/dvc.yaml``): the twin's renderer at ``pretrain.corpus`` settings, drawn from
``pretrain.seed``, so that its people, motion, furniture jitter, cameras and markers are not the
twin's. Its last ``pretrain.n_val`` people are held out for the model cards."""

from __future__ import annotations

from pathlib import Path

from reach.params import Params, ParamsError, SplitParams
from reach.synth.twin import run_synth

PARAMS = ("base.seed", "pretrain.seed", "pretrain.corpus", "pretrain.n_val")


def run(cfg: Params, captures: Path, truth: Path, stats: Path, figure: Path, workers: int) -> None:
    """The stage; refuses a corpus seed the twin uses (its people would be the twin's)."""
    p = cfg.pretrain
    if p.seed == cfg.base.seed:
        raise ParamsError(
            f"pretrain.seed: {p.seed} is the twin's base.seed; the corpus must draw other people and rooms"
        )
    split = SplitParams(n_val=p.n_val, n_test=0, method="last")
    run_synth(p.corpus, split, p.seed, captures=captures, truth=truth, stats=stats, figure=figure, workers=workers)
