"""Any trained model's predictions on a take's tokens, and the trivial mean pose — what the
evaluation scores and ``reach infer`` / the ARCTIC evaluation run (no truth is read here)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from reach.artifacts.annotations import read_hand_labels
from reach.body.hand import HandLayer
from reach.geometry.rotations import axis_angle_to_matrix, chordal_l2_mean, matrix_to_axis_angle
from reach.models.reach_net import ReachNet, world_wrists
from reach.tokens.build import SIDES
from reach.tokens.dataset import TakeTokens, label_means, take_batch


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
    return np.sort(np.array(_by_person_frames(take)[:n_cameras], np.int64))


def _by_person_frames(take: TakeTokens) -> list[int]:
    """The take's camera indices, those that see the person (body backend) in the most frames
    first, ties by camera id."""
    seen = take.views["view_ok"].float().sum(0).numpy()  # (C,)
    return sorted(range(len(take.cameras)), key=lambda c: (-seen[c], c))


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


def reference_views(take: TakeTokens, n_cameras: int) -> list[np.ndarray]:
    """The view sets of the distance breakdown: one per camera of the take, that camera first (a
    multiview model's reference camera) and then the ``n_cameras - 1`` others that see the
    person most (:func:`eval_cameras`' rule); all cameras where the take has fewer."""
    order = _by_person_frames(take)
    return [np.array([c, *[o for o in order if o != c][: n_cameras - 1]], np.int64) for c in range(len(order))]


def predict_views(model, take: TakeTokens, cameras: np.ndarray, single_view: bool) -> list[Predictions]:
    """A multiview model's one prediction with ``cameras``, or a single-view model's one per camera."""
    if single_view:
        return [predict_reach_net(model, take, np.array([c])) for c in cameras]
    return [predict_reach_net(model, take, cameras)]


def checkpoint_predictions(
    checkpoint: Path, takes: list[TakeTokens], n_cameras: int
) -> tuple[list[list[Predictions]], list[list[Predictions]]]:
    """Any trained model's predictions on ``takes``: per take, those of the headline
    (:func:`predict_views` with :func:`eval_cameras`; single-view if it was trained with N = 1)
    and those of the distance breakdown, one per camera (:func:`reference_views`; a single-view
    model sees that camera alone). ``CheckpointError`` naming the file on a bad checkpoint or one
    trained on other input widths than the tokens hold."""
    from reach.models.registry import check_input_dims, load_model, token_dims

    net, _, meta = load_model(checkpoint)
    check_input_dims(net.cfg, token_dims(takes[0]), checkpoint, "the tokens were made with other perception backbones")
    single = int(meta.get("settings", {}).get("cameras", n_cameras)) == 1
    headline = [predict_views(net, t, eval_cameras(t, n_cameras), single) for t in takes]
    by_camera = [
        [predict_reach_net(net, t, views[:1] if single else views) for views in reference_views(t, n_cameras)]
        for t in takes
    ]
    return headline, by_camera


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
    J = read_hand_labels(ann_dir, take.take, columns=["ref_frame", "left_hand_keypoint", "right_hand_keypoint"])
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
