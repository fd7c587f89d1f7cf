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
3. the hand keypoint ``h = elbow + r · (wrist − elbow)``, an interior point of the forearm's end:
   per take and side the ratio ``r`` maximises the mean IoU between the ``body`` backend's hand
   silhouette and the subject's hand (the built-in hand mesh at the subject's size, fingers along
   the forearm) rendered at ``h`` into every room view where the silhouette exists.

Outputs ``<out>/<take>/joints/`` (one row per reference frame)::

    ref_frame int64; time_ref float64 (s, reference clock)
    joints (17, 3), joints_paper (17, 3), joints_consensus (17, 3) float64 (m, world; NaN: failed)
    joint_ok (17,) bool; joint_error_m (17,) float64; joint_views (17,) int64
    left_hand, right_hand (3,) float64 (hand keypoints; NaN where elbow or wrist failed)

and ``<out>/<take>/hand_ratio.json`` (per side: chosen ratio, the IoU of every candidate).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.body.hand import HandLayer, build_reach_hand
from reach.annotate.sync import frame_times_ref, read_time_model
from reach.geometry.robust_triangulation import METHODS, triangulate_robust
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import load_capture
from reach.io.errors import CaptureError
from reach.io.shards import ShardWriter, read_arrays
from reach.perception import body_model as bm

ELBOW = {"left": 7, "right": 8}
WRIST = {"left": 9, "right": 10}


@dataclass(frozen=True)
class TriangulateOptions:
    """``method``: the selection rule written as ``joints``; ``tau_m`` / ``accept_m``: pair
    agreement and acceptance thresholds (m); ``conf_min``: 2D keypoints below this confidence
    are not used; ``min_views``: cameras a joint must be triangulated from to be accepted
    (2 views cannot vote out a wrong detection: on the demo twin, 2-view wrists had a median
    error of 111 mm and a tail to metres, 3-4-view wrists 47-52 mm); ``ratios``: candidate
    hand-keypoint ratios; ``ratio_frames``: frames sampled per take for the ratio search;
    ``rolling_shutter``: time each keypoint by its row (real sensors); False times the whole
    frame at its start (the twin renders a frame's geometry at one instant)."""

    method: str = "consensus"
    tau_m: float = 0.15
    accept_m: float = 0.10
    conf_min: float = 0.3
    min_views: int = 3
    ratios: tuple[float, ...] = tuple(np.round(np.linspace(0.5, 1.0, 11), 3))
    ratio_frames: int = 24
    rolling_shutter: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {self.method!r}")
        if isinstance(self.min_views, bool) or int(self.min_views) != self.min_views or self.min_views < 2:
            raise ValueError(f"min_views: expected an int >= 2, got {self.min_views!r}")


def interpolate_keypoints(frames: np.ndarray, kp: np.ndarray, t_frame: np.ndarray, dropped: set[int], query: np.ndarray,
                          height: int, readout_s: float) -> np.ndarray:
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


def _body2d_by_camera(body2d: dict, take_id: str) -> dict[str, dict[str, np.ndarray]]:
    sel = np.flatnonzero(body2d["take"] == take_id)
    if len(sel) == 0:
        raise CaptureError(Path("body2d"), f"no rows for take {take_id} (re-run reach body2d)")
    out = {}
    for cam in np.unique(body2d["camera"][sel]):
        rows = sel[body2d["camera"][sel] == cam]
        rows = rows[np.argsort(body2d["frame"][rows])]
        out[str(cam)] = {k: v[rows] for k, v in body2d.items() if k not in ("take", "camera")}
    return out


def hand_proxy_vertices(side: str, hand_length_m: float, hand_width_m: float) -> np.ndarray:
    """The subject's flat hand mesh ``(V, 3)`` in a frame with the wrist at the origin and the
    fingers along +x, the back of the hand along +z (the roll about the forearm is unknown
    from the body keypoints; the silhouette is nearly convex, so it matters little)."""
    layer = HandLayer(build_reach_hand(side, hand_length_m, hand_width_m), flat_hand_mean=True, dtype=torch.float64)
    with torch.no_grad():
        z = torch.zeros(1, 3, dtype=torch.float64)
        v = layer(z, torch.zeros(1, 45, dtype=torch.float64), torch.zeros(1, 10, dtype=torch.float64), z).vertices[0].numpy()
    # built-in hand: fingers along −x (right; +x left), back of the hand +y
    flip = -1.0 if side == "right" else 1.0
    return np.stack([flip * v[:, 0], -flip * v[:, 2], v[:, 1]], 1)  # a proper rotation for either side


