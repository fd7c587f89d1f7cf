"""The room-view body model: the stand-in for ViTPose (COCO-17 keypoints), SAM2 (hand
silhouettes) and ResNet layer3 (the body feature map REACH-Net ROI-aligns).

One encoder–decoder on a person crop:

* ``features``: the encoder's stride-16 map, ``feature_channels`` wide — the "body feature"
  backbone (the paper: ImageNet ResNet layer3) that the tokens ROI-align at the 17 keypoints;
* ``heat``: 17 keypoint heatmaps at stride 4 → keypoints with confidences (the heatmap peak);
* ``seg``: per-pixel classes at stride 2: 0 background, 1 body, 2 left hand, 3 right hand.

A person crop is the person box grown by ``pad`` and widened/heightened to the crop's aspect,
resampled by an affine map (:func:`crop_affine`) into ``crop_hw`` pixels. Crop px and image px
are related by that affine; every output in image px goes through its inverse.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from reach.artifacts.body2d import SEG_CLASSES
from reach.perception.nets import ConvBlock, Encoder, UpBlock, gaussian_heatmaps, heatmap_peaks, to_tensor

N_KEYPOINTS = 17
BOX_GROWTH = 0.12  # joints' extent → person box: the head top, hands and feet lie beyond the joints
#: COCO-17 index of each keypoint's mirror image (left ↔ right)
FLIP_KEYPOINTS = (0, 2, 1, 4, 3, 6, 5, 8, 7, 10, 9, 12, 11, 14, 13, 16, 15)
HEAT_STRIDE, SEG_STRIDE = 4, 2


@dataclass(frozen=True)
class BodyNetConfig:
    """``crop_hw``: person crop (px, H×W); ``widths``: encoder channels at strides 2/4/8/16;
    ``feature_channels``: width of the body feature map (a 1×1 projection of the stride-16
    stage); ``pad``: box growth before cropping; ``sigma_cells``: keypoint heatmap Gaussian
    (stride-4 cells); ``hand_weight``: CE weight of the hand classes."""

    crop_hw: tuple[int, int] = (96, 72)
    widths: tuple[int, int, int, int] = (12, 24, 48, 96)
    feature_channels: int = 256
    pad: float = 1.15
    sigma_cells: float = 1.25
    hand_weight: float = 10.0

    @classmethod
    def paper(cls) -> BodyNetConfig:
        """ViTPose's input (256×192 person crops) and the paper's 256-d body features ("256-dimensional
        visual features ... from the third block of ImageNet-pretrained ResNet": e = 256 + 1024 + 1024)."""
        return cls(crop_hw=(256, 192), widths=(64, 128, 256, 512), feature_channels=256)


class BodyNet(nn.Module):
    def __init__(self, cfg: BodyNetConfig):
        super().__init__()
        self.cfg = cfg
        c2, c4, c8, c16 = cfg.widths
        self.encoder = Encoder(cfg.widths)
        self.project = nn.Sequential(
            nn.Conv2d(c16, cfg.feature_channels, 1, bias=False),
            nn.BatchNorm2d(cfg.feature_channels),
            nn.ReLU(inplace=True),
        )
        self.up8 = UpBlock(c16, c8, c8)
        self.up4 = UpBlock(c8, c4, c4)
        self.head = ConvBlock(c4, c4)
        self.heat = nn.Conv2d(c4, N_KEYPOINTS, 1)
        self.seg = nn.Conv2d(c4, len(SEG_CLASSES), 1)
        with torch.no_grad():  # start at typical class priors (background ≫ body ≫ hands)
            self.seg.bias.copy_(torch.log(torch.tensor([0.84, 0.15, 0.005, 0.005])))
        nn.init.constant_(self.heat.bias, 0.0)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """``x (B, 3, Hc, Wc)`` → ``features (B, F, Hc/16, Wc/16)``, ``heat (B, 17, Hc/4, Wc/4)``,
        ``seg (B, 4, Hc/2, Wc/2)`` logits (predicted at stride 4, bilinearly upsampled)."""
        f = self.encoder(x)
        y = self.head(self.up4(self.up8(f[16], f[8]), f[4]))
        seg = F.interpolate(self.seg(y), size=f[2].shape[-2:], mode="bilinear", align_corners=False)
        return {"features": self.project(f[16]), "heat": self.heat(y), "seg": seg}


def crop_box(cfg: BodyNetConfig, person_box: np.ndarray) -> np.ndarray:
    """Person boxes ``(..., 4)`` xyxy px → the crop regions ``(..., 4)``: grown by ``pad`` about
    the centre and extended along one axis to the crop's aspect."""
    return grow_box(person_box, cfg.pad, cfg.crop_hw)


def grow_box(person_box: np.ndarray, pad: float, out_hw: tuple[int, int]) -> np.ndarray:
    """Boxes ``(..., 4)`` xyxy px grown by ``pad`` about their centres, then extended along one
    axis to the aspect of an ``out_hw`` (h, w) crop (top-down pose estimators' box rule)."""
    b = np.asarray(person_box, float)
    c = 0.5 * (b[..., :2] + b[..., 2:])
    wh = (b[..., 2:] - b[..., :2]) * pad
    aspect = out_hw[1] / out_hw[0]  # w / h
    w = np.maximum(wh[..., 0], wh[..., 1] * aspect)
    h = w / aspect
    return np.stack([c[..., 0] - w / 2, c[..., 1] - h / 2, c[..., 0] + w / 2, c[..., 1] + h / 2], -1)


def crop_affine(region: np.ndarray, out_hw: tuple[int, int]) -> np.ndarray:
    """2×3 affine mapping image px to crop px for one region ``(4,)`` xyxy. Pixel ``i`` is centred
    at ``i`` and spans ``i ± 0.5``; the region's edges x0..x1 become the crop's edges -0.5..Wc-0.5."""
    x0, y0, x1, y1 = np.asarray(region, float)
    sx, sy = out_hw[1] / (x1 - x0), out_hw[0] / (y1 - y0)
    return np.array([[sx, 0.0, -x0 * sx - 0.5], [0.0, sy, -y0 * sy - 0.5]])


def image_to_crop(region: np.ndarray, out_hw: tuple[int, int], xy: np.ndarray) -> np.ndarray:
    """Image px ``(..., 2)`` → crop px of ``region``."""
    A = crop_affine(region, out_hw)
    return np.asarray(xy, float) @ A[:, :2].T + A[:, 2]


def crop_to_image(region: np.ndarray, out_hw: tuple[int, int], xy: np.ndarray) -> np.ndarray:
    """Crop px ``(..., 2)`` of ``region`` → image px (the inverse of :func:`image_to_crop`)."""
    A = crop_affine(region, out_hw)
    return (np.asarray(xy, float) - A[:, 2]) / np.diag(A[:, :2])


def person_crops(
    image: np.ndarray, regions: np.ndarray, out_hw: tuple[int, int], interpolation: int = cv2.INTER_LINEAR
) -> np.ndarray:
    """Crops ``(N, Hc, Wc, ...)`` of ``image`` for ``regions (N, 4)`` (outside the image: black)."""
    return np.stack(
        [
            cv2.warpAffine(
                image,
                crop_affine(r, out_hw),
                (out_hw[1], out_hw[0]),
                flags=interpolation,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
            for r in np.atleast_2d(regions)
        ]
    )


def targets(cfg: BodyNetConfig, keypoints_crop: np.ndarray, seg: np.ndarray) -> dict[str, torch.Tensor]:
    """Training targets: keypoints ``(N, 17, 2)`` crop px (NaN: unlabelled) and segmentation
    ``(N, Hc/2, Wc/2)`` uint8 classes."""
    h, w = cfg.crop_hw[0] // HEAT_STRIDE, cfg.crop_hw[1] // HEAT_STRIDE
    cells = (np.asarray(keypoints_crop, float) + 0.5) / HEAT_STRIDE - 0.5
    return {
        "heat": torch.from_numpy(gaussian_heatmaps(cells, (h, w), cfg.sigma_cells)),
        "labelled": torch.from_numpy(np.isfinite(cells).all(-1)),
        "seg": torch.from_numpy(np.asarray(seg, np.int64)),
    }


def loss(
    cfg: BodyNetConfig, out: dict[str, torch.Tensor], tgt: dict[str, torch.Tensor]
) -> tuple[torch.Tensor, dict[str, float]]:
    """Heatmap MSE (×100, over labelled keypoints) + class-weighted segmentation CE."""
    m = tgt["labelled"][..., None, None].float()
    heat = 100.0 * ((out["heat"] - tgt["heat"]) ** 2 * m).sum() / (m.sum() * out["heat"][0, 0].numel()).clamp_min(1.0)
    weight = torch.tensor([1.0, 1.0, cfg.hand_weight, cfg.hand_weight])
    seg = F.cross_entropy(out["seg"], tgt["seg"], weight=weight)
    return heat + seg, {"heat": float(heat.detach()), "seg": float(seg.detach())}


@dataclass(frozen=True)
class BodyPrediction:
    """Per crop: ``keypoints (N, 17, 3)`` image px + confidence in [0, 1]; ``seg (N, Hc/2, Wc/2)``
    uint8 classes of :data:`SEG_CLASSES` over the crop ``regions (N, 4)`` (image px xyxy);
    ``features (N, F, Hc/16, Wc/16)`` float32 when asked for, else None."""

    keypoints: np.ndarray
    seg: np.ndarray
    regions: np.ndarray
    features: np.ndarray | None = None


@torch.no_grad()
def predict(model: BodyNet, image: np.ndarray, person_boxes: np.ndarray, *, features: bool = False) -> BodyPrediction:
    """Run the body model on crops of one frame ``image (H, W, 3)`` BGR uint8 around
    ``person_boxes (N, 4)`` xyxy px."""
    model.eval()
    cfg = model.cfg
    regions = crop_box(cfg, np.atleast_2d(person_boxes))
    out = model(to_tensor(person_crops(image, regions, cfg.crop_hw)))
    return decode(cfg, out, regions, features)


@torch.no_grad()
def predict_frames(
    model: BodyNet, frames: np.ndarray, person_boxes: np.ndarray, *, features: bool = False, batch: int = 64
) -> BodyPrediction:
    """Run the body model on one person per frame: ``frames (N, H, W, 3)`` BGR uint8 and their
    ``person_boxes (N, 4)`` xyxy px, in batches of ``batch`` crops."""
    model.eval()
    cfg = model.cfg
    regions = crop_box(cfg, person_boxes)
    crops = np.concatenate([person_crops(f, r[None], cfg.crop_hw) for f, r in zip(frames, regions)])
    outs = [model(to_tensor(crops[i : i + batch])) for i in range(0, len(crops), batch)]
    return decode(cfg, {k: torch.cat([o[k] for o in outs]) for k in outs[0]}, regions, features)


def decode(
    cfg: BodyNetConfig, out: dict[str, torch.Tensor], regions: np.ndarray, features: bool = False
) -> BodyPrediction:
    """Network outputs of crops over ``regions (N, 4)`` → :class:`BodyPrediction` in image px."""
    xy, value = heatmap_peaks(out["heat"])
    crop_xy = HEAT_STRIDE * (xy.numpy() + 0.5) - 0.5
    img_xy = np.stack([crop_to_image(r, cfg.crop_hw, p) for r, p in zip(regions, crop_xy)])
    conf = value.clamp(0, 1).numpy()[..., None]
    return BodyPrediction(
        keypoints=np.concatenate([img_xy, conf], -1),
        seg=out["seg"].argmax(1).numpy().astype(np.uint8),
        regions=np.asarray(regions, float),
        features=out["features"].numpy() if features else None,
    )
