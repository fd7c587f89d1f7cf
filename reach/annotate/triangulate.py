"""3D body keypoints and "hand keypoints" from the room views (paper,
appendix "Wrist Triangulation from Wall Cameras").

Per take, on the reference camera's frame grid (``pipeline/sync``):

1. each room camera's 2D keypoints (``pipeline/body2d``) are interpolated to the reference
   time, per keypoint, accounting for the rolling shutter (row ``y`` of frame ``k`` exposes at
   ``t_ref(k) + y / H · readout``); duplicated (dropped) frames are skipped;
2. undistorted rays → robust triangulation with camera selection
   (:func:`reach.geometry.robust_triangulation.triangulate_robust`), both the paper's
   pairwise-reliability rule and the consensus variant; ``method`` picks the one written as
   ``joints``, the other is kept for the accuracy report;
The hand keypoints on the forearms are placed later, once the hands are annotated: the ratio
is scored against the annotated hand mesh (:mod:`reach.annotate.hand_keypoint`).

The columns of a take are those of :mod:`reach.artifacts.triangulation`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reach.artifacts.body2d import rows_by_camera
from reach.artifacts.sync import frame_times_ref, read_frame_table, read_time_model
from reach.geometry.robust_triangulation import METHODS, triangulate_robust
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


def triangulate_take(capture_dir: Path, sync_dir: Path, body2d: dict, opts: TriangulateParams) -> dict:
    """Triangulate one take: the columns of its joints shard (module docstring)."""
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
        kp = interpolate_keypoints(
            rows["frame"],
            rows["keypoints"].astype(float),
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
    weights = np.where(kp[..., 2] >= opts.conf_min, kp[..., 2], 0.0).reshape(Q * K, C)
    O = np.stack(origins, 2).reshape(Q * K, C, 3)
    D = np.stack(dirs, 2).reshape(Q * K, C, 3)
    results = {
        m: triangulate_robust(
            O, D, weights, method=m, tau_m=opts.tau_m, accept_m=opts.accept_m, min_views=opts.min_views
        )
        for m in METHODS
    }
    cols = {"ref_frame": ref_frames.astype(np.int64), "time_ref": t_ref}
    for m, r in results.items():
        cols[f"joints_{m}"] = np.where(r.ok[:, None], r.points, np.nan).reshape(Q, K, 3)
    main = results[opts.method]
    cols["joints"] = cols[f"joints_{opts.method}"]
    cols["joint_ok"] = main.ok.reshape(Q, K)
    cols["joint_error_m"] = np.where(main.ok, main.error_m, np.nan).reshape(Q, K)
    cols["joint_views"] = main.n_views.reshape(Q, K).astype(np.int64)
    return cols
