"""``reach annotation-accuracy``: how good the automatic annotation is against the twin's truth
(:mod:`reach.annotate.accuracy`; the paper's protocol included): the metrics JSON, a Markdown
table and the chest-trajectory figure."""

from __future__ import annotations

from pathlib import Path

from reach.annotate.accuracy import annotation_accuracy, trajectory_figure, write_accuracy
from reach.body.hand_model import HAND_MODEL_PARAMS, labels_hand_model
from reach.io.capture import find_captures, load_capture
from reach.params import Params
from reach.split import assign_splits, subjects_in

PARAMS = (
    "base.seed",
    "split",
    "annotation_accuracy",
    "annotate.max_marker_gap_s",
    *HAND_MODEL_PARAMS,
)


def run(
    cfg: Params,
    captures: Path,
    truth: Path,
    sync_dir: Path,
    chest_dir: Path,
    tri_dir: Path,
    ann_dir: Path,
    metrics: Path,
    table: Path,
    figure: Path,
) -> dict:
    """The stage: every take below ``captures``; returns the metrics."""
    a = cfg.annotation_accuracy
    takes = find_captures(captures)
    subjects = [load_capture(t).subject.subject_id for t in takes]
    s = cfg.split
    splits = assign_splits(subjects, s.n_val, s.n_test, method=s.method, seed=cfg.base.seed)
    res = annotation_accuracy(
        takes,
        truth,
        sync_dir,
        chest_dir,
        tri_dir,
        ann_dir,
        training_subjects=set(subjects_in(splits, "train")),
        seed=cfg.base.seed,
        n_manual=a.n_manual,
        click_noise_px=a.click_noise_px,
        click_reference_width_px=a.click_reference_width_px,
        clear_px=a.clear_px,
        max_marker_gap_s=cfg.annotate.max_marker_gap_s,
        hand_model=labels_hand_model(cfg.perception),
    )
    write_accuracy(res, metrics, table)
    trajectory_figure(takes[0], truth, chest_dir, figure)
    return res
