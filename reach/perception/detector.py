"""A small centre-point detector (CenterNet-style): one box per class per image.

Used twice: the person detector of the room views (1 class; ViTPose needs a person box) and the
MediaPipe stand-in on the raw chest fisheye frames (2 classes: left hand, right hand). A REACH
capture holds one subject, so each class has at most one instance per image: the decoder keeps
the strongest peak per class, and its sigmoid score says whether the object is there.

Frames are resized (aspect kept by the config's input size) to ``input_hw``; the network predicts
at stride 4 a heatmap per class, the box size per class (log px of the input) and a shared
sub-cell offset. Cell ``u`` covers input pixels whose centre is ``x = 4 (u + 0.5) - 0.5``.

With ``background`` (the room-view person detector) the network gets a fourth input channel:
the frame's difference from its camera's empty-room background
(:func:`reach.perception.background.foreground`, at the input size), a cue that does not depend
on the person's appearance. :func:`prepare` builds the input either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from reach.perception.background import foreground
from reach.perception.nets import ConvBlock, Encoder, UpBlock, focal_heatmap_loss, gaussian_heatmaps, to_tensor

STRIDE = 4


@dataclass(frozen=True)
class DetectorConfig:
    """``classes``: names, one heatmap each; ``input_hw``: network input (px); ``widths``: encoder
    channels at strides 2, 4, 8, 16; ``sigma_cells``: target Gaussian width (heatmap cells);
    ``background``: a fourth input channel, the difference from the camera's background (fixed
    cameras only)."""

    classes: tuple[str, ...] = ("person",)
    input_hw: tuple[int, int] = (90, 120)
    widths: tuple[int, int, int, int] = (8, 16, 24, 32)
    sigma_cells: float = 1.5
    background: bool = False

    @property
    def in_channels(self) -> int:
        return 4 if self.background else 3

    @property
    def heat_hw(self) -> tuple[int, int]:
        return -(-self.input_hw[0] // STRIDE), -(-self.input_hw[1] // STRIDE)


class CenterDetector(nn.Module):
    def __init__(self, cfg: DetectorConfig):
        super().__init__()
        self.cfg = cfg
        c2, c4, c8, c16 = cfg.widths
        self.encoder = Encoder(cfg.widths, cfg.in_channels)
        self.up8 = UpBlock(c16, c8, c8)
        self.up4 = UpBlock(c8, c4, c4)
        n = len(cfg.classes)
        self.head = ConvBlock(c4, c4)
        self.heat = nn.Conv2d(c4, n, 1)
        self.box = nn.Conv2d(c4, 2 * n + 2, 1)
        nn.init.constant_(self.heat.bias, -2.19)  # CenterNet's prior: sigmoid = 0.1

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """``x (B, in_channels, H, W)`` (:func:`input_tensor`) → ``heat (B, C, h, w)`` logits, ``size (B, C, 2, h, w)`` log (w, h)
        input px, ``offset (B, 2, h, w)`` cells."""
        f = self.encoder(x)
        y = self.head(self.up4(self.up8(f[16], f[8]), f[4]))
        box = self.box(y)
        B, _, h, w = box.shape
        n = len(self.cfg.classes)
        return {"heat": self.heat(y), "size": box[:, : 2 * n].reshape(B, n, 2, h, w), "offset": box[:, 2 * n :]}


def resize_for(cfg: DetectorConfig, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames ``(B, H, W, 3)`` uint8 → network-size frames and the per-axis scale (input / image)."""
    images = np.asarray(images)
    if images.ndim != 4 or images.shape[-1] != 3:
        raise ValueError(f"images: expected (B, H, W, 3), got {images.shape}")
    H, W = images.shape[1:3]
    h, w = cfg.input_hw
    if (h, w) == (H, W):
        return images, np.ones(2)
    out = np.stack([cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA) for im in images])
    return out, np.array([w / W, h / H])


