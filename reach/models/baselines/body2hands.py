"""Body2Hands baseline (Ng et al. 2021): hand pose from the upper-body (arm) motion over time,
with the hand crop's image feature where the hand is detected, as in the original.

Small-scale reimplementation of the architecture class: per frame, the view's six arm keypoints
(shoulders, elbows, wrists: (x, y) relative to the person box / its height, and confidence —
what a monocular 3D lift would be computed from; the twin has no separate monocular 3D body
estimator) and, per hand, the pretrained hand feature of its crop (``hand_feat``, the HaMeR
stand-in's) gated by whether the body backend found that wrist (confidence ≥ ``detect_conf``);
a temporal convolutional encoder over the frames (Body2Hands' 1D conv net) and one MLP head per
hand → MANO parameters and the wrist camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from reach.models.baselines.common import SingleViewBaseline, mlp, n_params

ARM_KEYPOINTS = (5, 6, 7, 8, 9, 10)  # COCO: shoulders, elbows, wrists (left, right alternating)


@dataclass(frozen=True)
class Body2HandsConfig:
    """``hand_dim`` (from the tokens): width of the hand features; temporal conv ``hidden`` ×
    ``layers`` with ``kernel``; ``detect_conf``: wrist confidence above which the crop counts."""

    hand_dim: int = 256
    hidden: int = 128
    layers: int = 3
    kernel: int = 3
    num_betas: int = 10
    detect_conf: float = 0.3
    dropout: float = 0.1


class Body2Hands(SingleViewBaseline):
    def __init__(self, cfg: Body2HandsConfig):
        super().__init__(cfg.num_betas)
        self.cfg = cfg
        d = cfg.hidden
        self.arm = nn.Linear(len(ARM_KEYPOINTS) * 3, d)
        self.image = nn.Linear(cfg.hand_dim, d)
        self.mix = nn.Linear(3 * d + 2, d)
        convs = []
        for _ in range(cfg.layers):
            convs += [nn.Conv1d(d, d, cfg.kernel, padding=cfg.kernel // 2), nn.GELU(), nn.Dropout(cfg.dropout)]
        self.temporal = nn.Sequential(*convs)
        self.heads = nn.ModuleList(mlp(d, d, n_params(cfg.num_betas)) for _ in range(2))

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        kp = batch["body_kp"][:, :, 0, list(ARM_KEYPOINTS)]  # (B, T, 6, 3)
        B, T = kp.shape[:2]
        seen = (batch["wrist_conf"][:, :, 0] >= self.cfg.detect_conf).to(kp.dtype)  # (B, T, 2)
        img = self.image(batch["hand_feat"][:, :, 0]) * seen[..., None]  # (B, T, 2, d)
        x = self.mix(torch.cat([self.arm(kp.reshape(B, T, -1)), img.reshape(B, T, -1), seen], -1))  # (B, T, d)
        h = self.temporal(x.transpose(1, 2)).transpose(1, 2) + x
        return torch.stack([self.heads[k](h) for k in range(2)], 2)
