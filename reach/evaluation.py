"""``reach evaluate``: hand-pose accuracy of a model on a split, against the twin's truth.

Every model — REACH-Net, its ablations, the baselines, the trivial mean-pose predictor — is
scored here by one code path from its per-frame predictions
(:class:`Predictions`: θ, β, world orientation and wrist per reference frame and hand).

Per (reference frame, hand) with a truth label (``labels_from_truth``, the true time of the
reference frame through the twin's clocks):

* ``pa_mpjpe_mm``: 21 joints from (θ, β) through the subject's hand model vs the truth's joints,
  after a similarity Procrustes (the headline with ``joint_angle_deg``);
* ``joint_angle_deg``: mean geodesic error of the 15 finger-joint rotations;
* ``mpjpe_mm``: root-relative MPJPE with the predicted world orientation;
* ``global_orient_deg``: world orientation error; ``wrist_mm``: world wrist position error;
* ``accel_mm_s2``: acceleration error of the root-relative joints (frames with both neighbours);
* distance bins (paper: Near < 4 m, Medium 4–8 m, Distant > 8 m) by the distance from the hand
  (truth wrist) to the camera the model sees it from: every camera of a test take takes that
  role in turn (:func:`reach.prediction.reference_views`), alone for a single-view model and as
  the reference camera, followed by the ``n - 1`` others that see the person most, for a
  multiview one; so every model's bins hold the same (frame, hand, camera) samples. (The mean
  distance of two of the rooms' ceiling corners is 4–8 m nearly everywhere: binned by it, a
  pair would put every sample in Medium; ``docs/findings.md``.) The other metrics use the one
  view set per take of :func:`reach.prediction.eval_cameras`.

Single-view models (the baselines, the ``no_multiview`` ablation: trained with N = 1) are run on
each of the evaluation cameras separately; their per-sample errors are averaged over the views
(:func:`score_views`).

Per-clip means (non-overlapping ``clip_s`` windows of each take) are what significance tests
use; ``pipeline/eval/<model>/{per_frame,per_clip}.parquet`` keep both (``per_camera.parquet``
the distance breakdown's rows), and
``predictions/<take>.npz`` the estimates themselves (:func:`prediction_record`: world joints per
view set, the truth, which cameras and video frames) for the report's figures. The summary (flat keys,
identical for every model) goes to ``reports/metrics/<model>.json``: each metric's mean over
samples (where it is defined: ``wrist_share`` says for how many samples the model placed the
wrist at all), ``<metric>_std``, ``<metric>_median``, ``<metric>_<bin>`` and counts.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from reach import metrics as M
from reach.artifacts.sync import read_time_model
from reach.body.hand import HandLayer
from reach.body.hand_model import HandModel
from reach.geometry.rotations import axis_angle_to_matrix
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import load_capture
from reach.prediction import (
    Predictions,
    checkpoint_predictions,
    root_relative_joints,
)
from reach.tokens.build import SIDES
from reach.tokens.dataset import TakeTokens
from reach.tokens.labels import labels_from_truth

DISTANCE_BINS = (("near", 0.0, 4.0), ("medium", 4.0, 8.0), ("distant", 8.0, np.inf))
METRICS = ("pa_mpjpe_mm", "joint_angle_deg", "mpjpe_mm", "global_orient_deg", "wrist_mm", "accel_mm_s2")


def evaluate_predictions(
    name: str,
    preds: list[list[Predictions]],
    by_camera: list[list[Predictions]],
    takes: list[TakeTokens],
    truth_dir: Path,
    sync_dir: Path,
    captures_dir: Path,
    clip_s: float,
    eval_dir: Path,
    metrics_path: Path,
    *,
    hand_model: HandModel = HandModel(),
) -> dict:
    """Score every take's predictions (``preds``: the headline's per take; ``by_camera``: the
    distance breakdown's, one per camera, :func:`reach.prediction.reference_views`) and write
    ``eval_dir`` and the metrics (:func:`write_evaluation`); ``hand_model``: the model of the
    predictions' θ/β, their training labels' (:func:`reach.body.hand_model.labels_hand_model`;
    default the built-in hand)."""
    frames = pd.concat(
        [score_views(p, t, truth_dir, sync_dir, captures_dir, hand_model) for p, t in zip(preds, takes)],
        ignore_index=True,
    )
    per_camera = pd.concat(
        [
            score_take(p, t, truth_dir, sync_dir, captures_dir, hand_model, distance_to="reference")
            for ps, t in zip(by_camera, takes)
            for p in ps
        ],
        ignore_index=True,
    )
    records = {
        t.take: prediction_record(p, t, truth_dir, sync_dir, captures_dir, hand_model) for p, t in zip(preds, takes)
    }
    return write_evaluation(name, frames, clip_s, eval_dir, metrics_path, records, per_camera=per_camera)


@functools.lru_cache(maxsize=64)
def subject_hand_layers(captures_dir: Path, take: str, hand_model: HandModel) -> tuple[HandLayer, HandLayer]:
    """The (left, right) layers of ``hand_model`` for the take's subject (float64, flat-hand-mean;
    the reach-hand sized to its ``subject.json`` hand, the videos not probed); cached per take."""
    subject = load_capture(captures_dir / take, check_videos=False).subject
    layers = hand_model.layers((subject.hand_length_m, subject.hand_width_m), dtype=torch.float64)
    return layers[SIDES[0]], layers[SIDES[1]]


def score_take(
    pred: Predictions,
    take: TakeTokens,
    truth_dir: Path,
    sync_dir: Path,
    captures_dir: Path,
    hand_model: HandModel = HandModel(),
    *,
    distance_to: str = "mean",
) -> pd.DataFrame:
    """Per (reference frame, hand) metrics of one take (columns: take, subject, room, camera,
    ref_frame, time_ref, hand, distance_m, bin, and :data:`METRICS`); the predictions' θ/β posed
    with ``hand_model``. ``distance_m``: from the hand to the predictions' cameras on average
    (``distance_to="mean"``) or to their first, the reference (``"reference"``); ``camera``:
    that first camera's name."""
    if distance_to not in ("mean", "reference"):
        raise ValueError(f"distance_to: expected 'mean' or 'reference', got {distance_to!r}")
    reference = read_time_model(sync_dir, take.take)["reference"]
    gt = labels_from_truth(truth_dir, take.take, reference, take.time_ref)
    layers = subject_hand_layers(captures_dir, take.take, hand_model)
    cameras = pred.cameras[:1] if distance_to == "reference" else pred.cameras
    centres = np.stack(
        [-(take.views["cam_R"][0, c].double().numpy().T @ take.views["cam_t"][0, c].double().numpy()) for c in cameras]
    )
    fps = 1.0 / np.median(np.diff(take.time_ref)) if take.n_frames > 1 else None
    rows = []
    for h, (side, layer) in enumerate(zip(SIDES, layers)):
        gt_J = gt["label_joints"][:, h]
        gt_rel = gt_J - gt_J[:, :1]
        p_rel = root_relative_joints(layer, pred.O_world[:, h], pred.hand_pose[:, h], pred.betas[:, h])
        gt_O = axis_angle_to_matrix(torch.as_tensor(gt["label_global_orient"][:, h])).numpy()
        accel = np.full(take.n_frames, np.nan)
        if take.n_frames >= 3:
            accel[1:-1] = 1000 * M.acceleration_error(p_rel, gt_rel, fps=fps)
        dist = np.linalg.norm(gt_J[:, None, 0] - centres[None], axis=-1).mean(1)
        rows.append(
            pd.DataFrame(
                {
                    "take": take.take,
                    "subject": take.subject,
                    "room": take.room,
                    "camera": take.cameras[pred.cameras[0]],
                    "ref_frame": take.ref_frame,
                    "time_ref": take.time_ref,
                    "hand": side,
                    "distance_m": dist,
                    "bin": distance_bins(dist),
                    "pa_mpjpe_mm": 1000 * M.pa_mpjpe(p_rel, gt_rel),
                    "joint_angle_deg": M.joint_angle_error(pred.hand_pose[:, h], gt["label_hand_pose"][:, h]),
                    "mpjpe_mm": 1000 * M.mpjpe(p_rel, gt_rel),
                    "global_orient_deg": M.global_orientation_error(pred.O_world[:, h], gt_O),
                    "wrist_mm": 1000 * np.linalg.norm(pred.wrist[:, h] - gt_J[:, 0], axis=-1),
                    "accel_mm_s2": accel,
                }
            )
        )
    return pd.concat(rows, ignore_index=True)


