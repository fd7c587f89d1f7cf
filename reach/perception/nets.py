"""Small convolutional building blocks shared by the perception stand-ins, and seeded training.

Images enter every network as ``(B, 3, H, W)`` float32 in [0, 1], RGB, from BGR uint8 frames via
:func:`to_tensor` (the ImageNet-pretrained backends', ResNet, SAM 2 and HaMeR, normalised by
:func:`normalised`). All training here is deterministic on the CPU for a fixed seed and thread
count (:func:`deterministic`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """BGR uint8 ``(B, H, W, 3)`` → RGB float32 ``(B, 3, H, W)`` in [0, 1]."""
    images = np.asarray(images)
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"images: expected uint8 (B, H, W, 3), got {images.dtype} {images.shape}")
    return torch.from_numpy(np.ascontiguousarray(images[..., ::-1])).permute(0, 3, 1, 2).float().div_(255.0)


#: ImageNet's RGB mean and standard deviation (of [0, 1] values), the input normalisation of the
#: ImageNet-pretrained backbones
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def normalised(
    images: np.ndarray,
    mean: tuple[float, float, float] = IMAGENET_MEAN,
    std: tuple[float, float, float] = IMAGENET_STD,
) -> torch.Tensor:
    """BGR uint8 ``(B, H, W, 3)`` → RGB float32 ``(B, 3, H, W)``, ``(x / 255 − mean) / std`` per
    channel (:func:`to_tensor`, then ``mean``/``std`` RGB, default ImageNet's)."""
    m = torch.tensor(mean, dtype=torch.float32).view(1, 3, 1, 1)
    return (to_tensor(images) - m) / torch.tensor(std, dtype=torch.float32).view(1, 3, 1, 1)


class ConvBlock(nn.Sequential):
    """``depth`` × (3×3 conv → BatchNorm → ReLU); the first conv has stride ``stride``."""

    def __init__(self, c_in: int, c_out: int, stride: int = 1, depth: int = 1):
        layers: list[nn.Module] = []
        for i in range(depth):
            layers += [
                nn.Conv2d(c_in if i == 0 else c_out, c_out, 3, stride if i == 0 else 1, 1, bias=False),
                nn.BatchNorm2d(c_out),
                nn.ReLU(inplace=True),
            ]
        super().__init__(*layers)


class Encoder(nn.Module):
    """A stride-2 stem and stages at strides 4, 8, 16: returns the feature maps of every stride.

    ``widths`` are the channels at strides 2, 4, 8, 16 (``in_channels``: the input's); the stages
    at strides 8 and 16 have two convolutions (where the maps are small), the others one.
    """

    def __init__(self, widths: tuple[int, int, int, int], in_channels: int = 3):
        super().__init__()
        c2, c4, c8, c16 = widths
        self.s2 = ConvBlock(in_channels, c2, 2)
        self.s4 = ConvBlock(c2, c4, 2)
        self.s8 = ConvBlock(c4, c8, 2, depth=2)
        self.s16 = ConvBlock(c8, c16, 2, depth=2)

    def forward(self, x: torch.Tensor) -> dict[int, torch.Tensor]:
        f2 = self.s2(x)
        f4 = self.s4(f2)
        f8 = self.s8(f4)
        return {2: f2, 4: f4, 8: f8, 16: self.s16(f8)}


class UpBlock(nn.Module):
    """Upsample ×2 (bilinear), concatenate the skip feature, then a :class:`ConvBlock`."""

    def __init__(self, c_in: int, c_skip: int, c_out: int):
        super().__init__()
        self.conv = ConvBlock(c_in + c_skip, c_out)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return self.conv(torch.cat([x, skip], 1))


def gaussian_heatmaps(centers: np.ndarray, shape: tuple[int, int], sigma: float) -> np.ndarray:
    """Heatmaps ``(N, K, h, w)`` float32 with a unit-peak Gaussian at each ``centers (N, K, 2)``
    (x, y in heatmap cells); NaN centres give an all-zero map."""
    h, w = shape
    ys, xs = np.arange(h, dtype=np.float32), np.arange(w, dtype=np.float32)
    c = np.asarray(centers, np.float32)
    gx = np.exp(-((xs[None, None] - c[..., :1]) ** 2) / (2 * sigma**2))  # (N, K, w)
    gy = np.exp(-((ys[None, None] - c[..., 1:]) ** 2) / (2 * sigma**2))  # (N, K, h)
    out = gy[..., :, None] * gx[..., None, :]
    return np.nan_to_num(out, nan=0.0).astype(np.float32)


def heatmap_peaks(heat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per map, the sub-cell peak location and value.

    ``heat (B, K, h, w)`` → ``xy (B, K, 2)`` in cells (quadratic refinement around the argmax,
    clamped to the map) and ``value (B, K)`` (the peak's height)."""
    B, K, h, w = heat.shape
    flat = heat.reshape(B, K, -1)
    value, idx = flat.max(-1)
    y, x = (idx // w), (idx % w)

    def at(dy, dx):
        yy, xx = (y + dy).clamp(0, h - 1), (x + dx).clamp(0, w - 1)
        return torch.gather(flat, 2, (yy * w + xx)[..., None])[..., 0]

    dx = 0.5 * (at(0, 1) - at(0, -1)) / (2 * value - at(0, 1) - at(0, -1)).clamp_min(1e-6)
    dy = 0.5 * (at(1, 0) - at(-1, 0)) / (2 * value - at(1, 0) - at(-1, 0)).clamp_min(1e-6)
    xy = torch.stack([x + dx.clamp(-0.5, 0.5), y + dy.clamp(-0.5, 0.5)], -1).float()
    return xy, value


def focal_heatmap_loss(
    logits: torch.Tensor, target: torch.Tensor, alpha: float = 2.0, beta: float = 4.0
) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss; ``target`` holds unit-peak Gaussians."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.ge(0.999).float()
    pos_loss = -torch.log(p) * (1 - p) ** alpha * pos
    neg_loss = -torch.log(1 - p) * p**alpha * (1 - target) ** beta * (1 - pos)
    return (pos_loss.sum() + neg_loss.sum()) / pos.sum().clamp_min(1.0)


@contextlib.contextmanager
def deterministic(seed: int, threads: int | None = None) -> Iterator[None]:
    """Seed torch and make its CPU kernels deterministic for the duration of the block."""
    prev_det, prev_threads = torch.are_deterministic_algorithms_enabled(), torch.get_num_threads()
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    if threads:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(prev_det)
        torch.set_num_threads(prev_threads)


LogFn = Callable[[int, dict[str, float]], None]


def fit(
    model: nn.Module,
    batch_loss: Callable[[np.random.Generator], tuple[torch.Tensor, dict[str, float]]],
    *,
    steps: int,
    lr: float,
    weight_decay: float,
    seed: int,
    log: LogFn | None = None,
    log_every: int = 10,
    desc: str = "train",
) -> list[dict[str, float]]:
    """AdamW with a one-cycle schedule over ``steps``; ``batch_loss(rng)`` draws a batch and returns
    ``(loss, scalars)``. Returns the logged history (one dict per ``log_every`` steps, with ``step``)."""
    from tqdm.auto import tqdm

    rng = np.random.default_rng([seed, 7])
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=max(steps, 1), pct_start=0.15)
    history, t0 = [], time.perf_counter()
    model.train()
    for step in tqdm(range(steps), desc=desc, leave=False, mininterval=2.0):
        loss, scalars = batch_loss(rng)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"{desc}: loss became {loss.item()} at step {step}")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        if step % log_every == 0 or step == steps - 1:
            row = {"step": step, "loss": float(loss.detach()), **scalars, "seconds": time.perf_counter() - t0}
            history.append(row)
            if log is not None:
                log(step, row)
    model.eval()
    return history
