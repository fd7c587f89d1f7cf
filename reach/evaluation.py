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
* distance bins (paper: Near < 4 m, Medium 4–8 m, Distant > 8 m) by the mean distance from the
  hand (truth wrist) to the cameras the model looked at.

Single-view models (the baselines, the ``no_multiview`` ablation: trained with N = 1) are run on
each of the evaluation cameras separately; their per-sample errors are averaged over the views
(:func:`score_views`).

Per-clip means (non-overlapping ``clip_s`` windows of each take) are what significance tests
use; ``pipeline/eval/<model>/{per_frame,per_clip}.parquet`` keep both, and
``predictions/<take>.npz`` the estimates themselves (:func:`prediction_record`: world joints per
view set, the truth, which cameras and video frames) for the report's figures. The summary (flat keys,
identical for every model) goes to ``reports/metrics/<model>.json``: each metric's mean over
samples (where it is defined: ``wrist_share`` says for how many samples the model placed the
wrist at all), ``<metric>_std``, ``<metric>_<bin>`` and counts.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from reach import metrics as M
from reach.annotate.sync import read_time_model
from reach.body.hand import HandLayer, build_reach_hand
from reach.geometry.rotations import axis_angle_to_matrix, chordal_l2_mean, matrix_to_axis_angle
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import load_capture
from reach.io.shards import read_arrays
from reach.models.reach_net import ReachNet, world_wrists
from reach.tokens.build import SIDES, labels_from_truth
from reach.tokens.dataset import TakeTokens, label_means, take_batch

DISTANCE_BINS = (("near", 0.0, 4.0), ("medium", 4.0, 8.0), ("distant", 8.0, np.inf))
METRICS = ("pa_mpjpe_mm", "joint_angle_deg", "mpjpe_mm", "global_orient_deg", "wrist_mm", "accel_mm_s2")


@dataclass
class Predictions:
    """One take's estimates per reference frame ``(F, 2, …)`` (hand 0 left, 1 right):
    ``hand_pose (F,2,45)``, ``betas (F,2,k)``, ``O_world (F,2,3,3)``, ``wrist (F,2,3)`` m world,
    ``cameras`` the camera indices the model used (for the distance bins), and for models that
    have one ``confidence (F,2)`` in [0, 1] (REACH-Net: mean σ(c_n) over the views that see the
    person)."""

    hand_pose: np.ndarray
    betas: np.ndarray
    O_world: np.ndarray
    wrist: np.ndarray
    cameras: list[int] = field(default_factory=list)
    confidence: np.ndarray | None = None


def eval_cameras(take: TakeTokens, n_cameras: int) -> np.ndarray:
    """The cameras a multiview model sees on a test take: the ``n_cameras`` that see the person
    (body backend) in the most frames, ties broken by camera id; all if the take has fewer.
    Chosen from the model's inputs only, and the same for every model. Returned in id order."""
    seen = take.views["view_ok"].float().sum(0).numpy()  # (C,)
    order = sorted(range(len(take.cameras)), key=lambda c: (-seen[c], c))
    return np.sort(np.array(order[:n_cameras], np.int64))


@torch.no_grad()
def predict_reach_net(model: ReachNet, take: TakeTokens, cameras: np.ndarray) -> Predictions:
    """REACH-Net (or any model with its output contract: the baselines) run autoregressively over
    the whole take with ``cameras``."""
    model.eval()
    batch = take_batch(take, np.arange(take.n_frames), cameras)
    out, _ = model(batch)
    wrist = world_wrists(out, batch)
    ok = batch["view_ok"][0][..., None]  # (F, N, 1)
    conf = (torch.sigmoid(out["conf_logit"][0]) * ok).sum(1) / ok.sum(1).clamp_min(1)
    return Predictions(
        hand_pose=out["hand_pose"][0].double().numpy(),
        betas=out["betas"][0].double().numpy(),
        O_world=out["O_world"][0].double().numpy(),
        wrist=wrist[0].double().numpy(),
        cameras=[int(c) for c in cameras],
        confidence=conf.double().numpy(),
    )


def predict_views(model, take: TakeTokens, cameras: np.ndarray, single_view: bool) -> list[Predictions]:
    """A multiview model's one prediction with ``cameras``, or a single-view model's one per camera."""
    if single_view:
        return [predict_reach_net(model, take, np.array([c])) for c in cameras]
    return [predict_reach_net(model, take, cameras)]


