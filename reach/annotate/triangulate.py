"""3D body keypoints and "hand keypoints" from the room views (paper,
appendix "Wrist Triangulation from Wall Cameras").

Per take, on the reference camera's frame grid (``pipeline/sync``):

1. each room camera's 2D keypoints (``pipeline/body2d``) are interpolated to the reference
   time, per keypoint, accounting for the rolling shutter (row ``y`` of frame ``k`` exposes at
   ``t_ref(k) + y / H · readout``); duplicated (dropped) frames are skipped;
2. left and right (``resolve_sides``): a 2D detector that sees the person from behind or from
   above names every left keypoint right in some frames of some views. Each camera's frames
   are first aligned to their predecessor (:func:`align_sides`, so interpolation never blends
   the two sides); per reference frame the views that disagree with the others are mirrored
   (:func:`reach.geometry.robust_triangulation.mirrored_views`); and the two labellings left
   are told apart by the chest cameras, which are worn upright (:func:`chest_left`);
3. undistorted rays → robust triangulation with camera selection
   (:func:`reach.geometry.robust_triangulation.triangulate_robust`), both the paper's
   pairwise-reliability rule and the consensus variant; ``method`` picks the one written as
   ``joints``, the other is kept for the accuracy report;
The hand keypoints on the forearms are placed later, once the hands are annotated: the ratio
is scored against the annotated hand mesh (:mod:`reach.annotate.hand_keypoint`).

The columns of a take are those of :mod:`reach.artifacts.triangulation`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from reach.artifacts.body2d import rows_by_camera
from reach.artifacts.chest_pose import read_chest_poses
from reach.artifacts.sync import frame_times_ref, read_frame_table, read_time_model
from reach.body.coco import MIRROR, left_axis
from reach.geometry.robust_triangulation import METHODS, mirror_views, mirrored_views, triangulate_robust
from reach.io.capture import load_capture
from reach.io.errors import CaptureError
from reach.params import TriangulateParams


def interpolate_keypoints(
    frames: np.ndarray,
    kp: np.ndarray,
    t_frame: np.ndarray,
    dropped: set[int],
    query: np.ndarray,
    height: int,
    readout_s: float,
) -> np.ndarray:
    """One camera's 2D keypoints at the reference times ``query (Q,)``.

    ``frames (F,)`` sorted frame indices with keypoints ``kp (F, K, 3)`` (x, y, conf) and start
    times ``t_frame (F,)`` on the reference clock. Returns ``(Q, K, 3)``: linear interpolation
    of x, y between the two frames bracketing each keypoint's capture time (start + y/H ·
    readout), conf = the smaller of the two; conf 0 (and NaN x, y) outside the video or next to
    a dropped frame.
    """
    keep = np.array([f not in dropped for f in frames], bool)
    frames, kp, t_frame = frames[keep], kp[keep], t_frame[keep]
    Q, K = len(query), kp.shape[1]
    out = np.zeros((Q, K, 3))
    out[..., :2] = np.nan
    if len(frames) < 2:
        return out
    for j in range(K):
        y = np.nan_to_num(kp[:, j, 1], nan=height / 2)
        t = t_frame + y / height * readout_s
        i1 = np.clip(np.searchsorted(t, query), 1, len(t) - 1)
        i0 = i1 - 1
        inside = (query >= t[0]) & (query <= t[-1]) & (frames[i1] - frames[i0] == 1)
        w = np.clip((query - t[i0]) / np.maximum(t[i1] - t[i0], 1e-9), 0, 1)[:, None]
        xy = (1 - w) * kp[i0, j, :2] + w * kp[i1, j, :2]
        conf = np.minimum(kp[i0, j, 2], kp[i1, j, 2])
        ok = inside & np.isfinite(xy).all(1)
        out[ok, j, :2] = xy[ok]
        out[ok, j, 2] = conf[ok]
    return out


def align_sides(kp: np.ndarray, mirror: Sequence[int]) -> np.ndarray:
    """One camera's keypoints ``(F, K, 3)`` (x, y, conf; consecutive frames) with each frame's
    left and right labels traded where that brings them closer to the frame before (after its
    own alignment): a detector's side flip between two frames would otherwise interpolate each
    keypoint between the person's two sides. Every left/right pair present in both frames votes
    for keeping or trading (the sum of its two distances); the majority trades, a tie keeps, so
    one wrong keypoint cannot. Which sides the aligned sequence names is settled later, across
    the views (:func:`mirrored_views`). ``mirror``: each keypoint's other-side twin."""
    left = np.array([j for j, m in enumerate(mirror) if j < m])
    right = np.asarray(mirror)[left]
    out = kp.copy()
    for f in range(1, len(out)):
        prev, cur = out[f - 1], out[f]
        both = (prev[left, 2] > 0) & (prev[right, 2] > 0) & (cur[left, 2] > 0) & (cur[right, 2] > 0)
        d = np.linalg.norm(cur[:, None, :2] - prev[None, :, :2], axis=-1)  # (K, K) px, current x previous
        keep = d[left, left] + d[right, right]
        trade = d[left, right] + d[right, left]
        if (trade < keep)[both].sum() > (keep < trade)[both].sum():
            out[f] = out[f, list(mirror)]
    return out


