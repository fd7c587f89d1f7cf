"""Synthetic token rows with consistent geometry, for model/training/evaluation tests.

Cameras look at a room centre from a ring; each hand's wrist moves slowly; the rays point from
each camera to the wrist; labels are MANO parameters whose joints come from the built-in hand.
Features are random but carry the hand pose linearly (so a model can learn something).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.io.shards import ShardWriter
from reach.synth.rooms import look_at

SIDES = ("left", "right")


def take_rows(
    take: str,
    n_frames: int = 12,
    n_cams: int = 4,
    body_dim: int = 16,
    hand_dim: int = 8,
    seed: int = 0,
    subject: str = "s01",
    room: str = "room_a",
    split: str = "train",
    all_views_ok: bool = False,
) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    F, C = n_frames, n_cams
    cams = []
    for c in range(C):
        a = 2 * np.pi * c / C + rng.uniform(-0.3, 0.3)
        eye = np.array([4 * np.cos(a), 4 * np.sin(a), 2.5])
        R, t = look_at(eye, np.array([0.0, 0.0, 1.0]))
        cams.append((np.asarray(R), np.asarray(t)))
    wrist = np.array([[-0.2, 0.0, 1.0], [0.2, 0.0, 1.0]]) + 0.05 * np.cumsum(rng.normal(0, 0.2, (F, 2, 3)), 0)
    pose = 0.3 * rng.normal(size=(1, 2, 45)) + 0.05 * np.cumsum(rng.normal(0, 0.3, (F, 2, 45)), 0)
    betas = 0.3 * rng.normal(size=(F, 2, 10))
    orient = 0.5 * rng.normal(size=(F, 2, 3))
    joints = np.zeros((F, 2, 21, 3))
    for h, s in enumerate(SIDES):
        layer = HandLayer(build_reach_hand(s), flat_hand_mean=True, dtype=torch.float64)
        j = layer(
            torch.as_tensor(orient[:, h]), torch.as_tensor(pose[:, h]), torch.as_tensor(betas[:, h])
        ).joints.numpy()
        joints[:, h] = j - j[:, :1] + wrist[:, h, None]
    mix = rng.normal(size=(45, body_dim)) / 7
    pixels = np.random.default_rng(seed + 1000).normal(size=(45, 16 * 16 * 3)) * 6  # crops showing the pose
    crop = np.clip(128 + np.einsum("fhp,pq->fhq", pose, pixels), 0, 255).astype(np.uint8).reshape(F, 2, 16, 16, 3)
    rows: dict[str, list] = {}
    for c, (R, t) in enumerate(cams):
        centre = -R.T @ t
        ray = wrist - centre
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
        ok = (rng.random(F) > 0.1) | all_views_ok
        ok[0] = True
        body = np.broadcast_to((pose[:, 1] @ mix)[:, None], (F, 17, body_dim)) + 0.1 * rng.normal(
            size=(F, 17, body_dim)
        )
        cols = {
            "take": np.full(F, take),
            "subject": np.full(F, subject),
            "room": np.full(F, room),
            "split": np.full(F, split),
            "camera": np.full(F, f"cam{c:02d}"),
            "ref_frame": np.arange(F, dtype=np.int64),
            "frame": np.arange(F, dtype=np.int64),
            "time_ref": np.arange(F) / 15.0,
            "view_ok": ok,
            "body_roi": (body * ok[:, None, None]).astype(np.float32),
            "body_kp": rng.normal(0, 0.3, (F, 17, 3)).astype(np.float32),
            "hand_feat": rng.normal(size=(F, 2, hand_dim)).astype(np.float32),
            "hand_crop": crop * ok[:, None, None, None, None].astype(np.uint8),
            "hand_center_px": rng.uniform(100, 200, (F, 2, 2)),
            "crop_side_px": np.full(F, 40.0),
            "crop_angle": np.full(F, 0.12),
            "ray": ray,
            "cam_R": np.broadcast_to(R, (F, 3, 3)).copy(),
            "cam_t": np.broadcast_to(t, (F, 3)).copy(),
            "wrist_conf": rng.uniform(0, 1, (F, 2)).astype(np.float32),
            "hand_seg_px": np.full((F, 2), 30.0, np.float32),
            "distance_m": np.linalg.norm(wrist - centre, axis=-1),
            "label_valid": np.ones((F, 2), bool),
            "label_global_orient": orient,
            "label_hand_pose": pose,
            "label_betas": betas,
            "label_joints": joints,
        }
        for k, v in cols.items():
            rows.setdefault(k, []).append(v)
    return {k: np.concatenate(v) for k, v in rows.items()}


def write_tokens(root: Path, takes: dict[str, tuple[str, str]], **kw) -> Path:
    """``takes``: {take: (split, room)} → ``root/<split>/<room>/`` shard directories."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for i, (take, (split, room)) in enumerate(sorted(takes.items())):
        groups.setdefault((split, room), []).append(
            take_rows(take, seed=i, subject=f"s{i:02d}", room=room, split=split, **kw)
        )
    for (split, room), parts in groups.items():
        with ShardWriter(root / split / room) as w:
            for p in parts:
                w.write(p)
    return root
