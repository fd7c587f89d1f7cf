"""WiLoR baseline (Potamias et al. 2025): a HaMeR-like first estimate refined from image-aligned
multi-scale features (single view, single frame).

Small-scale reimplementation of the architecture class: the :mod:`hamer` ViT and decoder head
give a first MANO + camera estimate; its 21 joints are posed and projected into the crop; at
each projection the refinement samples (bilinearly) three feature maps — the backbone's two
(the ViT's patch tokens after its middle and last block, or the CNN's stride-8 and stride-16
maps) and a stride-4 convolutional map of the crop — and an MLP over the 21 concatenated joint
features predicts a residual update of all the parameters (WiLoR's refinement module, one
iteration).
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from reach.body.hand import HandLayer
from reach.body.hand_model import HandModel
from reach.geometry.rotations import sixd_to_matrix
from reach.models.baselines.common import N_POSE, PARAMS, mlp, n_params
from reach.models.baselines.hamer import Hamer, HamerConfig

WilorConfig = HamerConfig


class Wilor(Hamer):
    def __init__(self, cfg: HamerConfig):
        super().__init__(cfg)
        c4 = 32
        self.fine = nn.Sequential(nn.Conv2d(3, c4, 3, 2, 1), nn.GELU(), nn.Conv2d(c4, c4, 3, 2, 1), nn.GELU())
        width = sum(self.backbone.map_channels) + c4
        self.refine = mlp(21 * width + n_params(cfg.num_betas), cfg.refine_dim, n_params(cfg.num_betas))
        # the mirrored estimates are all right hands: pose their joints with the labels' right hand
        hand_model = HandModel(None if cfg.mano_dir is None else Path(cfg.mano_dir))
        self.right = HandLayer(hand_model.data("right"), flat_hand_mean=True)

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        cfg = self.cfg
        B, T = batch["view_ok"].shape[:2]
        p0, maps, x = self.first_estimate(batch)
        n, nb = len(p0), cfg.num_betas
        pose = self.pose_mean[1] + p0[:, 6 : 6 + N_POSE]  # right-hand-like: the right hand's mean
        betas = self.betas_mean[1] + p0[:, PARAMS : PARAMS + nb]
        J = self.right(torch.zeros(n, 3, dtype=p0.dtype), pose, betas).joints
        J = J - J[:, :1]
        O = sixd_to_matrix(p0[:, :6] + self.sixd_base)
        angle = batch["crop_angle"][:, :, 0].clamp_min(1e-3).repeat_interleave(2, 1).reshape(n)  # (n,)
        depth = 0.85 / angle * torch.exp(p0[:, PARAMS + nb].clamp(-3, 3))
        t = torch.stack([0.1 * p0[:, PARAMS + nb + 1], 0.1 * p0[:, PARAMS + nb + 2], depth], -1)
        X = torch.einsum("nij,nkj->nki", O, J) + t[:, None]
        # normalised crop coordinates in [-1, 1] across the crop (grid_sample's convention)
        uv = X[..., :2] / X[..., 2:].clamp_min(0.05) / torch.tan(angle / 2)[:, None, None]
        grid = uv.clamp(-2, 2)[:, None]  # (n, 1, 21, 2)
        maps = [*maps, self.fine(x)]
        feats = torch.cat([F.grid_sample(m, grid, align_corners=False)[:, :, 0] for m in maps], 1)  # (n, C, 21)
        dp = self.refine(torch.cat([feats.transpose(1, 2).reshape(n, -1), p0], -1))
        return (p0 + dp).reshape(B, T, 2, -1)