def score_views(
    preds: list[Predictions],
    take: TakeTokens,
    truth_dir: Path,
    sync_dir: Path,
    captures_dir: Path,
    hand_model: HandModel = HandModel(),
) -> pd.DataFrame:
    """:func:`score_take` of each prediction, averaged per (reference frame, hand) over the views
    (one prediction: unchanged); the distance is then the mean over all the views' cameras."""
    parts = [score_take(p, take, truth_dir, sync_dir, captures_dir, hand_model).drop(columns="camera") for p in preds]
    if len(parts) == 1:
        return parts[0]
    keys = ["take", "subject", "room", "ref_frame", "time_ref", "hand"]
    df = pd.concat(parts).groupby(keys, sort=False)[["distance_m", *METRICS]].mean().reset_index()
    df.insert(len(keys) + 1, "bin", distance_bins(df["distance_m"].to_numpy()))
    return df


def distance_bins(dist: np.ndarray) -> np.ndarray:
    """The :data:`DISTANCE_BINS` name of each distance (m)."""
    return pd.cut(
        dist, [b[1] for b in DISTANCE_BINS] + [np.inf], labels=[b[0] for b in DISTANCE_BINS], right=False
    ).astype(str)


def prediction_record(
    preds: list[Predictions],
    take: TakeTokens,
    truth_dir: Path,
    sync_dir: Path,
    captures_dir: Path,
    hand_model: HandModel = HandModel(),
) -> dict[str, np.ndarray]:
    """The arrays of ``predictions/<take>.npz``: ``ref_frame (F,)``, ``time_ref (F,)``,
    ``camera_names (C,)``, ``video_frame (F, C)``, ``views (V, n)`` camera indices of each
    prediction, ``joints`` / ``joints_rel (V, F, 2, 21, 3)`` world m (NaN where no wrist),
    ``gt_joints (F, 2, 21, 3)``, ``view_ok (F, C)``, ``hand_seg_px (F, C, 2)``."""
    reference = read_time_model(sync_dir, take.take)["reference"]
    gt = labels_from_truth(truth_dir, take.take, reference, take.time_ref)
    rel = np.zeros((len(preds), take.n_frames, 2, 21, 3))
    for h, layer in enumerate(subject_hand_layers(captures_dir, take.take, hand_model)):
        for v, p in enumerate(preds):
            rel[v, :, h] = root_relative_joints(layer, p.O_world[:, h], p.hand_pose[:, h], p.betas[:, h])
    wrist = np.stack([p.wrist for p in preds])  # (V, F, 2, 3)
    return {
        "ref_frame": take.ref_frame,
        "time_ref": take.time_ref,
        "camera_names": np.array(take.cameras),
        "video_frame": take.frames,
        "views": np.array([p.cameras for p in preds], np.int64),
        "joints": rel + wrist[..., None, :],
        "joints_rel": rel,
        "gt_joints": gt["label_joints"],
        "view_ok": take.views["view_ok"].numpy(),
        "hand_seg_px": take.views["hand_seg_px"].numpy(),
    }


