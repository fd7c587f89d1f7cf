"""Token shards (``reach tokens``) → tensors for REACH-Net and the baselines.

A :class:`TokenSet` holds every take of the requested splits and rooms as dense tensors shaped
``(F, C, ...)`` (reference frames × the take's room cameras, sorted by id). Batches are dicts of
float32 tensors (the crops uint8) shaped ``(B, T, N, ...)`` for per-view inputs and ``(B, T, 2, ...)`` for labels
(hand 0 left, 1 right)::

    body_roi (B,T,N,17,Cb)  body_kp (B,T,N,17,3)  hand_feat (B,T,N,2,Fh)  ray (B,T,N,2,3) world
    hand_crop (B,T,N,2,S,S,3) uint8 BGR
    cam_R (B,T,N,3,3)  cam_t (B,T,N,3)  crop_angle (B,T,N)  view_ok (B,T,N) bool
    wrist_conf (B,T,N,2)  distance_m (B,T,N,2)  hand_seg_px (B,T,N,2)
    label_valid (B,T,2) bool  label_global_orient (B,T,2,3)  label_hand_pose (B,T,2,45)
    label_betas (B,T,2,10)  label_joints (B,T,2,21,3)

Inputs of views without a person are zeros (``view_ok`` False); the model masks them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from reach.io.capture import CaptureError
from reach.io.shards import read_arrays

VIEW_KEYS = (
    "body_roi",
    "body_kp",
    "hand_feat",
    "hand_crop",
    "ray",
    "cam_R",
    "cam_t",
    "crop_angle",
    "view_ok",
    "wrist_conf",
    "distance_m",
    "hand_seg_px",
)
LABEL_KEYS = ("label_valid", "label_global_orient", "label_hand_pose", "label_betas", "label_joints")


@dataclass
class TakeTokens:
    """One take: ``views[k] (F, C, ...)``, ``labels[k] (F, 2, ...)``, ``ref_frame (F,)``,
    ``time_ref (F,)``, the camera ids ``cameras (C,)`` and each camera's video frame at each
    reference frame ``frames (F, C)`` (-1: none)."""

    take: str
    subject: str
    room: str
    cameras: list[str]
    ref_frame: np.ndarray
    time_ref: np.ndarray
    views: dict[str, torch.Tensor]
    labels: dict[str, torch.Tensor]
    frames: np.ndarray

    @property
    def n_frames(self) -> int:
        return len(self.ref_frame)


def dense_take(rows: dict[str, np.ndarray], take: str) -> TakeTokens:
    """Token rows of one take (any order, one per reference frame and camera) → :class:`TakeTokens`."""
    cams = sorted(set(rows["camera"].tolist()))
    frames = np.unique(rows["ref_frame"])
    Fn, C = len(frames), len(cams)
    fi = np.searchsorted(frames, rows["ref_frame"])
    ci = np.searchsorted(np.array(cams), rows["camera"])
    if len(rows["camera"]) != Fn * C or len(set(zip(fi.tolist(), ci.tolist()))) != Fn * C:
        raise CaptureError(
            Path(take),
            f"tokens of take {take}: expected one row per (reference frame, camera) "
            f"for {Fn} frames × {C} cameras, got {len(rows['camera'])} rows",
        )
    order = np.lexsort((ci, fi))
    views = {}
    for k in VIEW_KEYS:
        a = rows[k][order]
        a = a.reshape(Fn, C, *a.shape[1:])
        views[k] = (
            torch.from_numpy(a)
            if a.dtype in (bool, np.uint8)
            else torch.from_numpy(np.nan_to_num(a).astype(np.float32))
        )
    first = order.reshape(Fn, C)[:, 0]
    labels = {}
    for k in LABEL_KEYS:
        a = rows[k][first]
        labels[k] = torch.from_numpy(a) if a.dtype == bool else torch.from_numpy(np.nan_to_num(a).astype(np.float32))
    return TakeTokens(
        take=take,
        subject=str(rows["subject"][0]),
        room=str(rows["room"][0]),
        cameras=cams,
        ref_frame=frames,
        time_ref=rows["time_ref"][first],
        views=views,
        labels=labels,
        frames=rows["frame"][order].reshape(Fn, C),
    )


def load_tokens(root: str | Path, splits: tuple[str, ...], rooms: tuple[str, ...] | None = None) -> list[TakeTokens]:
    """Every take of ``splits`` (and ``rooms``, default all) under the tokens directory ``root``.

    Raises:
        CaptureError: ``root`` holds no tokens of the requested splits/rooms.
    """
    root = Path(root)
    dirs = [
        d for s in splits for d in sorted((root / s).glob("*")) if d.is_dir() and (rooms is None or d.name in rooms)
    ]
    if not dirs:
        raise CaptureError(
            root,
            f"no tokens for splits {list(splits)}"
            + (f", rooms {list(rooms)}" if rooms else "")
            + ": run reach tokens (or check split.n_val/n_test and the room names)",
        )
    takes = []
    for d in dirs:
        rows = read_arrays(d)
        for take in sorted(set(rows["take"].tolist())):
            sel = rows["take"] == take
            takes.append(dense_take({k: v[sel] for k, v in rows.items()}, take))
    return takes


def label_means(takes: list[TakeTokens]) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean θ ``(2, 45)`` and β ``(2, k)`` per hand (float64) over the labelled frames of ``takes``.

    Raises:
        ValueError: a hand has no label in any of them.
    """
    valid = torch.cat([t.labels["label_valid"] for t in takes]).bool()
    if not valid.any(0).all():
        raise ValueError("the training tokens hold no label for one of the hands")
    pose = torch.cat([t.labels["label_hand_pose"] for t in takes]).double()
    betas = torch.cat([t.labels["label_betas"] for t in takes]).double()
    return (
        torch.stack([pose[valid[:, h], h].mean(0) for h in range(2)]),
        torch.stack([betas[valid[:, h], h].mean(0) for h in range(2)]),
    )