#: [s] a chest camera's pose tells the person's left at most this far from its frame (a person
#: turns well under 90 degrees in half a second)
CHEST_ANCHOR_S = 0.5


def chest_left(chest_dir: Path, take_id: str, time_model: dict, query: np.ndarray) -> np.ndarray:
    """``(Q, 3)`` unit direction to the person's left at reference times ``query (Q,)`` from the
    chest cameras' poses (``pipeline/chest_pose``): each synchronised chest camera's image -x
    axis in the world (a chest harness holds the cameras upright, image x to the wearer's right;
    unlike the optical axis, it stays level when the wearer bends over or the camera looks down at
    the hands), from its posed frame nearest in time within :data:`CHEST_ANCHOR_S`, summed over
    the cameras; NaN where neither has one."""
    poses = read_chest_poses(chest_dir, take_id)
    total = np.zeros((len(query), 3))
    for side in np.unique(poses["camera"]):
        cam_id = f"chest_{side}"
        if time_model["cameras"].get(cam_id, {}).get("status") != "ok":
            continue
        sel = (poses["camera"] == side) & np.isfinite(poses["cam_from_world"]).all((1, 2))
        if not sel.any():
            continue
        t = frame_times_ref(time_model, cam_id, poses["frame"][sel])
        left = -poses["cam_from_world"][sel, 0, :3]  # the camera's -x axis in world coordinates
        near = np.abs(t[None, :] - query[:, None])
        i = near.argmin(1)
        ok = near[np.arange(len(query)), i] <= CHEST_ANCHOR_S
        norm = np.linalg.norm(left[i], axis=1, keepdims=True)
        total += np.where(ok[:, None] & (norm > 0), left[i] / np.maximum(norm, 1e-12), 0.0)
    norm = np.linalg.norm(total, axis=1, keepdims=True)
    return np.where(norm > 0, total / np.maximum(norm, 1e-12), np.nan)


