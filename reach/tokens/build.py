"""The per-view inputs of REACH-Net's tokens (``reach tokens``, :mod:`reach.stages.tokens`).

One row per (take, reference frame at ``stride``, room camera), for the room camera's frame that
``reach sync`` maps to that reference frame (paper, "Hand and Body Coordination")::

    take, subject, room, camera (str); ref_frame, frame (int64; frame -1: the camera has no frame
        there); time_ref (float64, s, reference clock)
    view_ok bool                      a person was found in that frame (body2d)
    body_roi (17, C) float32          the body feature map ROI-aligned at the 17 keypoints
    body_kp (17, 3) float32           keypoints relative to the person box: ((x, y) − box centre)
                                      / box height, and the keypoint confidence
    hand_feat (2, F) float32          hand features (left, right) of the hand-regressor backbone
    hand_crop (2, S, S, 3) uint8      the hand crops themselves (BGR), resampled to ``crop_px``:
                                      the image input of the single-view baselines
    hand_center_px (2, 2) float64     the hand crops' centres (left, right), image px
    crop_side_px float64              their side: half the person's height from the keypoints
    crop_angle float64                the angle that side subtends at the crop centre (rad)
    ray (2, 3) float64                unit rays (world) from the camera to the hand crop centres
    cam_R (3, 3), cam_t (3,) float64  the camera's cam_from_world rotation and translation (m)
    wrist_conf (2,) float32           the body backend's wrist confidences (target of L_C)
    hand_seg_px (2,) float32          visible hand area in the segmentation (image px²)
    distance_m (2,) float64           camera-to-wrist distance of the label (NaN: no label)
    label_valid (2,) bool             the hand has a label at this reference frame
    label_global_orient (2, 3)        world axis-angle; label_hand_pose (2, 45) flat-hand-mean
    label_betas (2, 10); label_joints (2, 21, 3) world m, canonical order (wrist = joint 0)

Choices where the paper is silent (documented once here):

* the hand crop is centred ``reach.body.coco.HAND_CENTRE_RATIO`` of the forearm beyond the
  wrist keypoint (``wrist + r · (wrist − elbow)``; the hand's centre, not its wrist) and resampled through a
  virtual camera like the chest crops (:func:`reach.perception.crops.room_hand_view`);
* ROI-align samples a one-cell box around each keypoint with 2 × 2 bilinear points;
* "person height from the keypoints" is the vertical extent of the confident keypoints.

Layout: ``<out>/<split>/<room>/`` one shard directory per split (by subject, ``reach.split``) and
room, and ``<out>/manifest.json`` (label source, dims, counts). Labels come from
``pipeline/annotations`` (``labels: annotations``) or the twin's truth (``labels: truth``).
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from reach.body.coco import MIRROR, WRIST, hand_centres
from reach.body.sides import room_sides
from reach.geometry.robust_triangulation import DEFAULT_TAU_M
from reach.io.capture import WORLD_UP
from reach.io.video import read_frames
from reach.perception import body_model as bm
from reach.perception import hand_regressor as hr
from reach.perception.crops import make_crops, room_hand_view
from reach.perception.features import BodyFeatureBackend

SIDES = ("left", "right")


def roi_align(features: torch.Tensor, xy_crop: torch.Tensor, stride: int) -> torch.Tensor:
    """Mean of 2 × 2 bilinear samples of a one-cell box around each point.

    Args:
        features: ``(B, C, h, w)`` feature maps of crops, one cell = ``stride`` crop px.
        xy_crop: ``(B, K, 2)`` points in crop px (pixel centres at integers).
    Returns:
        ``(B, K, C)``; points outside the map read zeros.
    """
    if features.ndim != 4 or xy_crop.ndim != 3 or xy_crop.shape[-1] != 2 or len(features) != len(xy_crop):
        raise ValueError(
            f"roi_align: expected (B, C, h, w) and (B, K, 2), got {tuple(features.shape)}, {tuple(xy_crop.shape)}"
        )
    h, w = features.shape[-2:]
    cell = (xy_crop + 0.5) / stride  # in cells, 0 = the map's left/top edge
    offs = torch.tensor([[-0.25, -0.25], [0.25, -0.25], [-0.25, 0.25], [0.25, 0.25]], dtype=cell.dtype)
    pts = cell[:, :, None, :] + offs  # (B, K, 4, 2)
    grid = torch.stack([pts[..., 0] / w * 2 - 1, pts[..., 1] / h * 2 - 1], -1)
    out = F.grid_sample(features, grid.to(features.dtype), mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.mean(-1).permute(0, 2, 1)  # (B, K, C)


def person_height_px(keypoints: np.ndarray, conf_min: float) -> np.ndarray:
    """``(B,)`` vertical extent (px) of the keypoints ``(B, 17, 3)`` above ``conf_min`` (NaN if < 4)."""
    ok = (keypoints[..., 2] >= conf_min) & np.isfinite(keypoints[..., 1])
    y = np.where(ok, keypoints[..., 1], np.nan)
    with np.errstate(invalid="ignore"):
        h = np.nanmax(np.where(ok.any(1, keepdims=True), y, 0), 1) - np.nanmin(
            np.where(ok.any(1, keepdims=True), y, 0), 1
        )
    return np.where(ok.sum(1) >= 4, h, np.nan)


def view_inputs(
    frames: np.ndarray,
    keypoints: np.ndarray,
    regions: np.ndarray,
    camera,
    features: BodyFeatureBackend,
    regressor: hr.HandRegressor,
    conf_min: float,
    crop_px: int = 64,
    hand_boxes: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The image-derived token columns of one camera's frames.

    Args:
        frames: ``(B, H, W, 3)`` BGR uint8 frames of ``camera`` (a PinholeCamera with its pose).
        keypoints: ``(B, 17, 3)`` body keypoints (px, conf; NaN x/y: no person), from ``body2d``.
        regions: ``(B, 4)`` the body model's crop regions (image px) of those keypoints.
        features: the ``body_features`` backend whose map of each region is ROI-aligned at the
            keypoints (``body_roi``, ``features.channels`` wide).
        crop_px: side of the stored ``hand_crop`` images.
        hand_boxes: ``(B, 2, 3)`` hand crops (centre x, y, side; image px) given by the caller
            instead of the keypoint rule (datasets that come with hand boxes, e.g. ARCTIC's
            protocol; both crops take the larger side, a view has one crop angle); a view is then
            usable where both boxes are finite, and the body inputs are zeros where there is no
            person.
    Returns:
        ``view_ok, body_roi, body_kp, hand_feat, hand_crop, hand_center_px, crop_side_px,
        crop_angle, ray, wrist_conf`` as in the module docstring (zeros / NaN where ``view_ok``
        is False).
    """
    B = len(frames)
    height = person_height_px(keypoints, conf_min)
    person = np.isfinite(regions).all(1) & np.isfinite(height) & (height > 1)
    if hand_boxes is None:
        centres, sides = hand_centres(keypoints), np.repeat(height[:, None] / 2, 2, 1)
        ok = person & np.isfinite(centres).all((1, 2))
    else:
        hb = np.asarray(hand_boxes, float)
        if hb.shape != (B, 2, 3):
            raise ValueError(f"hand_boxes: expected ({B}, 2, 3), got {hb.shape}")
        centres = hb[..., :2]
        sides = np.repeat(np.max(hb[..., 2], 1, keepdims=True), 2, 1)  # one crop angle per view
        ok = np.isfinite(hb).all((1, 2)) & (sides > 1).all(1)
    ok &= ((centres >= 0) & (centres < [camera.width, camera.height])).all((1, 2))
    F_h = regressor.cfg.feature_dim
    out = {
        "view_ok": ok,
        "body_roi": np.zeros((B, 17, features.channels), np.float32),
        "body_kp": np.zeros((B, 17, 3), np.float32),
        "hand_feat": np.zeros((B, 2, F_h), np.float32),
        "hand_crop": np.zeros((B, 2, crop_px, crop_px, 3), np.uint8),
        "hand_center_px": np.where(ok[:, None, None], centres, np.nan),
        "crop_side_px": np.where(ok, sides[:, 0], np.nan),
        "crop_angle": np.full(B, np.nan),
        "ray": np.full((B, 2, 3), np.nan),
        "wrist_conf": np.stack([keypoints[:, WRIST[s], 2] for s in SIDES], 1).astype(np.float32),
    }
    idx = np.flatnonzero(ok)
    if not len(idx):
        return out
    with_body = idx[person[idx]]
    if len(with_body):
        hw = features.crop_hw
        crops = np.concatenate([bm.person_crops(frames[i], regions[i][None], hw) for i in with_body])
        feats = torch.cat([features(crops[i : i + 64]) for i in range(0, len(crops), 64)])
        xy_crop = np.stack([bm.image_to_crop(regions[i], hw, keypoints[i, :, :2]) for i in with_body])
        stride = hw[0] // feats.shape[-2]
        out["body_roi"][with_body] = roi_align(feats, torch.as_tensor(xy_crop, dtype=torch.float32), stride).numpy()
        kp = keypoints[with_body]
        lo, hi = np.nanmin(kp[..., :2], 1), np.nanmax(kp[..., :2], 1)
        box_h = np.maximum(hi[:, 1] - lo[:, 1], 1.0)[:, None]
        out["body_kp"][with_body, :, :2] = (kp[..., :2] - (lo + hi)[:, None] / 2) / box_h[..., None]
        out["body_kp"][with_body, :, 2] = kp[..., 2]
    size = regressor.cfg.input_size
    views, owner = [], []
    for i in idx:
        for h in range(2):
            views.append(room_hand_view(camera, centres[i, h], sides[i, h], size))
            owner.append((i, h))
    crops = np.concatenate([make_crops(frames[i], camera, views[2 * k : 2 * k + 2]) for k, i in enumerate(idx)])
    is_left = np.array([h == 0 for _, h in owner])
    feat = hr.predict(regressor, crops, is_left)["features"]
    R_wc = np.asarray(camera.R).T
    for (i, h), v, f, c in zip(owner, views, feat, crops):
        out["hand_feat"][i, h] = f
        out["hand_crop"][i, h] = cv2.resize(c, (crop_px, crop_px), interpolation=cv2.INTER_AREA)
        d = R_wc @ v.R.T @ np.array([0.0, 0.0, 1.0])  # the crop's optical axis, world
        out["ray"][i, h] = d / np.linalg.norm(d)
        out["crop_angle"][i] = 2 * np.arctan(v.size / 2 / v.K[0, 0])
    return out


