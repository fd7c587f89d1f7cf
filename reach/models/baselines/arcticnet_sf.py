"""ArcticNet-SF baseline (Fan et al. 2023, without the object decoder): a CNN regressor on the
crop (single view, single frame).

Small-scale reimplementation of the architecture class: a convolutional backbone (ArcticNet's
ImageNet ResNet; here the pipeline's own pretrained CNN, the body network's encoder, when its
widths match), global average pooling, and per hand an HMR-style iterative error-feedback
regressor (``iterations`` MLP updates of the parameter vector from [feature, current estimate]).
ArcticNet has a MANO head per hand, so crops are not mirrored; the hand side selects the head.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from reach.models.baselines.common import SingleViewBaseline, crop_images, mlp, n_params
from reach.perception.nets import Encoder


@dataclass(frozen=True)
class ArcticConfig:
    """``crop_px`` (from the tokens); CNN ``widths`` at strides 2/4/8/16 (the body network's, to
    start from it); regressor ``hidden`` width and ``iterations``; LSTM ``lstm_hidden``."""

    crop_px: int = 64
    widths: tuple[int, int, int, int] = (12, 24, 48, 96)
    hidden: int = 256
    iterations: int = 3
    num_betas: int = 10
    lstm_hidden: int = 256


def load_encoder(encoder: Encoder, body) -> list[str]:
    """Copy the body network's encoder (a ``BodyNet``) into ``encoder`` (same widths required)."""
    if body is None:
        return []
    src, dst = body.encoder.state_dict(), encoder.state_dict()
    bad = [k for k in dst if k not in src or src[k].shape != dst[k].shape]
    if bad:
        raise ValueError(
            f"the body network's encoder does not match the baseline's widths (e.g. {bad[0]}): set "
            "the baseline's widths to the body network's"
        )
    encoder.load_state_dict(src)
    return ["encoder"]


class IterativeRegressor(nn.Module):
    """HMR's iterative error feedback: ``p ← p + MLP([f, p])`` ``iterations`` times from ``p = 0``."""

    def __init__(self, d_feat: int, hidden: int, n_out: int, iterations: int):
        super().__init__()
        self.iterations = iterations
        self.step = mlp(d_feat + n_out, hidden, n_out)

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        p = f.new_zeros(*f.shape[:-1], self.step[-1].out_features)
        for _ in range(self.iterations):
            p = p + self.step(torch.cat([f, p], -1))
        return p


class ArcticNetSF(SingleViewBaseline):
    def __init__(self, cfg: ArcticConfig):
        super().__init__(cfg.num_betas)
        self.cfg = cfg
        self.encoder = Encoder(tuple(cfg.widths))
        self.regressors = nn.ModuleList(
            IterativeRegressor(self.feature_dim, cfg.hidden, n_params(cfg.num_betas), cfg.iterations) for _ in range(2)
        )

    @property
    def feature_dim(self) -> int:
        return self.cfg.widths[-1]

    def load_pretrained(self, regressor=None, body=None) -> list[str]:
        return load_encoder(self.encoder, body)

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(B, T, 2, C)`` pooled CNN features of both hands' crops (RGB, as the body network)."""
        B, T = batch["view_ok"].shape[:2]
        x = crop_images(batch, mirror_left=False).flip(1)  # BGR → RGB
        if x.shape[-1] != self.cfg.crop_px:
            x = nn.functional.interpolate(x, size=(self.cfg.crop_px,) * 2, mode="bilinear", align_corners=False)
        f = self.encoder(x)[16].mean((-2, -1))
        return f.reshape(B, T, 2, -1)

    def regress(self, f: torch.Tensor) -> torch.Tensor:
        """``(B, T, 2, C)`` → ``(B, T, 2, P)`` with each hand's own head."""
        return torch.stack([self.regressors[h](f[:, :, h]) for h in range(2)], 2)

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.regress(self.features(batch))
