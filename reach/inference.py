"""``reach infer``: a trained REACH-Net on any calibrated capture → both hands in world coordinates.

No annotations and no ground truth: the capture layout (calibrated room videos; a strobe for
``reach sync``, or ``assume_synchronised`` for cameras that share a clock) and the perception
backends are all it needs (a background person detector takes each camera's background from
the take's own frames: :func:`reach.annotate.body2d.body2d_take`). Per take, into ``<out>/<take>/``:

* ``hands/`` (Parquet shards), one row per reference frame::

      ref_frame int64, time_ref float64 (s)
      {side}_global_orient (3,) axis-angle world; {side}_hand_pose (45,) flat-hand-mean;
      {side}_betas (10,); {side}_wrist (3,) m world; {side}_joints (21, 3) m world (the subject's
      hand model from subject.json; NaN in frames where no view saw the person);
      {side}_confidence float (mean σ(c_n) of the views)
      views int64 (views that saw the person)

* ``overlay_<camera>.mp4`` per camera used: the estimated joints drawn on the room view (left
  hand red, right hand blue) and ``overlay.png``, all cameras at the middle frame;
* ``summary.json``; ``sync/`` (the time model, when synchronised here).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.annotate.body2d import body2d_take
from reach.annotate.sync import sync_take
from reach.artifacts.sync import read_frame_table, read_time_model, write_sync
from reach.body.hand_model import HandModel
from reach.body.joints import PARENTS
from reach.geometry.rotations import matrix_to_axis_angle
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import CaptureError, load_capture
from reach.io.shards import ShardWriter
from reach.io.video import VideoWriter, read_frames
from reach.models.reach_net import ReachNet
from reach.params import SyncParams
from reach.tokens.build import SIDES, reference_frames, take_views
from reach.tokens.dataset import LABEL_KEYS, dense_take

COLOURS = {"left": (40, 40, 230), "right": (230, 90, 40)}  # BGR: left red, right blue


@dataclass(frozen=True)
class InferOptions:
    """``cameras``: room camera ids to use (default: every synchronised one); ``stride``: every
    ``stride``-th reference frame; ``assume_synchronised``: skip the strobe sync (frame k of every
    camera is reference frame k); ``overlay``: write the overlay video and PNG; ``conf_min`` and
    ``sync``, ``sides``: the ``tokens.conf_min``, ``sync`` and ``tokens.sides`` params, as the
    pipeline uses them;
    ``hand_model``: the model of the network's θ/β, its training labels'
    (:func:`reach.body.hand_model.labels_hand_model`)."""

    conf_min: float
    sync: SyncParams
    cameras: tuple[str, ...] | None = None
    stride: int = 1
    assume_synchronised: bool = False
    overlay: bool = True
    hand_model: HandModel = HandModel()
    sides: str = "room"


def synchronised_table(cap, work: Path, assume: bool, sync: SyncParams) -> tuple[dict, dict[str, np.ndarray]]:
    """The take's time model and frame table: synchronised as ``reach sync`` does, into ``work``,
    or (``assume``) frame k of every room camera at ``k / fps`` on the first camera's clock."""
    if not assume:
        take = cap.take.take_id
        result = sync_take(cap, sync)
        write_sync(work / take, result.time_model, result.frames)
        return read_time_model(work, take), read_frame_table(work, take)
    cams = cap.room_camera_ids
    n = min(cap.room_video_info[c].frame_count for c in cams)
    fps = cap.take.fps
    model = {"reference": cams[0], "fps": fps, "cameras": {c: {"status": "ok"} for c in cams}}
    k = np.arange(n)
    table = {
        "camera": np.repeat(np.array(cams), n),
        "ref_frame": np.tile(k, len(cams)),
        "frame": np.tile(k, len(cams)),
        "time_ref": np.tile(k / fps, len(cams)),
    }
    return model, table


def _no_labels(n: int) -> dict[str, np.ndarray]:
    shapes = {
        "label_valid": (2,),
        "label_global_orient": (2, 3),
        "label_hand_pose": (2, 45),
        "label_betas": (2, 10),
        "label_joints": (2, 21, 3),
    }
    return {k: np.zeros((n, *shapes[k]), bool if k == "label_valid" else np.float64) for k in LABEL_KEYS}


def draw_hands(image: np.ndarray, camera, joints: dict[str, np.ndarray]) -> np.ndarray:
    """``image`` with each hand's 21 ``joints`` (world m) projected and drawn as a skeleton."""
    out = image.copy()
    for side, J in joints.items():
        if not np.isfinite(J).all():
            continue
        uv, ok = camera.project(J, return_valid=True)
        uv = np.asarray(uv)
        for j, p in enumerate(PARENTS):
            if p >= 0 and ok[j] and ok[p]:
                cv2.line(
                    out,
                    tuple(np.round(uv[p]).astype(int)),
                    tuple(np.round(uv[j]).astype(int)),
                    COLOURS[side],
                    1,
                    cv2.LINE_AA,
                )
        for j in np.flatnonzero(ok):
            cv2.circle(out, tuple(np.round(uv[j]).astype(int)), 1, COLOURS[side], -1, cv2.LINE_AA)
    return out


