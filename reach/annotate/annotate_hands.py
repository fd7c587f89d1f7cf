"""MANO hands in world coordinates for every reference frame — the
label set REACH-Net trains on (paper, "Automatic Data Annotation").

Per chest camera frame: the ``hand_detector`` backend boxes each hand in the fisheye image (the
default on the raw frame, ``mediapipe`` on virtual perspective views of it);
a virtual pinhole camera ``R^C`` aimed at the box centre with the FoV of the box's longer side
gives an undistorted crop (:func:`reach.perception.crops.chest_hand_view`); the ``hand_regressor``
backend estimates θ, β and the orientation ``O`` in the crop (left hands mirrored in and out);
the orientation in the world is ``O^W = R_cwᵀ · R^Cᵀ · O`` with the chest pose ``R_cw``
(cam_from_world, ``pipeline/chest_pose``).

Per reference frame (``pipeline/sync``) and side, the estimates of both chest cameras in the
frames nearest to it and their neighbours (±1 frame, half weight) are fused, weighted by the
detector score: orientations and per-joint rotations by the weighted chordal mean, β by the
weighted mean. θ/β are posed with the hand model the regressor's parameters are in
(:mod:`reach.body.hand_model`): the built-in hand sized to the subject's measured hand
(``hand_length_m`` / ``hand_width_m``; β0, the overall size, is set to 0), or MANO (HaMeR's
parameters; β keeps the size). The hand is placed with its
wrist at the hand keypoint on the triangulated forearm (``pipeline/triangulate``), at the one
ratio whose annotated meshes, over every take, best cover the room views' hand silhouettes
(``pipeline/body2d``; :mod:`reach.annotate.hand_keypoint`). So every take is fused first, the
ratio chosen from all of them, and then the hands are placed.

The labels' columns are those of :mod:`reach.artifacts.annotations`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from reach.annotate.hand_keypoint import room_silhouettes, silhouette_ious
from reach.artifacts.body2d import rows_by_camera
from reach.artifacts.chest_pose import read_chest_poses
from reach.artifacts.sync import camera_frames, frame_times_ref, read_frame_table, read_time_model
from reach.artifacts.triangulation import read_joints
from reach.body.coco import ELBOW, WRIST
from reach.body.hand_model import HandModel
from reach.geometry.rotations import axis_angle_to_matrix, chordal_l2_mean, matrix_to_axis_angle
from reach.io.capture import load_capture
from reach.io.video import iter_frames
from reach.params import AnnotateParams
from reach.perception import body_model as bm
from reach.perception import hand_regressor as hr
from reach.perception.crops import chest_hand_view, crop_to_camera_rotation, make_crops

SIDES = ("left", "right")


def chest_estimates(
    cap, side_cam: str, poses: dict, detector, regressor: hr.HandRegressor, opts: AnnotateParams
) -> dict[str, np.ndarray]:
    """Per frame of one chest camera (``"left"``/``"right"``) and hand: the world orientation,
    pose, betas and detector score. Returns arrays over frames ``(F, 2, ...)`` (hand axis in
    :data:`SIDES` order) with NaN / score 0 where the hand was not seen or the frame not posed.
    ``cap``: the take's :class:`reach.io.capture.Capture`."""
    cam = cap.chest_camera(side_cam, np.eye(3), np.zeros(3))
    size = regressor.cfg.input_size
    box_scale = opts.box_scale if regressor.box_scale is None else regressor.box_scale
    frames_out, O, pose, betas, score = [], [], [], [], []
    buf_idx, buf_img = [], []

    def flush():
        boxes, scores = detector(np.stack(buf_img), cam)
        for i, f in enumerate(buf_idx):
            row_O, row_p, row_b, row_s = (
                np.full((2, 3, 3), np.nan),
                np.full((2, 45), np.nan),
                np.full((2, 10), np.nan),
                np.zeros(2),
            )
            T = poses.get(f)
            if T is not None and np.isfinite(T).all():
                views, hands = [], []
                for h in range(2):
                    if scores[i, h] >= opts.score_min and np.isfinite(boxes[i, h]).all():
                        try:
                            views.append(chest_hand_view(cam, boxes[i, h], size, box_scale))
                            hands.append(h)
                        except ValueError:  # box centre outside the lens
                            pass
                if views:
                    crops = make_crops(buf_img[i], cam, views)
                    out = hr.predict(regressor, crops, np.array([h == 0 for h in hands]))
                    for k, (h, v) in enumerate(zip(hands, views)):
                        O_cam = crop_to_camera_rotation(v, out["global_orient"][k].astype(float))
                        row_O[h] = T[:3, :3].T @ O_cam
                        row_p[h], row_b[h], row_s[h] = out["hand_pose"][k], out["betas"][k], scores[i, h]
            frames_out.append(f)
            O.append(row_O)
            pose.append(row_p)
            betas.append(row_b)
            score.append(row_s)
        buf_idx.clear()
        buf_img.clear()

    for f, img in iter_frames(cap.chest_videos[side_cam]):
        buf_idx.append(f)
        buf_img.append(img)
        if len(buf_img) == opts.batch:
            flush()
    if buf_img:
        flush()
    return {
        "frame": np.asarray(frames_out, np.int64),
        "O": np.stack(O),
        "pose": np.stack(pose),
        "betas": np.stack(betas),
        "score": np.stack(score),
    }