def checkpoint_predictions(checkpoint: Path, takes: list[TakeTokens], n_cameras: int) -> list[list[Predictions]]:
    """Any trained model's predictions on ``takes`` (:func:`predict_views`; single-view if it
    was trained with N = 1). ``CheckpointError`` naming the file on a bad checkpoint or one
    trained on other input widths than the tokens hold."""
    from reach.models.registry import check_input_dims, load_model, token_dims

    net, _, meta = load_model(checkpoint)
    check_input_dims(net.cfg, token_dims(takes[0]), checkpoint, "the tokens were made with other perception backbones")
    single = int(meta.get("settings", {}).get("cameras", n_cameras)) == 1
    return [predict_views(net, t, eval_cameras(t, n_cameras), single) for t in takes]


def evaluate_predictions(
    name: str,
    preds: list[list[Predictions]],
    takes: list[TakeTokens],
    truth_dir: Path,
    sync_dir: Path,
    captures_dir: Path,
    clip_s: float,
    eval_dir: Path,
    metrics_path: Path,
) -> dict:
    """Score every take's predictions and write ``eval_dir`` and the metrics (:func:`write_evaluation`)."""
    frames = pd.concat(
        [score_views(p, t, truth_dir, sync_dir, captures_dir) for p, t in zip(preds, takes)], ignore_index=True
    )
    records = {t.take: prediction_record(p, t, truth_dir, sync_dir, captures_dir) for p, t in zip(preds, takes)}
    return write_evaluation(name, frames, clip_s, eval_dir, metrics_path, records)


def mean_pose_model(train: list[TakeTokens]) -> dict[str, np.ndarray]:
    """The trivial predictor: per hand the training labels' mean θ, β and chordal-mean world
    orientation ``{"hand_pose": (2,45), "betas": (2,k), "O_world": (2,3,3)}``."""
    pose, betas = label_means(train)
    valid = torch.cat([t.labels["label_valid"] for t in train]).bool()
    orient = axis_angle_to_matrix(torch.cat([t.labels["label_global_orient"] for t in train]).double())
    O = torch.stack([chordal_l2_mean(orient[valid[:, h], h]) for h in range(2)])
    return {"hand_pose": pose.numpy(), "betas": betas.numpy(), "O_world": O.numpy()}


def predict_mean_pose(mean: dict[str, np.ndarray], take: TakeTokens, ann_dir: Path, n_cameras: int) -> Predictions:
    """The mean pose placed at the hand keypoints of the take (``reach annotate-hands``).
    It looks at no camera; its distance bins are those of the ``n_cameras`` the other models are
    scored from (:func:`eval_cameras`), so that every model's bins hold the same samples."""
    J = read_arrays(ann_dir / take.take / "hands", columns=["ref_frame", "left_hand_keypoint", "right_hand_keypoint"])
    lookup = {int(k): i for i, k in enumerate(J["ref_frame"])}
    rows = np.array([lookup.get(int(k), -1) for k in take.ref_frame])
    wrist = np.full((take.n_frames, 2, 3), np.nan)
    for h, s in enumerate(SIDES):
        wrist[rows >= 0, h] = J[f"{s}_hand_keypoint"][rows[rows >= 0]]
    F = take.n_frames
    return Predictions(
        hand_pose=np.broadcast_to(mean["hand_pose"], (F, 2, 45)).copy(),
        betas=np.broadcast_to(mean["betas"], (F, *mean["betas"].shape)).copy(),
        O_world=np.broadcast_to(mean["O_world"], (F, 2, 3, 3)).copy(),
        wrist=wrist,
        cameras=eval_cameras(take, n_cameras).tolist(),
    )


def root_relative_joints(layer: HandLayer, O_world: np.ndarray, pose: np.ndarray, betas: np.ndarray) -> np.ndarray:
    """Root-relative joints ``(F, 21, 3)`` with the world orientation ``O_world (F, 3, 3)``."""
    with torch.no_grad():
        j = layer(
            matrix_to_axis_angle(torch.as_tensor(O_world)),
            torch.as_tensor(pose),
            torch.as_tensor(betas[:, : layer.num_betas]),
        ).joints.numpy()
    return j - j[:, :1]