def triangulate_take(capture_dir: Path, sync_dir: Path, chest_dir: Path, body2d: dict, opts: TriangulateParams) -> dict:
    """Triangulate one take: the columns of its joints shard (module docstring). ``chest_dir``:
    ``pipeline/chest_pose``, which names the person's sides (``opts.resolve_sides``)."""
    cap = load_capture(capture_dir)
    take_id = cap.take.take_id
    model = read_time_model(sync_dir, take_id)
    table = read_frame_table(sync_dir, take_id)
    by_cam = rows_by_camera(body2d, take_id)
    ref = model["reference"]
    sel_ref = table["camera"] == ref
    t_ref = table["time_ref"][sel_ref][np.argsort(table["ref_frame"][sel_ref])]
    ref_frames = np.sort(table["ref_frame"][sel_ref])
    readout = {c: s["readout_s"] for s in model["sensors"].values() for c in s["cameras"]}
    cams = {c: cap.room_camera(c) for c in cap.room_camera_ids if model["cameras"].get(c, {}).get("status") == "ok"}
    if len(cams) < opts.min_views:
        raise CaptureError(
            sync_dir / take_id / "time_model.json",
            f"only {len(cams)} room cameras are synchronised; triangulation needs {opts.min_views} "
            "(triangulate.min_views)",
        )
    if not opts.rolling_shutter:
        readout = dict.fromkeys(readout, 0.0)
    query = t_ref + 0.5 * readout[ref]  # the middle row of each reference frame
    kps, origins, dirs = [], [], []
    for cam_id, cam in cams.items():
        rows = by_cam.get(cam_id)
        if rows is None:
            raise CaptureError(Path("body2d"), f"no rows for take {take_id}, camera {cam_id}")
        t_frame = frame_times_ref(model, cam_id, rows["frame"])
        detected = rows["keypoints"].astype(float)
        kp = interpolate_keypoints(
            rows["frame"],
            align_sides(detected, MIRROR) if opts.resolve_sides else detected,
            t_frame,
            set(model["cameras"][cam_id]["dropped_frames"]),
            query,
            cam.height,
            readout[cam_id],
        )
        kps.append(kp)
        o, d = cam.pixel_rays_world(np.nan_to_num(kp[..., :2]))
        origins.append(np.broadcast_to(o, d.shape))
        dirs.append(np.where(np.isfinite(kp[..., :1]), d, np.nan))
    kp = np.stack(kps, 2)  # (Q, K, C, 3)
    Q, K, C = kp.shape[:3]
    weights = np.where(kp[..., 2] >= opts.conf_min, kp[..., 2], 0.0)
    O, D = np.stack(origins, 2), np.stack(dirs, 2)
    mirrored = np.zeros((Q, C), bool)
    if opts.resolve_sides:
        mirrored = mirrored_views(O, D, weights, MIRROR, tau_m=opts.tau_m)
        O, D, weights = mirror_views(O, D, weights, mirrored, MIRROR)
    results = {
        m: triangulate_robust(
            O.reshape(Q * K, C, 3),
            D.reshape(Q * K, C, 3),
            weights.reshape(Q * K, C),
            method=m,
            tau_m=opts.tau_m,
            accept_m=opts.accept_m,
            min_views=opts.min_views,
        )
        for m in METHODS
    }
    main = results[opts.method]
    cols: dict[str, np.ndarray] = {
        "ref_frame": ref_frames.astype(np.int64),
        "time_ref": t_ref,
        "joint_ok": main.ok.reshape(Q, K),
        "joint_error_m": np.where(main.ok, main.error_m, np.nan).reshape(Q, K),
        "joint_views": main.n_views.reshape(Q, K).astype(np.int64),
    }
    for m, r in results.items():
        cols[f"joints_{m}"] = np.where(r.ok[:, None], r.points, np.nan).reshape(Q, K, 3)
    if opts.resolve_sides:
        # the views agree on the sides now; which of the two labellings is the person's, the chest
        # cameras say (the skeleton's left must be the chest's left)
        left = chest_left(chest_dir, take_id, model, query)
        swap = np.sum(left_axis(cols[f"joints_{opts.method}"]) * left, axis=1) < 0
        for name in ("joint_ok", "joint_error_m", "joint_views", *(f"joints_{m}" for m in METHODS)):
            cols[name][swap] = cols[name][swap][:, list(MIRROR)]
        mirrored[swap] = ~mirrored[swap]
    cols["joints"] = cols[f"joints_{opts.method}"]
    cols["mirrored_views"] = mirrored.sum(1).astype(np.int64)
    return cols