def fuse(Os: np.ndarray, poses: np.ndarray, betas: np.ndarray, weights: np.ndarray):
    """Weighted fusion of ``n`` estimates: ``Os (n, 3, 3)``, ``poses (n, 45)`` axis-angle,
    ``betas (n, 10)``, ``weights (n,)`` > 0 → ``(O (3, 3), pose (45,), betas (10,))``."""
    w = torch.as_tensor(weights, dtype=torch.float64)
    O = chordal_l2_mean(torch.as_tensor(Os, dtype=torch.float64), w).numpy()
    R = axis_angle_to_matrix(torch.as_tensor(poses.reshape(-1, 15, 3), dtype=torch.float64))  # (n, 15, 3, 3)
    joints = chordal_l2_mean(R.transpose(0, 1), w)  # (15, 3, 3)
    pose = matrix_to_axis_angle(joints).reshape(45).numpy()
    return O, pose, (weights[:, None] * betas).sum(0) / weights.sum()


@dataclass
class FusedTake:
    """One take's fused chest-view estimates, before the hands are placed: the columns that do
    not depend on the hand keypoint, per side the wrist-origin joints ``(n, 21, 3)``, the
    triangulated elbow and wrist ``(n, 3)``, and the candidate ratios' silhouette IoUs ``(R, M)``."""

    take_id: str
    cols: dict[str, np.ndarray]
    joints: dict[str, np.ndarray]
    elbow: dict[str, np.ndarray]
    wrist: dict[str, np.ndarray]
    ious: dict[str, np.ndarray]


