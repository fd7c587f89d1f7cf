"""``reach triangulate``: 3D body keypoints and "hand keypoints" from the room views (paper,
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

Outputs ``<out>/<take>/joints/`` (one row per reference frame)::

    ref_frame int64; time_ref float64 (s, reference clock)
    joints (17, 3), joints_paper (17, 3), joints_consensus (17, 3) float64 (m, world; NaN: failed)
    joint_ok (17,) bool; joint_error_m (17,) float64; joint_views (17,) int64
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reach.annotate.sync import frame_times_ref, read_time_model
from reach.artifacts.body2d import rows_by_camera
from reach.geometry.robust_triangulation import METHODS, triangulate_robust
from reach.io.atomic import atomic_dir
from reach.io.capture import load_capture
from reach.io.errors import CaptureError
from reach.io.shards import ShardWriter, read_arrays


@dataclass(frozen=True)
class TriangulateOptions:
    """``method``: the selection rule written as ``joints``; ``tau_m`` / ``accept_m``: pair
    agreement and acceptance thresholds (m); ``conf_min``: 2D keypoints below this confidence
    are not used; ``min_views``: cameras a joint must be triangulated from to be accepted
    (2 views cannot vote out a wrong detection: on the demo twin, 2-view wrists had a median
    error of 111 mm and a tail to metres, 3-4-view wrists 47-52 mm); ``rolling_shutter``: time
    each keypoint by its row (real sensors); False times the whole frame at its start (the twin
    renders a frame's geometry at one instant). The defaults are ``params.yaml``'s
    (:class:`reach.params.TriangulateParams`)."""

    method: str = "consensus"
    tau_m: float = 0.15
    accept_m: float = 0.10
    conf_min: float = 0.3
    min_views: int = 3
    rolling_shutter: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {self.method!r}")
        if isinstance(self.min_views, bool) or int(self.min_views) != self.min_views or self.min_views < 2:
            raise ValueError(f"min_views: expected an int >= 2, got {self.min_views!r}")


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


def triangulate_take(capture_dir: Path, sync_dir: Path, body2d: dict, opts: TriangulateOptions) -> dict:
    """Triangulate one take: the columns of its joints shard (module docstring)."""
    cap = load_capture(capture_dir)
    take_id = cap.take.take_id
    model = read_time_model(sync_dir, take_id)
    table = read_arrays(sync_dir / take_id / "frames")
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


def run_triangulate(
    captures: list[Path], sync_dir: Path, body2d_dir: Path, out: Path, opts: TriangulateOptions
) -> list[dict]:
    """Triangulate every take into ``out`` (rewritten atomically); one summary per take."""
    from tqdm.auto import tqdm

    body2d = read_arrays(body2d_dir)
    summaries = []
    with atomic_dir(out) as tmp:
        for cap_dir in tqdm(captures, desc="triangulate", unit="take"):
            t0 = time.perf_counter()
            cols = triangulate_take(cap_dir, sync_dir, body2d, opts)
            take = cap_dir.name
            with ShardWriter(tmp / take / "joints", metadata={"method": opts.method, "keypoints": "COCO-17"}) as w:
                w.write(cols)
            summaries.append(
                {"take_id": take, "seconds": time.perf_counter() - t0, "joint_ok_share": float(cols["joint_ok"].mean())}
            )
    return summaries