def per_clip(frames: pd.DataFrame, clip_s: float = 1.0) -> pd.DataFrame:
    """Means of :data:`METRICS` over non-overlapping ``clip_s`` windows of each take (both hands)."""
    if clip_s <= 0:
        raise ValueError(f"clip_s: expected > 0, got {clip_s}")
    f = frames.copy()
    f["clip"] = ((f["time_ref"] - f.groupby("take")["time_ref"].transform("min")) // clip_s).astype(int)
    g = f.groupby(["take", "clip"], sort=True)
    out = g[list(METRICS)].mean()
    out["n"] = g.size()
    out["distance_m"] = g["distance_m"].mean()
    return out.reset_index()


def summarize(
    frames: pd.DataFrame, clips: pd.DataFrame, per_camera: pd.DataFrame | None = None
) -> dict[str, float | int]:
    """The flat metrics dict every model's metrics file holds (see the module docstring); the
    distance bins' keys from ``per_camera`` (:func:`evaluate_predictions`), else from ``frames``."""

    def stat(v: np.ndarray, fn) -> float | None:  # None (JSON null) where there is nothing to average
        v = v[np.isfinite(v)]
        return float(fn(v)) if len(v) else None

    out: dict[str, float | int | None] = {
        "n_samples": int(len(frames)),
        "n_clips": int(len(clips)),
        "wrist_share": float(np.isfinite(frames["wrist_mm"].to_numpy(float)).mean()) if len(frames) else None,
    }
    for m in METRICS:
        v = frames[m].to_numpy(float)
        out[m], out[f"{m}_std"], out[f"{m}_median"] = stat(v, np.mean), stat(v, np.std), stat(v, np.median)
    binned = frames if per_camera is None else per_camera
    for name, _, _ in DISTANCE_BINS:
        sel = (binned["bin"] == name).to_numpy()
        out[f"n_{name}"] = int(sel.sum())
        for m in ("pa_mpjpe_mm", "joint_angle_deg"):
            out[f"{m}_{name}"] = stat(binned[m].to_numpy(float)[sel], np.mean)
    return out


def write_evaluation(
    name: str,
    frames: pd.DataFrame,
    clip_s: float,
    eval_dir: Path,
    metrics_path: Path,
    records: dict[str, dict[str, np.ndarray]] | None = None,
    *,
    per_camera: pd.DataFrame | None = None,
) -> dict:
    """Write ``eval_dir`` (per_frame / per_clip Parquet, per_camera with ``per_camera``,
    ``predictions/<take>.npz`` from ``records``; atomically) and the metrics JSON."""
    clips = per_clip(frames, clip_s)
    summary = {"model": name, **summarize(frames, clips, per_camera)}
    with atomic_dir(eval_dir) as tmp:
        frames.to_parquet(tmp / "per_frame.parquet", index=False)
        clips.to_parquet(tmp / "per_clip.parquet", index=False)
        if per_camera is not None:
            per_camera.to_parquet(tmp / "per_camera.parquet", index=False)
        if records:
            (tmp / "predictions").mkdir()
            for take, arrays in records.items():
                np.savez_compressed(tmp / "predictions" / f"{take}.npz", **arrays)
    write_json_atomic(metrics_path, {k: v for k, v in summary.items() if k != "model"}, allow_nan=False)
    return summary


def evaluate_checkpoint(
    name: str,
    checkpoint: Path,
    tokens_dir: Path,
    split: str,
    rooms: tuple[str, ...] | None,
    n_cameras: int,
    clip_s: float,
    truth_dir: Path,
    sync_dir: Path,
    captures_dir: Path,
    eval_dir: Path,
    metrics_path: Path,
    *,
    hand_model: HandModel = HandModel(),
) -> dict:
    """Score any trained model on the ``split`` tokens (``rooms`` only; None: all) as ``name``
    (:func:`evaluate_predictions`, ``hand_model`` the model of its labels' θ/β); returns the summary."""
    from reach.tokens.dataset import load_tokens

    takes = load_tokens(tokens_dir, (split,), rooms)
    preds, by_camera = checkpoint_predictions(checkpoint, takes, n_cameras)
    return evaluate_predictions(
        name,
        preds,
        by_camera,
        takes,
        truth_dir,
        sync_dir,
        captures_dir,
        clip_s,
        eval_dir,
        metrics_path,
        hand_model=hand_model,
    )