def _forearm_frame(elbow: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` whose x axis runs elbow → wrist and whose z axis is as close to
    world up (+z) as possible (palm facing down)."""
    x = wrist - elbow
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    up = np.broadcast_to([0.0, 0.0, 1.0], x.shape)
    y = np.cross(up, x)
    bad = np.linalg.norm(y, axis=1) < 1e-6
    y[bad] = np.cross([1.0, 0.0, 0.0], x[bad])
    y = y / np.linalg.norm(y, axis=1, keepdims=True)
    return np.stack([x, y, np.cross(x, y)], -1)


def silhouette_iou(camera, vertices_world: np.ndarray, mask: np.ndarray, region: np.ndarray,
                   crop_hw: tuple[int, int]) -> float:
    """IoU between the convex hull of ``vertices_world (V, 3)`` projected by ``camera`` and a
    ``mask (h, w)`` bool on the segmentation grid of the crop ``region`` (image px)."""
    uv = camera.project(vertices_world)
    if not np.isfinite(uv).all():
        return np.nan
    crop = bm.image_to_crop(region, crop_hw, uv)
    cell = (crop + 0.5) / bm.SEG_STRIDE - 0.5
    hull = cv2.convexHull(np.round(cell * 16).astype(np.int32))
    rendered = np.zeros(mask.shape, np.uint8)
    cv2.fillConvexPoly(rendered, hull, 1, lineType=cv2.LINE_8, shift=4)
    rendered = rendered.astype(bool)
    union = (rendered | mask).sum()
    return float((rendered & mask).sum() / union) if union else np.nan


def choose_ratio(side: str, joints: np.ndarray, ok: np.ndarray, frames_by_cam: dict, cams: dict, body2d: dict,
                 subject, crop_hw: tuple[int, int], opts: TriangulateOptions, rng: np.random.Generator) -> dict:
    """The hand-keypoint ratio of one side of one take: ``{"ratio", "iou": [per candidate],
    "frames": used}`` (ratio 1.0, the wrist keypoint itself, when no silhouette is available)."""
    e, w = ELBOW[side], WRIST[side]
    usable = np.flatnonzero(ok[:, e] & ok[:, w])
    if len(usable) > opts.ratio_frames:
        usable = np.sort(rng.choice(usable, opts.ratio_frames, replace=False))
    verts = hand_proxy_vertices(side, subject.hand_length_m, subject.hand_width_m)
    cls = 2 if side == "left" else 3
    ious = np.full((len(opts.ratios), len(usable) * len(cams)), np.nan)
    for col0, k in enumerate(usable):
        R = _forearm_frame(joints[k, e][None], joints[k, w][None])[0]
        for c, (cam_id, cam) in enumerate(cams.items()):
            f = frames_by_cam[cam_id][k]
            rows = body2d[cam_id]
            if f < 0:
                continue
            i = np.searchsorted(rows["frame"], f)
            if i >= len(rows["frame"]) or rows["frame"][i] != f or not np.isfinite(rows["region"][i]).all():
                continue
            mask = rows["seg"][i] == cls
            if mask.sum() == 0:
                continue
            for r, ratio in enumerate(opts.ratios):
                h = joints[k, e] + ratio * (joints[k, w] - joints[k, e])
                ious[r, col0 * len(cams) + c] = silhouette_iou(cam, verts @ R.T + h, mask, rows["region"][i], crop_hw)
    with np.errstate(invalid="ignore"):
        mean = np.nanmean(ious, axis=1) if np.isfinite(ious).any() else np.full(len(opts.ratios), np.nan)
    ratio = float(opts.ratios[int(np.nanargmax(mean))]) if np.isfinite(mean).any() else 1.0
    return {"ratio": ratio, "iou": [None if not np.isfinite(m) else float(m) for m in mean],
            "ratios": list(map(float, opts.ratios)), "views": int(np.isfinite(ious).any(0).sum())}


def triangulate_take(capture_dir: Path, sync_dir: Path, body2d: dict, crop_hw: tuple[int, int],
                     opts: TriangulateOptions, seed: int = 0) -> tuple[dict, dict]:
    """Triangulate one take: ``(columns of the joints shard, hand_ratio.json content)``."""
    cap = load_capture(capture_dir)
    take_id = cap.take.take_id
    model = read_time_model(sync_dir, take_id)
    table = read_arrays(sync_dir / take_id / "frames")
    by_cam = _body2d_by_camera(body2d, take_id)
    ref = model["reference"]
    sel_ref = table["camera"] == ref
    t_ref = table["time_ref"][sel_ref][np.argsort(table["ref_frame"][sel_ref])]
    ref_frames = np.sort(table["ref_frame"][sel_ref])
    readout = {c: s["readout_s"] for s in model["sensors"].values() for c in s["cameras"]}
    cams = {c: cap.room_camera(c) for c in cap.room_camera_ids if model["cameras"].get(c, {}).get("status") == "ok"}
    if len(cams) < opts.min_views:
        raise CaptureError(sync_dir / take_id / "time_model.json",
                           f"only {len(cams)} room cameras are synchronised; triangulation needs {opts.min_views} "
                           "(triangulate.min_views)")
    if not opts.rolling_shutter:
        readout = dict.fromkeys(readout, 0.0)
    query = t_ref + 0.5 * readout[ref]  # the middle row of each reference frame
    kps, origins, dirs = [], [], []
    for cam_id, cam in cams.items():
        rows = by_cam.get(cam_id)
        if rows is None:
            raise CaptureError(Path("body2d"), f"no rows for take {take_id}, camera {cam_id}")
        t_frame = frame_times_ref(model, cam_id, rows["frame"])
        kp = interpolate_keypoints(rows["frame"], rows["keypoints"].astype(float), t_frame,
                                   set(model["cameras"][cam_id]["dropped_frames"]), query, cam.height, readout[cam_id])
        kps.append(kp)
        o, d = cam.pixel_rays_world(np.nan_to_num(kp[..., :2]))
        origins.append(np.broadcast_to(o, d.shape))
        dirs.append(np.where(np.isfinite(kp[..., :1]), d, np.nan))
    kp = np.stack(kps, 2)  # (Q, K, C, 3)
    Q, K, C = kp.shape[:3]
    weights = np.where(kp[..., 2] >= opts.conf_min, kp[..., 2], 0.0).reshape(Q * K, C)
    O = np.stack(origins, 2).reshape(Q * K, C, 3)
    D = np.stack(dirs, 2).reshape(Q * K, C, 3)
    results = {m: triangulate_robust(O, D, weights, method=m, tau_m=opts.tau_m, accept_m=opts.accept_m,
                                     min_views=opts.min_views) for m in METHODS}
    cols = {"ref_frame": ref_frames.astype(np.int64), "time_ref": t_ref}
    for m, r in results.items():
        cols[f"joints_{m}"] = np.where(r.ok[:, None], r.points, np.nan).reshape(Q, K, 3)
    main = results[opts.method]
    cols["joints"] = cols[f"joints_{opts.method}"]
    cols["joint_ok"] = main.ok.reshape(Q, K)
    cols["joint_error_m"] = np.where(main.ok, main.error_m, np.nan).reshape(Q, K)
    cols["joint_views"] = main.n_views.reshape(Q, K).astype(np.int64)
    # hand keypoints from the per-take ratio
    frames_by_cam = {c: _nearest_frames(table, c, ref_frames) for c in cams}
    rng = np.random.default_rng([seed, 23])
    ratios = {}
    for side in ("left", "right"):
        ratios[side] = choose_ratio(side, cols["joints"], cols["joint_ok"], frames_by_cam, cams, by_cam, cap.subject,
                                    crop_hw, opts, rng)
        e, w = ELBOW[side], WRIST[side]
        J = cols["joints"]
        cols[f"{side}_hand"] = J[:, e] + ratios[side]["ratio"] * (J[:, w] - J[:, e])
    return cols, ratios


def _nearest_frames(table: dict, camera: str, ref_frames: np.ndarray) -> np.ndarray:
    sel = table["camera"] == camera
    lookup = dict(zip(table["ref_frame"][sel].tolist(), table["frame"][sel].tolist()))
    return np.array([lookup.get(int(k), -1) for k in ref_frames], np.int64)


def run_triangulate(captures: list[Path], sync_dir: Path, body2d_dir: Path, out: Path, opts: TriangulateOptions, *,
                    crop_hw: tuple[int, int], seed: int = 0) -> list[dict]:
    """Triangulate every take into ``out`` (rewritten atomically); one summary per take."""
    from tqdm.auto import tqdm

    body2d = read_arrays(body2d_dir)
    summaries = []
    with atomic_dir(out) as tmp:
        for cap_dir in tqdm(captures, desc="triangulate", unit="take"):
            t0 = time.perf_counter()
            cols, ratios = triangulate_take(cap_dir, sync_dir, body2d, crop_hw, opts, seed)
            take = cap_dir.name
            with ShardWriter(tmp / take / "joints", metadata={"method": opts.method, "keypoints": "COCO-17"}) as w:
                w.write(cols)
            write_json_atomic(tmp / take / "hand_ratio.json", ratios)
            summaries.append({"take_id": take, "seconds": time.perf_counter() - t0,
                              "joint_ok_share": float(cols["joint_ok"].mean()),
                              "ratio_left": ratios["left"]["ratio"], "ratio_right": ratios["right"]["ratio"]})
    return summaries