@functools.lru_cache(maxsize=64)
def subject_hand_layers(captures_dir: Path, take: str) -> tuple[HandLayer, HandLayer]:
    """The (left, right) hand layers of the take's subject (float64, flat-hand-mean), from its
    ``subject.json`` hand size (the videos are not probed); cached per take."""
    subject = load_capture(captures_dir / take, check_videos=False).subject
    return tuple(
        HandLayer(
            build_reach_hand(side, subject.hand_length_m, subject.hand_width_m),
            flat_hand_mean=True,
            dtype=torch.float64,
        )
        for side in SIDES
    )


def score_take(
    pred: Predictions, take: TakeTokens, truth_dir: Path, sync_dir: Path, captures_dir: Path
) -> pd.DataFrame:
    """Per (reference frame, hand) metrics of one take (columns: take, subject, room, ref_frame,
    time_ref, hand, distance_m, bin, and :data:`METRICS`)."""
    reference = read_time_model(sync_dir, take.take)["reference"]
    gt = labels_from_truth(truth_dir, take.take, reference, take.time_ref)
    layers = subject_hand_layers(captures_dir, take.take)
    centres = np.stack(
        [
            -(take.views["cam_R"][0, c].double().numpy().T @ take.views["cam_t"][0, c].double().numpy())
            for c in pred.cameras
        ]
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
    preds: list[Predictions], take: TakeTokens, truth_dir: Path, sync_dir: Path, captures_dir: Path
) -> pd.DataFrame:
    """:func:`score_take` of each prediction, averaged per (reference frame, hand) over the views
    (one prediction: unchanged); the distance is then the mean over all the views' cameras."""
    parts = [score_take(p, take, truth_dir, sync_dir, captures_dir) for p in preds]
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
    preds: list[Predictions], take: TakeTokens, truth_dir: Path, sync_dir: Path, captures_dir: Path
) -> dict[str, np.ndarray]:
    """The arrays of ``predictions/<take>.npz``: ``ref_frame (F,)``, ``time_ref (F,)``,
    ``camera_names (C,)``, ``video_frame (F, C)``, ``views (V, n)`` camera indices of each
    prediction, ``joints`` / ``joints_rel (V, F, 2, 21, 3)`` world m (NaN where no wrist),
    ``gt_joints (F, 2, 21, 3)``, ``view_ok (F, C)``, ``hand_seg_px (F, C, 2)``."""
    reference = read_time_model(sync_dir, take.take)["reference"]
    gt = labels_from_truth(truth_dir, take.take, reference, take.time_ref)
    rel = np.zeros((len(preds), take.n_frames, 2, 21, 3))
    for h, layer in enumerate(subject_hand_layers(captures_dir, take.take)):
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


def summarize(frames: pd.DataFrame, clips: pd.DataFrame) -> dict[str, float | int]:
    """The flat metrics dict every model's metrics file holds (see the module docstring)."""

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
        out[m], out[f"{m}_std"] = stat(v, np.mean), stat(v, np.std)
    for name, _, _ in DISTANCE_BINS:
        sel = (frames["bin"] == name).to_numpy()
        out[f"n_{name}"] = int(sel.sum())
        for m in ("pa_mpjpe_mm", "joint_angle_deg"):
            out[f"{m}_{name}"] = stat(frames[m].to_numpy(float)[sel], np.mean)
    return out


def write_evaluation(
    name: str,
    frames: pd.DataFrame,
    clip_s: float,
    eval_dir: Path,
    metrics_path: Path,
    records: dict[str, dict[str, np.ndarray]] | None = None,
) -> dict:
    """Write ``eval_dir`` (per_frame / per_clip Parquet, ``predictions/<take>.npz`` from
    ``records``; atomically) and the metrics JSON."""
    clips = per_clip(frames, clip_s)
    summary = {"model": name, **summarize(frames, clips)}
    with atomic_dir(eval_dir) as tmp:
        frames.to_parquet(tmp / "per_frame.parquet", index=False)
        clips.to_parquet(tmp / "per_clip.parquet", index=False)
        if records:
            (tmp / "predictions").mkdir()
            for take, arrays in records.items():
                np.savez_compressed(tmp / "predictions" / f"{take}.npz", **arrays)
    write_json_atomic(metrics_path, {k: v for k, v in summary.items() if k != "model"}, allow_nan=False)
    return summary
