"""The labels of REACH-Net's tokens and one take's token rows: the views
(:func:`reach.tokens.build.take_views`) with the labels of each reference frame, from
``reach annotate-hands`` (``tokens.labels: annotations``) or, to study label noise, the twin's
truth (``tokens.labels: truth``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reach.artifacts.annotations import read_hand_labels
from reach.artifacts.sync import read_frame_table, read_time_model
from reach.artifacts.truth import read_truth_clocks, read_truth_hands
from reach.io.capture import CaptureError, load_capture
from reach.params import TokensParams
from reach.perception import hand_regressor as hr
from reach.perception.features import BodyFeatureBackend
from reach.synth.truth import interp_at, reference_to_true_time
from reach.tokens.build import SIDES, reference_frames, take_views


def labels_from_annotations(ann_dir: Path, take: str, ref_frames: np.ndarray) -> dict[str, np.ndarray]:
    """Label columns ``(F, 2, ...)`` at ``ref_frames`` from ``reach annotate-hands``."""
    path = ann_dir / take / "hands"
    A = read_hand_labels(ann_dir, take)
    lookup = {int(k): i for i, k in enumerate(A["ref_frame"])}
    missing = [int(k) for k in ref_frames if int(k) not in lookup]
    if missing:
        raise CaptureError(
            path, f"no annotation rows for reference frames {missing[:5]} of take {take}: rerun reach annotate-hands"
        )
    rows = np.array([lookup[int(k)] for k in ref_frames], np.int64)
    return {
        "label_valid": np.stack([A[f"{s}_valid"][rows] for s in SIDES], 1),
        **{
            f"label_{k}": np.stack([A[f"{s}_{k}"][rows] for s in SIDES], 1)
            for k in ("global_orient", "hand_pose", "betas", "joints")
        },
    }


def labels_from_truth(truth_dir: Path, take: str, reference: str, time_ref: np.ndarray) -> dict[str, np.ndarray]:
    """Label columns ``(F, 2, ...)`` at reference-clock times from the twin's truth."""
    clocks = read_truth_clocks(truth_dir, take)
    hands = read_truth_hands(truth_dir, take)
    t = reference_to_true_time(clocks, reference, time_ref)
    cols = {
        f"label_{k}": np.stack([interp_at(hands["time"], hands[f"{s}_{k}"], t) for s in SIDES], 1)
        for k in ("global_orient", "hand_pose", "betas", "joints")
    }
    # axis-angle does not interpolate linearly across the whole ball; at the twin's motion-grid
    # spacing (far finer than a frame) the error is negligible
    cols["label_valid"] = np.ones((len(t), 2), bool)
    return cols


def take_tokens(
    capture_dir: Path,
    sync_dir: Path,
    body2d: dict,
    labels_dir: Path,
    features: BodyFeatureBackend,
    regressor: hr.HandRegressor,
    opts: TokensParams,
    split: str,
) -> dict[str, np.ndarray]:
    """All token rows of one take (columns as in the module docstring)."""
    cap = load_capture(capture_dir)
    take = cap.take.take_id
    model = read_time_model(sync_dir, take)
    table = read_frame_table(sync_dir, take)
    ref_frames, time_ref = reference_frames(model, table, opts.stride)
    if opts.labels == "annotations":
        labels = labels_from_annotations(labels_dir, take, ref_frames)
    else:
        labels = labels_from_truth(labels_dir, take, model["reference"], time_ref)
    views = take_views(
        cap, model, table, ref_frames, body2d, features, regressor, opts.conf_min, opts.crop_px, opts.sides
    )
    if not views:
        raise CaptureError(sync_dir / take / "time_model.json", "no synchronised room camera: nothing to tokenise")
    wrists = labels["label_joints"][:, :, 0]
    rows = []
    for v in views:
        n = len(v["frame"])
        centre = cap.room_camera(str(v["camera"][0])).center
        dist = np.linalg.norm(wrists - centre, axis=-1)
        rows.append(
            {
                **v,
                "split": np.full(n, split),
                "time_ref": time_ref,
                "distance_m": np.where(labels["label_valid"], dist, np.nan),
                **labels,
            }
        )
    return {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}
