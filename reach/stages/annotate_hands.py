"""``reach annotate-hands``: MANO hands in world coordinates for every reference frame from the
chest views, placed at the hand keypoints on the triangulated forearms
(:mod:`reach.annotate.annotate_hands`), written to ``pipeline/annotations/``
(:mod:`reach.artifacts.annotations`)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from reach.annotate.annotate_hands import SIDES, fuse_take, place_hands
from reach.annotate.hand_keypoint import choose_ratio
from reach.artifacts.annotations import write_hand_labels, write_hand_ratio
from reach.artifacts.body2d import read_body2d
from reach.body.hand_model import HandModel, labels_hand_model
from reach.io.atomic import atomic_dir
from reach.io.capture import find_captures
from reach.params import AnnotateParams, Params
from reach.perception.backends import load_selected

PARAMS = ("perception.hand_detector", "perception.hand_regressor", "perception.external", "annotate")


def annotate_takes(
    takes: list[Path],
    sync_dir: Path,
    chest_dir: Path,
    tri_dir: Path,
    body2d_dir: Path,
    out: Path,
    detector,
    regressor,
    p: AnnotateParams,
    hand_model: HandModel,
) -> list[dict]:
    """Annotate every take into ``out`` (rewritten atomically): every take is fused first, the
    hand-keypoint ratio chosen from all of them, then the hands placed (``hand_model``: the model
    of the regressor's θ/β). One summary per take."""
    from tqdm.auto import tqdm

    if not takes:
        raise FileNotFoundError("annotate-hands: no takes given")
    body2d = read_body2d(body2d_dir, columns=["take", "camera", "frame", "region", "seg"])
    fused, seconds = [], []
    for take_dir in tqdm(takes, desc="annotate-hands", unit="take"):
        t0 = time.perf_counter()
        fused.append(fuse_take(take_dir, sync_dir, chest_dir, tri_dir, body2d, detector, regressor, p, hand_model))
        seconds.append(time.perf_counter() - t0)
    chosen = choose_ratio(np.concatenate([f.ious[s] for f in fused for s in SIDES], axis=1), p.ratios)
    chosen["takes"] = {f.take_id: {s: choose_ratio(f.ious[s], p.ratios) for s in SIDES} for f in fused}
    summaries = []
    with atomic_dir(out) as tmp:
        for f, sec in zip(fused, seconds):
            cols = place_hands(f, chosen["ratio"])
            write_hand_labels(tmp / f.take_id, cols)
            summaries.append(
                {
                    "take_id": f.take_id,
                    "seconds": sec,
                    "ratio": chosen["ratio"],
                    **{f"{s}_coverage": float(np.mean(cols[f"{s}_valid"])) for s in SIDES},
                }
            )
        write_hand_ratio(tmp, chosen)
    return summaries


def run(
    cfg: Params,
    captures: Path,
    sync_dir: Path,
    chest_dir: Path,
    tri_dir: Path,
    body2d_dir: Path,
    perception: Path,
    out: Path,
) -> list[dict]:
    """The stage: every take below ``captures``, with the backends of ``perception``."""
    detector = load_selected("hand_detector", cfg.perception, perception)
    regressor = load_selected("hand_regressor", cfg.perception, perception)
    hand_model = labels_hand_model(cfg.perception)
    return annotate_takes(
        find_captures(captures),
        sync_dir,
        chest_dir,
        tri_dir,
        body2d_dir,
        out,
        detector,
        regressor,
        cfg.annotate,
        hand_model,
    )