def fuse_take(
    capture_dir: Path,
    sync_dir: Path,
    chest_dir: Path,
    tri_dir: Path,
    body2d: dict,
    detector,
    regressor,
    opts: AnnotateParams,
    hand_model: HandModel,
) -> FusedTake:
    """Fuse one take's chest-view estimates per reference frame and hand, and score the candidate
    hand-keypoint ratios on its room views. ``body2d``: the body2d columns (``take``, ``camera``,
    ``frame``, ``region``, ``seg``) of every take; ``hand_model``: the model of the regressor's
    θ/β (:func:`reach.body.hand_model.labels_hand_model`)."""
    cap = load_capture(capture_dir)
    take = cap.take.take_id
    model = read_time_model(sync_dir, take)
    tri = read_joints(tri_dir, take)
    chest = read_chest_poses(chest_dir, take)
    t_ref = tri["time_ref"]
    period = 1.0 / float(model["fps"])
    est = {}
    for side_cam in SIDES:
        cam_id = f"chest_{side_cam}"
        if model["cameras"].get(cam_id, {}).get("status") != "ok":
            continue
        sel = chest["camera"] == side_cam
        confident = chest["marker_gap_s"][sel] <= opts.max_marker_gap_s  # SfM drifts away from the markers
        poses = {int(f): T for f, T in zip(chest["frame"][sel][confident], chest["cam_from_world"][sel][confident])}
        e = chest_estimates(cap, side_cam, poses, detector, regressor, opts)
        e["time"] = frame_times_ref(model, cam_id, e["frame"])
        e["posed"] = np.array([int(f) in poses and np.isfinite(poses[int(f)]).all() for f in e["frame"]])
        est[side_cam] = e
    layers = hand_model.layers((cap.subject.hand_length_m, cap.subject.hand_width_m), dtype=torch.float64)
    # the room views' hand silhouettes, for the hand keypoint's ratio
    table = read_frame_table(sync_dir, take)
    room = {c: cap.room_camera(c) for c in cap.room_camera_ids if model["cameras"].get(c, {}).get("status") == "ok"}
    room_frames = {c: camera_frames(table, c, tri["ref_frame"]) for c in room}
    by_cam = rows_by_camera(body2d, take)
    crop_hw = tuple(int(n) * bm.SEG_STRIDE for n in body2d["seg"].shape[1:3])
    n = len(t_ref)
    fused = FusedTake(take, {"ref_frame": tri["ref_frame"], "time_ref": t_ref}, {}, {}, {}, {})
    for h, side in enumerate(SIDES):
        elbow, wrist = tri["joints"][:, ELBOW[side]], tri["joints"][:, WRIST[side]]
        has_keypoint = np.isfinite(elbow).all(1) & np.isfinite(wrist).all(1)
        valid = np.zeros(n, bool)
        reason = np.full(n, "not_detected", dtype=object)
        O_w, pose, betas = np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 45)), np.zeros((n, 10))
        views, score = np.zeros(n, np.int64), np.zeros(n)
        for k, t in enumerate(t_ref):
            if not has_keypoint[k]:
                reason[k] = "no_hand_keypoint"
                continue
            items, any_posed = [], False
            for e in est.values():
                i = int(np.argmin(np.abs(e["time"] - t)))
                if abs(e["time"][i] - t) > period:
                    continue
                for j, w in ((i, 1.0), (i - 1, opts.neighbour_weight), (i + 1, opts.neighbour_weight)):
                    if 0 <= j < len(e["frame"]) and w > 0:
                        any_posed |= bool(e["posed"][j])
                        if e["score"][j, h] > 0:
                            items.append((e["O"][j, h], e["pose"][j, h], e["betas"][j, h], w * e["score"][j, h]))
            if not items:
                reason[k] = "not_detected" if any_posed or not est else "no_chest_pose"
                continue
            Os, ps, bs, ws = (np.stack(x) for x in zip(*items))
            O_w[k], pose[k], betas[k] = fuse(Os, ps, bs, ws)
            valid[k], reason[k], views[k], score[k] = True, "ok", len(items), float(np.mean(ws))
        if hand_model.sized_by_subject:
            betas[:, 0] = 0.0  # the size is the subject's measured hand, not β0
        with torch.no_grad():  # the annotated hand with its wrist at the origin
            out = layers[side](
                matrix_to_axis_angle(torch.as_tensor(O_w)), torch.as_tensor(pose), torch.as_tensor(betas)
            )
        mesh = out.vertices.numpy()
        usable = np.flatnonzero(valid)
        pick = (
            np.unique(usable[np.linspace(0, len(usable) - 1, min(len(usable), opts.ratio_frames)).round().astype(int)])
            if len(usable)
            else usable
        )
        silhouettes = [
            room_silhouettes(side, room, {c: int(f[k]) for c, f in room_frames.items()}, by_cam, crop_hw) for k in pick
        ]
        fused.ious[side] = silhouette_ious(elbow[pick], wrist[pick], mesh[pick], silhouettes, opts.ratios)
        fused.joints[side], fused.elbow[side], fused.wrist[side] = out.joints.numpy(), elbow, wrist
        fused.cols.update(
            {
                f"{side}_valid": valid,
                f"{side}_reason": reason.astype(str),
                f"{side}_global_orient": matrix_to_axis_angle(torch.as_tensor(O_w)).numpy(),
                f"{side}_hand_pose": pose,
                f"{side}_betas": betas,
                f"{side}_views": views,
                f"{side}_score": score,
            }
        )
    return fused


def place_hands(fused: FusedTake, ratio: float) -> dict[str, np.ndarray]:
    """The annotation rows of one take (columns as in the module docstring): its fused hands with
    their wrists at the hand keypoints of ``ratio``."""
    cols = dict(fused.cols)
    for side in SIDES:
        keypoint = fused.elbow[side] + ratio * (fused.wrist[side] - fused.elbow[side])  # NaN where either end failed
        joints = fused.joints[side] + np.nan_to_num(keypoint)[:, None]
        joints[~cols[f"{side}_valid"]] = np.nan
        cols.update(
            {
                f"{side}_transl": np.nan_to_num(keypoint, nan=0.0),
                f"{side}_joints": np.nan_to_num(joints, nan=0.0),
                f"{side}_hand_keypoint": keypoint,
            }
        )
    return cols
