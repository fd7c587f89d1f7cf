"""Role ``body_features`` (the paper's ResNet layer 3): a feature map of each person crop, which
the tokens ROI-align at the body keypoints (:func:`reach.tokens.build.roi_align`).

Backends (:class:`BodyFeatureBackend`; the registry: :mod:`reach.perception.backends`):

* ``reach`` (:class:`ReachBodyFeatures`): the pretrained body model's stride-16 map
  (:mod:`reach.perception.body_model`), ``feature_channels`` wide, on its own crop size.
* ``resnet`` (:class:`ResNetBodyFeatures`): a torchvision-style ResNet's layer 3 (transformers'
  ``ResNetBackbone``, stage 3: stride 16; 1024 channels for ResNet-50) from a local
  ``save_pretrained`` directory, offline — the paper's body feature. Its crops are RGB scaled to
  [0, 1] and normalised with the ImageNet mean and std, as the released ResNets were trained.

Every backend reads person crops ``(N, Hc, Wc, 3)`` BGR uint8 at its ``crop_hw`` (the body2d
region resampled by :func:`reach.perception.body_model.person_crops`; the regions are 4:3 like
both backends' crops, so nothing is stretched) and returns ``(N, channels, ⌈Hc / 16⌉, ⌈Wc / 16⌉)``
float32, deterministic, without gradients.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from reach.io.errors import FileFieldError
from reach.perception import body_model as bm
from reach.perception.nets import normalised, to_tensor

#: ImageNet's RGB mean and standard deviation (of pixel values in [0, 1])
#: the stride of every backend's map (ResNet's layer 3; the body model's encoder output)
FEATURE_STRIDE = 16


@runtime_checkable
class BodyFeatureBackend(Protocol):
    """Role ``body_features`` (the paper's ResNet layer 3), as ``tokens``, ``infer`` and ``arctic``
    call it: ``__call__(crops (N, Hc, Wc, 3) BGR uint8 person crops) -> (N, channels, ⌈Hc/16⌉,
    ⌈Wc/16⌉)`` float32 tensor; ``crop_hw`` ``(Hc, Wc)`` the crop size it reads (the body2d
    region resampled by :func:`reach.perception.body_model.person_crops`), ``channels`` its width."""

    crop_hw: tuple[int, int]
    channels: int

    def __call__(self, crops: np.ndarray) -> torch.Tensor: ...


def _check_crops(crops: np.ndarray, crop_hw: tuple[int, int], name: str) -> np.ndarray:
    crops = np.asarray(crops)
    if crops.ndim != 4 or crops.shape[1:] != (*crop_hw, 3) or crops.dtype != np.uint8:
        raise ValueError(
            f"body_features {name!r}: expected crops (N, {crop_hw[0]}, {crop_hw[1]}, 3) uint8, "
            f"got {crops.shape} {crops.dtype}"
        )
    return crops


class ReachBodyFeatures:
    """The pretrained body model's feature map (``body_features: reach``)."""

    def __init__(self, body: bm.BodyNet):
        self.body = body.eval()
        self.crop_hw: tuple[int, int] = tuple(body.cfg.crop_hw)  # type: ignore[assignment]
        self.channels = int(body.cfg.feature_channels)

    @torch.no_grad()
    def __call__(self, crops: np.ndarray) -> torch.Tensor:
        """``crops (N, Hc, Wc, 3)`` BGR uint8 → ``(N, channels, ⌈Hc/16⌉, ⌈Wc/16⌉)`` float32."""
        out: torch.Tensor = self.body(to_tensor(_check_crops(crops, self.crop_hw, "reach")))["features"]
        return out


def to_layer3(backbone):
    """A transformers ``ResNetBackbone`` (``out_features=["stage3"]``) without its stages after
    the third, in eval mode: its output is unchanged and layer 4, a quarter of ResNet-50's
    compute, is not run."""
    if list(backbone.out_features) != ["stage3"]:
        raise ValueError(f"expected a backbone with out_features ['stage3'], got {backbone.out_features}")
    backbone.encoder.stages = backbone.encoder.stages[:3]
    return backbone.eval()


class ResNetBodyFeatures:
    """A ResNet's layer 3 through transformers' ``ResNetBackbone`` (``body_features: resnet``).

    Args:
        directory: a ``save_pretrained`` directory (``config.json`` and ``model.safetensors``) of
            a transformers ResNet — a classification checkpoint such as ``microsoft/resnet-50``
            loads as its backbone; read with ``local_files_only``.
        crop_hw: the person crop it reads (px, H × W; multiples of 16); default ViTPose's 256 × 192.
    Raises:
        FileFieldError: the config is not a ResNet's, or has no stage 3.
    """

    def __init__(self, directory: str | Path, crop_hw: tuple[int, int] = (256, 192)):
        from transformers import AutoConfig, ResNetBackbone

        d = Path(directory)
        config = AutoConfig.from_pretrained(d, local_files_only=True)
        if config.model_type != "resnet" or len(config.hidden_sizes) < 3:
            raise FileFieldError(
                d / "config.json", f"model_type {config.model_type!r}: expected a ResNet with 3+ stages", "model_type"
            )
        if crop_hw[0] % FEATURE_STRIDE or crop_hw[1] % FEATURE_STRIDE:
            raise ValueError(f"body_features 'resnet': crop_hw {crop_hw} must be multiples of {FEATURE_STRIDE}")
        self.model = to_layer3(ResNetBackbone.from_pretrained(d, local_files_only=True, out_features=["stage3"]))
        self.crop_hw = (int(crop_hw[0]), int(crop_hw[1]))
        self.channels = int(config.hidden_sizes[2])

    def preprocess(self, crops: np.ndarray) -> torch.Tensor:
        """``crops (N, Hc, Wc, 3)`` BGR uint8 → ``(N, 3, Hc, Wc)`` RGB, ImageNet-normalised."""
        return normalised(_check_crops(crops, self.crop_hw, "resnet"))

    @torch.no_grad()
    def __call__(self, crops: np.ndarray) -> torch.Tensor:
        """``crops (N, Hc, Wc, 3)`` BGR uint8 → ``(N, channels, ⌈Hc/16⌉, ⌈Wc/16⌉)`` float32."""
        (stage3,) = self.model(pixel_values=self.preprocess(crops)).feature_maps
        return stage3.float()