def prepare(
    cfg: DetectorConfig, images: np.ndarray, background: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Network-size input ``(B, h, w, in_channels)`` uint8 of frames ``(B, H, W, 3)`` BGR uint8 and
    the per-axis scale (input / image). With ``cfg.background`` the last channel is the frames'
    difference from ``background (H, W, 3)`` uint8, their camera's empty room (required then)."""
    small, scale = resize_for(cfg, images)
    if not cfg.background:
        return small, scale
    if background is None:
        raise ValueError(
            "this detector takes the camera's background as an input (DetectorConfig.background); "
            "none was given (reach.perception.background.room_backgrounds)"
        )
    background = np.asarray(background)
    if background.shape != np.asarray(images).shape[1:]:
        raise ValueError(
            f"background: expected the frames' shape {np.asarray(images).shape[1:]}, got {background.shape}"
        )
    bg_small = resize_for(cfg, background[None])[0]
    return np.concatenate([small, foreground(small, bg_small[0])[..., None]], -1), scale


def input_tensor(small: np.ndarray, colour: torch.Tensor | None = None) -> torch.Tensor:
    """:func:`prepare`'s uint8 ``(B, h, w, 3 | 4)`` → float ``(B, 3 | 4, h, w)`` in [0, 1] (RGB first).
    ``colour``: the colour channels already as a network tensor ``(B, 3, h, w)`` (e.g. augmented);
    default: :func:`~reach.perception.nets.to_tensor` of them."""
    small = np.asarray(small)
    if small.ndim != 4 or small.shape[-1] not in (3, 4):
        raise ValueError(f"detector input: expected (B, h, w, 3 or 4), got {small.shape}")
    x = to_tensor(np.ascontiguousarray(small[..., :3])) if colour is None else colour
    if small.shape[-1] == 3:
        return x
    return torch.cat([x, torch.from_numpy(small[..., 3:].astype(np.float32) / 255.0).permute(0, 3, 1, 2)], 1)


def targets(cfg: DetectorConfig, boxes: np.ndarray, scale: np.ndarray) -> dict[str, torch.Tensor]:
    """Training targets from boxes ``(B, C, 4)`` xyxy image px (NaN: class absent)."""
    boxes = np.asarray(boxes, np.float64) * np.tile(scale, 2)
    centre = 0.5 * (boxes[..., :2] + boxes[..., 2:])
    u = (centre + 0.5) / STRIDE - 0.5  # (B, C, 2) cells
    cell = np.round(u)
    h, w = cfg.heat_hw
    present = (
        np.isfinite(u).all(-1) & (cell[..., 0] >= 0) & (cell[..., 0] < w) & (cell[..., 1] >= 0) & (cell[..., 1] < h)
    )
    heat = gaussian_heatmaps(np.where(present[..., None], cell, np.nan), (h, w), cfg.sigma_cells)
    size = np.log(np.clip(boxes[..., 2:] - boxes[..., :2], 1.0, None))
    return {
        "heat": torch.from_numpy(heat),
        "present": torch.from_numpy(present),
        "cell": torch.from_numpy(np.nan_to_num(cell).astype(np.int64)),
        "size": torch.from_numpy(np.nan_to_num(size).astype(np.float32)),
        "offset": torch.from_numpy(np.nan_to_num(u - cell).astype(np.float32)),
    }


def loss(out: dict[str, torch.Tensor], tgt: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
    """Focal heatmap loss + L1 on log size and offset at the true centre cells."""
    heat = focal_heatmap_loss(out["heat"], tgt["heat"])
    b, c = torch.nonzero(tgt["present"], as_tuple=True)
    if len(b):
        x, y = tgt["cell"][b, c, 0], tgt["cell"][b, c, 1]
        size = F.l1_loss(out["size"][b, c, :, y, x], tgt["size"][b, c])
        offset = F.l1_loss(out["offset"][b, :, y, x], tgt["offset"][b, c])
    else:
        size = offset = out["size"].sum() * 0.0
    total = heat + size + offset
    return total, {"heat": float(heat.detach()), "size": float(size.detach()), "offset": float(offset.detach())}


def detect(
    model: CenterDetector, images: np.ndarray, background: np.ndarray | None = None, batch: int = 32
) -> tuple[np.ndarray, np.ndarray]:
    """Frames ``(B, H, W, 3)`` BGR uint8 (and, for a ``background`` detector, their camera's
    background ``(H, W, 3)``) → ``boxes (B, C, 4)`` xyxy image px and ``scores (B, C)`` in [0, 1]
    (the strongest peak per class; threshold the score to decide presence)."""
    return detect_prepared(model, *prepare(model.cfg, images, background), batch=batch)


@torch.no_grad()
def detect_prepared(
    model: CenterDetector, small: np.ndarray, scale: np.ndarray, batch: int = 32
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`detect` on inputs made by :func:`prepare` (``scale``: input / image per axis)."""
    model.eval()
    boxes, scores = [], []
    for i in range(0, len(small), batch):
        out = model(input_tensor(small[i : i + batch]))
        heat = torch.sigmoid(out["heat"])
        B, C, h, w = heat.shape
        value, idx = heat.reshape(B, C, -1).max(-1)
        y, x = idx // w, idx % w
        bi = torch.arange(B)[:, None].expand(B, C)
        ci = torch.arange(C)[None].expand(B, C)
        off = out["offset"][bi, :, y, x]  # (B, C, 2)
        size = out["size"][bi, ci, :, y, x].exp()  # (B, C, 2)
        centre = STRIDE * (torch.stack([x, y], -1) + off + 0.5) - 0.5
        b = torch.cat([centre - size / 2, centre + size / 2], -1).numpy()
        boxes.append(b / np.tile(scale, 2))
        scores.append(value.numpy())
    return np.concatenate(boxes).astype(np.float64), np.concatenate(scores).astype(np.float64)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of matching boxes ``(..., 4)`` xyxy (NaN where either is NaN)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    lo, hi = np.maximum(a[..., :2], b[..., :2]), np.minimum(a[..., 2:], b[..., 2:])
    inter = np.prod(np.clip(hi - lo, 0, None), -1)
    area = lambda z: np.prod(np.clip(z[..., 2:] - z[..., :2], 0, None), -1)  # noqa: E731
    with np.errstate(invalid="ignore", divide="ignore"):
        return inter / (area(a) + area(b) - inter)
