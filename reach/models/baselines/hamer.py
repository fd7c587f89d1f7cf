"""HaMeR baseline (Pavlakos et al. 2024): a pretrained backbone on the hand crop and a Transformer
decoder head that regresses MANO (single view, single frame).

Small-scale reimplementation of the architecture class: the backbone of the pipeline's HaMeR
stand-in, :class:`reach.perception.hand_regressor.HandRegressor`, which it starts from, as HaMeR
fine-tunes its pretrained ViT (``backbone`` ``vit``: its patch tokens; ``cnn``: the cells of
its stride-16 map, projected to ``dim``), then ``head_layers`` Transformer decoder layers in
which one learnable query cross-attends to those tokens, then a linear layer to the parameters
(6D orientation, θ, β, camera) as residuals on the means. Left crops are mirrored in and their
estimates mirrored out (HaMeR's right-hand network).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import nn

from reach.models.baselines.common import SingleViewBaseline, crop_images, mlp, n_params
from reach.perception.hand_regressor import HandRegressor, HandRegressorConfig

_PIXEL_MEAN, _PIXEL_STD = 0.45, 0.25  # the hand regressor's input normalisation (BGR)


@dataclass(frozen=True)
class HamerConfig:
    """``crop_px`` input side (set from the tokens), the hand regressor's ``backbone`` (``vit``:
    ``patch × dim × depth × heads``; ``cnn``: ``cnn_widths``, its tokens projected to ``dim``),
    decoder head ``head_layers`` of width ``dim``; WiLoR adds ``refine_dim`` (its refinement MLP
    width) and ``mano_dir`` (the labels' hand model it poses its first estimate with: MANO from
    there, None the built-in hand; :mod:`reach.body.hand_model`). No dropout: the backbone was
    pretrained without it (the hand regressor's default), and fine-tuning keeps it so."""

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
    backbone: str = "vit"
    cnn_widths: tuple[int, int, int, int] = (32, 64, 128, 256)

    def __post_init__(self) -> None:
        if self.crop_px % self.patch or self.dim % self.heads:
            raise ValueError(
                f"{type(self).__name__}: crop_px {self.crop_px} must be divisible by patch {self.patch}, "
                f"dim {self.dim} by heads {self.heads}"
            )

    def following(self, r: HandRegressorConfig) -> HamerConfig:
        """This config with the backbone and input size of the hand regressor ``r`` (the one it
        starts from; :meth:`regressor_config` is the way back)."""
        return replace(
            self,
            crop_px=r.input_size,
            patch=r.patch,
            dim=r.dim,
            depth=r.depth,
            heads=r.heads,
            mlp_ratio=r.mlp_ratio,
            backbone=r.backbone,
            cnn_widths=tuple(r.cnn_widths),
        )

    def regressor_config(self) -> HandRegressorConfig:
        """The hand regressor whose backbone this baseline's is (and starts from)."""
        return HandRegressorConfig(
            input_size=self.crop_px,
            patch=self.patch,
            dim=self.dim,
            depth=self.depth,
            heads=self.heads,
            mlp_ratio=self.mlp_ratio,
            dropout=self.dropout,
            backbone=self.backbone,
            cnn_widths=self.cnn_widths,
        )


class Backbone(nn.Module):
    """The hand regressor's backbone, built by :class:`reach.perception.hand_regressor.HandRegressor`
    itself without its heads: ``(n, 3, S, S)`` normalised crops → ``(tokens (n, L, dim), maps)``,
    the tokens the decoder attends to and two feature maps ``(n, C, h, w)`` for WiLoR's
    refinement (of :attr:`map_channels` channels): the ViT's patch tokens after its middle and
    last block, or the CNN's stride-8 and stride-16 maps (whose 16-cells, projected to ``dim``,
    are its tokens)."""

    #: the regressor's parameter groups this backbone holds (what :func:`load_backbone` copies)
    GROUPS = {"vit": ("patch_embed", "cls_token", "pos_embed", "blocks", "norm"), "cnn": ("encoder",)}

    def __init__(self, cfg: HamerConfig):
        super().__init__()
        self.cfg = cfg
        r = HandRegressor(cfg.regressor_config())
        if cfg.backbone == "cnn":
            self.encoder = r.encoder
            self.project = nn.Linear(cfg.cnn_widths[3], cfg.dim)
            self.map_channels = (cfg.cnn_widths[2], cfg.cnn_widths[3])
        else:
            self.patch_embed, self.cls_token, self.pos_embed = r.patch_embed, r.cls_token, r.pos_embed
            self.blocks, self.norm = r.blocks, r.norm
            self.map_channels = (cfg.dim, cfg.dim)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        n = len(x)
        if self.cfg.backbone == "cnn":
            f = self.encoder(x)
            return self.project(f[16].flatten(2).transpose(1, 2)), [f[8], f[16]]
        tok = self.patch_embed(x).flatten(2).transpose(1, 2)
        tok = torch.cat([self.cls_token.expand(n, -1, -1), tok], 1) + self.pos_embed
        after = []
        for block in self.blocks:
            tok = block(tok)
            after.append(tok)
        after[-1] = self.norm(tok)
        g = self.cfg.crop_px // self.cfg.patch
        maps = [t[:, 1:].transpose(1, 2).reshape(n, self.cfg.dim, g, g) for t in (after[len(after) // 2], after[-1])]
        return after[-1][:, 1:], maps


def load_backbone(backbone: Backbone, regressor) -> list[str]:
    """Copy the hand regressor's backbone into ``backbone`` (the same layout); a regressor of
    another kind or shape is an error naming both."""
    if regressor is None:
        return []
    groups = Backbone.GROUPS[backbone.cfg.backbone]
    src = {k: v for k, v in regressor.state_dict().items() if k.split(".")[0] in groups}
    dst = {k: v for k, v in backbone.state_dict().items() if k.split(".")[0] in groups}
    bad = [k for k in dst if k not in src or src[k].shape != dst[k].shape]
    if bad or not src:
        raise ValueError(
            f"the hand regressor's backbone ({regressor.cfg.backbone}) does not match the baseline's "
            f"({backbone.cfg.backbone}, e.g. {bad[0] if bad else groups[0]}): take the baseline's backbone, "
            "patch/dim/depth or widths from the regressor and tokens.crop_px from its input size"
        )
    backbone.load_state_dict(src, strict=False)
    return ["backbone"]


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
        self.backbone = Backbone(cfg)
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
        return load_backbone(self.backbone, regressor)

    def first_estimate(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, list[torch.Tensor], torch.Tensor]:
        """``(params (n, P), the backbone's two feature maps, input images (n, 3, S, S))``, n = B·T·2."""
        x = normalise(crop_images(batch, mirror_left=True), self.cfg.crop_px)
        tokens, maps = self.backbone(x)
        q = self.decoder(self.query.expand(len(x), -1, -1), tokens)
        return self.head(q[:, 0]), maps, x

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        B, T = batch["view_ok"].shape[:2]
        return self.first_estimate(batch)[0].reshape(B, T, 2, -1)