def take_batch(t: TakeTokens, frames: np.ndarray, cameras: np.ndarray) -> dict[str, torch.Tensor]:
    """One window: ``frames (T,)`` indices into the take, ``cameras (N,)`` indices into its cameras
    → a batch with B = 1."""
    f = torch.as_tensor(frames)
    c = torch.as_tensor(cameras)
    out = {k: v[f][:, c][None] for k, v in t.views.items()}
    out.update({k: v[f][None] for k, v in t.labels.items()})
    return out


def collate(batches: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Concatenate B = 1 batches of equal T and N along B."""
    return {k: torch.cat([b[k] for b in batches]) for k in batches[0]}


class WindowSampler:
    """Random temporal windows: ``n_seq`` sequences of ``T`` consecutive frames seen by ``N``
    cameras drawn without replacement from the take's cameras. Seeded through ``generator``.

    With ``labelled`` (training's default) only windows holding at least one label (a frame with
    either hand labelled) are drawn, all of them equally likely: the annotation labels a part of
    the frames only (the chest cameras lose the ceiling, a wrist lacks three agreeing views), and
    a window without labels gives no gradient but the confidence term's. Without it, every
    window of every take is equally likely.

    Raises:
        ValueError: no take has ``T`` frames (with ``labelled``: a labelled window), or a take has
            fewer than ``N`` cameras.
    """

    def __init__(self, takes: list[TakeTokens], T: int, N: int, generator: torch.Generator, labelled: bool = True):
        starts = []
        for t in takes:
            if t.n_frames < T:
                starts.append(np.zeros(0, np.int64))
                continue
            s = np.arange(t.n_frames - T + 1)
            if labelled:
                has = t.labels["label_valid"].bool().any(1).numpy()  # (F,) frame holds a label
                s = s[np.convolve(has, np.ones(T), "valid") > 0]
            starts.append(s)
        keep = [i for i, s in enumerate(starts) if len(s)]
        if not keep:
            raise ValueError(
                f"no take has the {T} frames a window needs" + (" with a label among them" if labelled else "")
            )
        self.takes = [takes[i] for i in keep]
        self.starts = [starts[i] for i in keep]
        short = [t.take for t in self.takes if len(t.cameras) < N]
        if short:
            raise ValueError(f"takes {short[:3]} have fewer than N={N} cameras")
        self.T, self.N, self.gen = T, N, generator
        w = torch.tensor([len(s) for s in self.starts], dtype=torch.float64)
        self.weights = w / w.sum()

    def __call__(self, n_seq: int) -> dict[str, torch.Tensor]:
        picks = torch.multinomial(self.weights, n_seq, replacement=True, generator=self.gen).tolist()
        parts = []
        for i in picks:
            t, starts = self.takes[i], self.starts[i]
            start = int(starts[int(torch.randint(0, len(starts), (1,), generator=self.gen))])
            cams = torch.randperm(len(t.cameras), generator=self.gen)[: self.N].numpy()
            parts.append(take_batch(t, np.arange(start, start + self.T), cams))
        return collate(parts)