@torch.no_grad()
def infer_take(
    capture_dir: Path,
    net: ReachNet,
    body_backend,
    features,
    regressor,
    out: Path,
    opts: InferOptions,
    body2d: dict | None = None,
    segmentation=None,
) -> dict:
    """Run the model over one take; writes ``out/<take>/`` (atomically) and returns its summary.

    ``body_backend``, ``features``, ``regressor``: the ``body``, ``body_features`` and
    ``hand_regressor`` backends (:mod:`reach.perception.backends`); ``body2d``: the take's body2d
    columns when already computed (else the ``body`` backend runs, with the ``segmentation``
    backend, None: the body backend's own).
    """
    from reach.prediction import predict_reach_net, root_relative_joints

    t0 = time.perf_counter()
    cap = load_capture(capture_dir)
    take = cap.take.take_id
    with atomic_dir(out / take) as tmp:
        model, table = synchronised_table(cap, tmp / "sync", opts.assume_synchronised, opts.sync)
        ref_frames, time_ref = reference_frames(model, table, opts.stride)
        if body2d is None:
            cams = list(opts.cameras) if opts.cameras else None
            body2d = body2d_take(cap, body_backend, 1, cams, segmentation=segmentation)
        views = take_views(cap, model, table, ref_frames, body2d, features, regressor, opts.conf_min, sides=opts.sides)
        if opts.cameras is not None:
            unknown = sorted(set(opts.cameras) - {str(v["camera"][0]) for v in views})
            if unknown:
                raise CaptureError(capture_dir, f"cameras {unknown} are not synchronised room cameras of this take")
            views = [v for v in views if str(v["camera"][0]) in opts.cameras]
        if not views:
            raise CaptureError(capture_dir, "no synchronised room camera to infer from")
        rows = {k: np.concatenate([v[k] for v in views]) for k in views[0]}
        n = len(rows["frame"])
        rows.update(time_ref=np.tile(time_ref, len(views)), distance_m=np.zeros((n, 2)), **_no_labels(n))
        tokens = dense_take(rows, take)
        dims = (tokens.views["body_roi"].shape[-1], tokens.views["hand_feat"].shape[-1])
        if dims != (net.cfg.body_dim, net.cfg.hand_dim):
            raise CaptureError(
                capture_dir,
                f"the perception backends give body/hand features of {dims}, the model "
                f"was trained on {(net.cfg.body_dim, net.cfg.hand_dim)}",
            )
        pred = predict_reach_net(net, tokens, np.arange(len(tokens.cameras)))
        cols: dict[str, np.ndarray] = {
            "ref_frame": tokens.ref_frame.astype(np.int64),
            "time_ref": tokens.time_ref,
            "views": tokens.views["view_ok"].sum(1).numpy().astype(np.int64),
        }
        joints = {}
        layers = opts.hand_model.layers((cap.subject.hand_length_m, cap.subject.hand_width_m), dtype=torch.float64)
        for h, side in enumerate(SIDES):
            layer = layers[side]
            J = root_relative_joints(layer, pred.O_world[:, h], pred.hand_pose[:, h], pred.betas[:, h])
            J = J + pred.wrist[:, h, None]
            joints[side] = J
            aa = matrix_to_axis_angle(torch.as_tensor(pred.O_world[:, h]))
            cols.update(
                {
                    f"{side}_global_orient": aa.numpy(),
                    f"{side}_hand_pose": pred.hand_pose[:, h],
                    f"{side}_betas": pred.betas[:, h],
                    f"{side}_wrist": pred.wrist[:, h],
                    f"{side}_joints": J,
                    f"{side}_confidence": pred.confidence[:, h],
                }
            )
        with ShardWriter(
            tmp / "hands",
            metadata={
                "flat_hand_mean": True,
                "joint_order": "canonical21",
                "frame": "world",
                "cameras": tokens.cameras,
            },
        ) as w:
            w.write(cols)
        if opts.overlay:
            write_overlays(cap, tokens, joints, tmp)
        summary = {
            "take_id": take,
            "cameras": tokens.cameras,
            "frames": int(tokens.n_frames),
            "person_seen_share": float(tokens.views["view_ok"].float().mean()),
            "seconds": round(time.perf_counter() - t0, 2),
        }
        summary["frames_per_s"] = round(tokens.n_frames / summary["seconds"], 2)
        write_json_atomic(tmp / "summary.json", summary)
    return summary


def write_overlays(cap, tokens, joints: dict[str, np.ndarray], directory: Path) -> None:
    """``overlay_<camera>.mp4`` per camera and ``overlay.png`` (every camera at the middle frame)."""
    mid = tokens.n_frames // 2
    tiles = []
    for c, cam_id in enumerate(tokens.cameras):
        cam = cap.room_camera(cam_id)
        frame_idx = tokens.frames[:, c]
        have = frame_idx >= 0
        images = np.zeros((tokens.n_frames, cam.height, cam.width, 3), np.uint8)
        if have.any():
            images[have] = read_frames(cap.room_videos[cam_id], frame_idx[have])
        with VideoWriter(directory / f"overlay_{cam_id}.mp4", cap.take.fps, (cam.width, cam.height)) as w:
            for k in range(tokens.n_frames):
                drawn = draw_hands(images[k], cam, {s: joints[s][k] for s in SIDES})
                w.write(drawn)
                if k == mid:
                    tiles.append(drawn)
    h = max(t.shape[0] for t in tiles)
    row = np.concatenate([np.pad(t, ((0, h - t.shape[0]), (0, 0), (0, 0))) for t in tiles], 1)
    ok, buf = cv2.imencode(".png", row)
    if not ok:
        raise RuntimeError("could not encode the overlay PNG")
    (directory / "overlay.png").write_bytes(buf.tobytes())