def reference_frames(model: dict, table: dict[str, np.ndarray], stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``stride``-th reference frame of a synchronised take and its reference time (s)."""
    sel = table["camera"] == model["reference"]
    order = np.argsort(table["ref_frame"][sel])
    return table["ref_frame"][sel][order][::stride], table["time_ref"][sel][order][::stride]


def take_views(
    cap,
    model: dict,
    table: dict[str, np.ndarray],
    ref_frames: np.ndarray,
    body2d: dict,
    features: BodyFeatureBackend,
    regressor: hr.HandRegressor,
    conf_min: float,
    crop_px: int = 64,
    sides: str = "room",
) -> list[dict[str, np.ndarray]]:
    """The label-free token columns of one take, one dict per synchronised room camera (rows:
    ``ref_frames``): ids, ``frame``, :func:`view_inputs`, ``cam_R``, ``cam_t``, ``hand_seg_px``.

    ``sides``: ``detected`` keeps each view's left and right as the body backend named them;
    ``room`` trades them where :func:`reach.body.sides.room_sides` says, from these
    room views alone (what a test capture has), before the hand crops are cut, so that a token's
    left hand is the person's left hand in every view."""
    if sides not in ("detected", "room"):
        raise ValueError(f"sides: expected 'detected' or 'room', got {sides!r}")
    take = cap.take.take_id
    in_take = body2d["take"] == take
    cams, per_cam = [], []
    for cam_id in cap.room_camera_ids:
        if model["cameras"].get(cam_id, {}).get("status") != "ok":
            continue
        cam = cap.room_camera(cam_id)
        s = table["camera"] == cam_id
        lookup = dict(zip(table["ref_frame"][s].tolist(), table["frame"][s].tolist()))
        frames = np.array([lookup.get(int(k), -1) for k in ref_frames], np.int64)
        b_sel = np.flatnonzero(in_take & (body2d["camera"] == cam_id))
        b_row = dict(zip(body2d["frame"][b_sel].tolist(), b_sel.tolist()))
        have = np.array([f >= 0 and int(f) in b_row for f in frames])
        n = len(frames)
        kp = np.full((n, 17, 3), np.nan)
        kp[..., 2] = 0.0
        regions = np.full((n, 4), np.nan)
        seg_px = np.zeros((n, 2), np.float32)
        if have.any():
            bi = np.array([b_row[int(f)] for f in frames[have]])
            kp[have] = body2d["keypoints"][bi]
            regions[have] = body2d["region"][bi]
            seg_px[have] = np.stack([body2d[f"{sd}_hand_px"][bi] for sd in SIDES], 1)
        cams.append(cam)
        per_cam.append({"camera": cam_id, "frame": frames, "have": have, "kp": kp, "regions": regions, "seg": seg_px})
    if sides == "room" and per_cam:
        trade = view_sides(cams, [p["kp"] for p in per_cam], conf_min)
        for p, t in zip(per_cam, trade.T):
            p["kp"][t] = p["kp"][t][:, list(MIRROR)]
            p["seg"][t] = p["seg"][t][:, ::-1]
    out = []
    for cam, p in zip(cams, per_cam):
        n, have = len(p["frame"]), p["have"]
        images = np.zeros((n, cam.height, cam.width, 3), np.uint8)
        if have.any():
            images[have] = read_frames(cap.room_videos[p["camera"]], p["frame"][have])
        v = view_inputs(images, p["kp"], p["regions"], cam, features, regressor, conf_min, crop_px)
        out.append(
            {
                "take": np.full(n, take),
                "subject": np.full(n, cap.take.subject_id),
                "room": np.full(n, cap.take.room_id),
                "camera": np.full(n, p["camera"]),
                "ref_frame": ref_frames.astype(np.int64),
                "frame": p["frame"],
                **v,
                "cam_R": np.broadcast_to(np.asarray(cam.R, float), (n, 3, 3)).copy(),
                "cam_t": np.broadcast_to(np.asarray(cam.t, float), (n, 3)).copy(),
                "hand_seg_px": p["seg"],
            }
        )
    return out


def view_sides(cameras: list, keypoints: list[np.ndarray], conf_min: float) -> np.ndarray:
    """``(F, C)`` bool: the views whose left and right to trade (:func:`reach.body.sides.room_sides`),
    from ``keypoints`` ``(F, 17, 3)`` per camera of ``cameras`` at the same F consecutive
    reference frames (NaN: no person); keypoints under ``conf_min`` do not count."""
    origins, dirs, weights = [], [], []
    for cam, kp in zip(cameras, keypoints):
        o, d = cam.pixel_rays_world(np.nan_to_num(kp[..., :2]))
        present = np.isfinite(kp[..., :2]).all(-1) & np.isfinite(d).all(-1) & (kp[..., 2] >= conf_min)
        origins.append(np.broadcast_to(o, d.shape))
        dirs.append(np.where(present[..., None], d, 0.0))
        weights.append(np.where(present, kp[..., 2], 0.0))
    return room_sides(np.stack(origins, 2), np.stack(dirs, 2), np.stack(weights, 2), WORLD_UP, tau_m=DEFAULT_TAU_M)
