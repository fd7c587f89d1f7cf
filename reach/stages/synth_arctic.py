"""``reach synth-arctic``: a small twin in ARCTIC's on-disk layout (``raw_seqs/``,
``meta/misc.json``, ``images/``; :mod:`reach.synth.arctic`), for the zero-shot evaluation."""

from __future__ import annotations

from pathlib import Path

from reach.params import Params
from reach.synth.arctic import write_arctic_twin

PARAMS = ("base.seed", "synth_arctic")


def run(cfg: Params, out: Path) -> int:
    """The stage; returns the number of sequences written."""
    a = cfg.synth_arctic
    write_arctic_twin(
        out,
        n_subjects=a.n_subjects,
        seqs_per_subject=a.seqs_per_subject,
        n_frames=a.n_frames,
        width=a.width,
        height=a.height,
        seed=cfg.base.seed,
    )
    return a.n_subjects * a.seqs_per_subject
