"""HaMeR baseline (Pavlakos et al. 2024): a ViT on the hand crop and a Transformer decoder head
that regresses MANO (single view, single frame).

Small-scale reimplementation of the architecture class: a ViT over ``patch``² patches (the
layout of the pipeline's HaMeR stand-in, :class:`reach.perception.hand_regressor.HandRegressor`,
whose backbone it starts from, as HaMeR fine-tunes its pretrained ViT), then ``head_layers``
Transformer decoder layers in which one learnable query cross-attends to the patch tokens, then
a linear layer to the parameters (6D orientation, θ, β, camera) as residuals on the means.
Left crops are mirrored in and their estimates mirrored out (HaMeR's right-hand network).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from reach.models.baselines.common import SingleViewBaseline, crop_images, mlp, n_params
from reach.perception.hand_regressor import HandRegressor, HandRegressorConfig

_PIXEL_MEAN, _PIXEL_STD = 0.45, 0.25  # the hand regressor's input normalisation (BGR)


@dataclass(frozen=True)
class HamerConfig:
    """``crop_px`` input side (set from the tokens), ViT ``patch × dim × depth × heads``, decoder
    head ``head_layers``; WiLoR adds ``refine_dim`` (its refinement MLP width) and ``mano_dir``
    (the labels' hand model it poses its first estimate with: MANO from there, None the built-in
    hand; :mod:`reach.body.hand_model`). No dropout: the ViT was pretrained without it (the hand
    regressor's default), and fine-tuning keeps it so."""

    crop_px: int = 64
    patch: int = 8
    dim: int = 128
    depth: int = 4
    heads: int = 4
    mlp_ratio: float = 2.0
    head_layers: int = 2
    num_betas: int = 10
    dropout: float = 0.0
    refine_dim: int = 128
    mano_dir: str | None = None

    def __post_init__(self) -> None:
        if self.crop_px % self.patch or self.dim % self.heads:
            raise ValueError(
                f"{type(self).__name__}: crop_px {self.crop_px} must be divisible by patch {self.patch}, "
                f"dim {self.dim} by heads {self.heads}"
            )


class ViT(nn.Module):
    """The hand regressor's ViT (its patch_embed, cls_token, pos_embed, blocks and norm, built by
    :class:`reach.perception.hand_regressor.HandRegressor` itself, without its heads):
    ``(n, 3, S, S)`` normalised crops → tokens ``(n, 1 + (S/patch)², dim)`` after every block."""

    def __init__(self, cfg: HamerConfig):
        super().__init__()
        r = HandRegressor(
            HandRegressorConfig(
                input_size=cfg.crop_px,
                patch=cfg.patch,
                dim=cfg.dim,
                depth=cfg.depth,
                heads=cfg.heads,
                mlp_ratio=cfg.mlp_ratio,
                dropout=cfg.dropout,
            )
        )
        self.patch_embed, self.cls_token, self.pos_embed = r.patch_embed, r.cls_token, r.pos_embed
        self.blocks, self.norm = r.blocks, r.norm

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        tok = self.patch_embed(x).flatten(2).transpose(1, 2)
        tok = torch.cat([self.cls_token.expand(len(tok), -1, -1), tok], 1) + self.pos_embed
        out = []
        for block in self.blocks:
            tok = block(tok)
            out.append(tok)
        out[-1] = self.norm(tok)
        return out


def load_vit(vit: ViT, regressor) -> list[str]:
    """Copy the hand regressor's ViT into ``vit`` (the same layout); a regressor of another
    shape is an error naming both."""
    if regressor is None:
        return []
    src = {
        k: v
        for k, v in regressor.state_dict().items()
        if k.split(".")[0] in ("patch_embed", "cls_token", "pos_embed", "blocks", "norm")
    }
    dst = vit.state_dict()
    bad = [k for k in dst if k not in src or src[k].shape != dst[k].shape]
    if bad:
        raise ValueError(
            f"the hand regressor's ViT does not match the baseline's (e.g. {bad[0]}): set the "
            "baseline's patch/dim/depth to the regressor's and tokens.crop_px to its input size"
        )
    vit.load_state_dict({k: src[k] for k in dst})
    return ["vit"]


def normalise(x: torch.Tensor, size: int) -> torch.Tensor:
    """[0, 1] BGR crops → the regressor's input, resized to ``size`` if the tokens differ."""
    if x.shape[-1] != size:
        x = nn.functional.interpolate(x, size=(size, size), mode="bilinear", align_corners=False)
    return (x - _PIXEL_MEAN) / _PIXEL_STD


class Hamer(SingleViewBaseline):
    mirrors = True

    def __init__(self, cfg: HamerConfig):
        super().__init__(cfg.num_betas)
        self.cfg = cfg
        self.vit = ViT(cfg)
        self.query = nn.Parameter(torch.randn(1, 1, cfg.dim) * 0.02)
        layer = nn.TransformerDecoderLayer(
            cfg.dim,
            cfg.heads,
            int(cfg.dim * cfg.mlp_ratio),
            cfg.dropout,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.decoder = nn.TransformerDecoder(layer, cfg.head_layers, norm=nn.LayerNorm(cfg.dim))
        self.head = mlp(cfg.dim, cfg.dim, n_params(cfg.num_betas))

    def load_pretrained(self, regressor=None, body=None) -> list[str]:
        return load_vit(self.vit, regressor)

    def first_estimate(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, list[torch.Tensor], torch.Tensor]:
        """``(params (n, P), ViT tokens per block, input images (n, 3, S, S))``, n = B·T·2."""
        x = normalise(crop_images(batch, mirror_left=True), self.cfg.crop_px)
        tokens = self.vit(x)
        q = self.decoder(self.query.expand(len(x), -1, -1), tokens[-1][:, 1:])
        return self.head(q[:, 0]), tokens, x

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        B, T = batch["view_ok"].shape[:2]
        return self.first_estimate(batch)[0].reshape(B, T, 2, -1)
