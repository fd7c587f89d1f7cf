"""A tiny valid take in the capture layout (32 × 24 px videos of 10 frames), for the tests that
break it one way at a time (``tests/io/test_capture.py``, ``tests/robustness/``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reach.io.capture import (
    Calibration,
    ChestCameraCalib,
    ChestRig,
    MarkerBoard,
    RoomCameraCalib,
    StrobeInfo,
    SubjectInfo,
    TakeInfo,
    write_capture_metadata,
)
from reach.io.video import VideoWriter

W, H, N, FPS = 32, 24, 10, 30.0
K_SMALL = [[30.0, 0.0, 16.0], [0.0, 30.0, 12.0], [0.0, 0.0, 1.0]]
CEILING = 2.5


def look_at(center, target) -> tuple[np.ndarray, np.ndarray]:
    """cam_from_world (R, t) of an OpenCV camera at ``center`` looking at ``target``, z-up world."""
    c = np.asarray(center, float)
    z = np.asarray(target, float) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def ceiling_marker(cx: float, cy: float, s: float, z: float = CEILING) -> np.ndarray:
    """Corners TL, TR, BR, BL of a marker on the ceiling, printed face down (see capture docs)."""
    h = s / 2
    return np.array([[cx - h, cy - h, z], [cx + h, cy - h, z], [cx + h, cy + h, z], [cx - h, cy + h, z]])


def make_metadata(n_room: int = 2):
    room = {}
    for i in range(n_room):
        ang = 2 * math.pi * i / n_room
        R, t = look_at([2 * math.cos(ang), 2 * math.sin(ang), CEILING - 0.1], [0, 0, 1.0])
        room[f"cam{i:02d}"] = RoomCameraCalib(f"cam{i:02d}", W, H, K_SMALL, [0.01, -0.002, 0.0, 0.0, 0.0], R, t)
    chest = {s: ChestCameraCalib(s, W, H, K_SMALL, [0.02, 0.001, 0.0, 0.0]) for s in ("left", "right")}
    ang = 0.2
    rig = ChestRig(
        [[math.cos(ang), 0, math.sin(ang)], [0, 1, 0], [-math.sin(ang), 0, math.cos(ang)]], [-0.12, 0.0, 0.01]
    )
    markers = MarkerBoard("DICT_4X4_50", 0.15, {3: ceiling_marker(0.5, 0.5, 0.15), 5: ceiling_marker(-0.5, 0.2, 0.15)})
    calib = Calibration(room, chest, rig, markers)
    take = TakeInfo("t000", "room0", "s01", FPS, StrobeInfo(3, 3, 0.1, 0.5), ("reach_shelf", "wipe_table"))
    subject = SubjectInfo("s01", 1.72, 0.185, 0.085, sex="female")
    return calib, take, subject


def write_video(path: Path, n: int = N, fps: float = FPS, size=(W, H)) -> None:
    with VideoWriter(path, fps) as w:
        for i in range(n):
            w.write(np.full((size[1], size[0], 3), (i * 23) % 256, np.uint8))


def make_take(root: Path, n_room: int = 2, frames: dict[str, int] | None = None) -> Path:
    calib, take, subject = make_metadata(n_room)
    write_capture_metadata(root, calib, take, subject)
    frames = frames or {}
    for cid in calib.room_cameras:
        write_video(root / "room" / f"{cid}.mp4", frames.get(cid, N))
    for side in ("left", "right"):
        write_video(root / "chest" / f"{side}.mp4", frames.get(side, N))
    return root
