"""Role ``segmentation`` (the paper's SAM2): the body and hand classes
(:data:`reach.artifacts.body2d.SEG_CLASSES`) over the body model's crop region of each person,
from which ``body2d`` takes the hand boxes and hand sizes.

Backends (:class:`SegmentationBackend`; the registry: :mod:`reach.perception.backends`):

* ``body`` (:class:`BodySegmentation`): the ``body`` backend's own segmentation, nothing else
  runs — the pretrained body model's segmentation head (``body: reach``, ``vitpose``, ``onnx``)
  or MediaPipe Pose's person mask and hand landmarks (``body: mediapipe``).
* ``mediapipe`` (:class:`MediaPipeSegmentation`, the optional extra): MediaPipe's selfie
  segmentation (the bundled general model) on the region crop for the person mask; a hand class
  where that mask lies within a disc about the hand's centre, extrapolated from the elbow and
  wrist keypoints as the tokens place the hand crops (:func:`reach.body.coco.hand_centres`'
  rule), of radius ``hand_radius`` × the forearm's length.
* ``sam2`` (:class:`Sam2Segmentation`, the ``transformers`` extra and user-supplied weights): the
  paper's SAM 2 through transformers' ``Sam2Model`` from a local ``save_pretrained`` directory
  (e.g. ``facebook/sam2.1-hiera-tiny``), prompted on each person's region with three boxes — the
  person (its keypoints' extent) and each hand (the bounding square of the disc above).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import cv2
import numpy as np
import torch

from reach.artifacts.body2d import SEG_CLASSES
from reach.body.coco import ELBOW, WRIST, hand_centres
from reach.io.errors import FileFieldError
from reach.perception import body_model as bm
from reach.perception.nets import normalised

if TYPE_CHECKING:
    from reach.perception.backends import RoomBody

#: crop px per segmentation cell that MediaPipe's selfie segmentation reads
CROP_PER_CELL = 4
#: the hand disc's radius, in forearm lengths (a hand is about 0.7 forearms long)
HAND_RADIUS = 0.45
#: the person box prompt: the keypoints' extent grown by this share of its size on every side
#: (the keypoints stop at the eyes, wrists and ankles; the body goes beyond them)
PERSON_MARGIN = 0.15
#: SAM 2's input side must be a multiple of this (its patch stride 4 × its first window 8)
INPUT_MULTIPLE = 32


@runtime_checkable
class SegmentationBackend(Protocol):
    """Role ``segmentation`` (the paper's SAM2), as ``body2d`` and ``infer`` call it:
    ``__call__(frames (B, H, W, 3) BGR uint8 of one camera, body: RoomBody) -> seg (B, h, w)``
    uint8 classes over ``body.regions`` at ``body.seg``'s size (zeros where no person)."""

    def __call__(self, frames: np.ndarray, body: RoomBody) -> np.ndarray: ...


class BodySegmentation:
    """``segmentation: body``: the body backend's own (:attr:`RoomBody.seg`)."""

    def __call__(self, frames: np.ndarray, body: RoomBody) -> np.ndarray:
        return body.seg


def hand_discs(keypoints: np.ndarray, region: np.ndarray, seg_hw: tuple[int, int], hand_radius: float) -> np.ndarray:
    """``(2, h, w)`` bool: per hand (left, right) the cells of a ``seg_hw`` grid over ``region``
    (image px, xyxy) within ``hand_radius`` forearm lengths of the hand centre
    (:func:`reach.body.coco.hand_centres`) of ``keypoints (17, 3)`` (image px; all False where
    the elbow or wrist is NaN)."""
    h, w = seg_hw
    out = np.zeros((2, h, w), bool)
    cells = np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1).reshape(-1, 2).astype(np.float64)
    centres_img = bm.crop_to_image(region, seg_hw, cells).reshape(h, w, 2)  # each cell's centre, image px
    centres = hand_centres(np.asarray(keypoints, float)[None])[0]
    for k, side in enumerate(("left", "right")):
        if not np.isfinite(centres[k]).all():
            continue
        forearm = float(np.linalg.norm(keypoints[WRIST[side], :2] - keypoints[ELBOW[side], :2]))
        out[k] = np.linalg.norm(centres_img - centres[k], axis=-1) <= hand_radius * forearm
    return out


class MediaPipeSegmentation:
    """``segmentation: mediapipe`` (module docstring): MediaPipe selfie segmentation (0.10.x,
    ``model_selection`` 0, the general model, offline) on each person's region, resampled to
    ``CROP_PER_CELL`` crop px per cell; ``threshold`` on its person probability."""

    def __init__(self, hand_radius: float = HAND_RADIUS, threshold: float = 0.5):
        from reach.perception.backends import import_mediapipe  # here: the registry imports this module

        mp = import_mediapipe("segmentation")
        self._model = mp.solutions.selfie_segmentation.SelfieSegmentation(model_selection=0)
        self.hand_radius, self.threshold = hand_radius, threshold

    def __call__(self, frames: np.ndarray, body: RoomBody) -> np.ndarray:
        seg = np.zeros_like(body.seg)
        h, w = seg.shape[1:]
        for i in np.flatnonzero(np.isfinite(body.regions).all(1)):
            crop = bm.person_crops(frames[i], body.regions[i][None], (CROP_PER_CELL * h, CROP_PER_CELL * w))[0]
            prob = self._model.process(np.ascontiguousarray(crop[..., ::-1])).segmentation_mask
            if prob is None:
                continue
            person = cv2.resize(np.asarray(prob, np.float32), (w, h), interpolation=cv2.INTER_AREA) > self.threshold
            seg[i][person] = SEG_CLASSES.index("body")
            discs = hand_discs(body.keypoints[i], body.regions[i], (h, w), self.hand_radius)
            for k, name in enumerate(("left_hand", "right_hand")):
                seg[i][person & discs[k]] = SEG_CLASSES.index(name)
        return seg


def sam2_input_size(config, size: int):
    """``config`` (transformers' ``Sam2Config``, changed in place and returned) for a
    ``size``² input: the image encoder's input, its three feature maps (strides 4, 8, 16) and the
    prompt encoder's coordinate frame. No weight's shape depends on them."""
    config.vision_config.backbone_config.image_size = [size, size]
    config.vision_config.backbone_feature_sizes = [[size // stride] * 2 for stride in (4, 8, 16)]
    config.prompt_encoder_config.image_size = size
    return config


def hand_boxes(keypoints: np.ndarray, hand_radius: float) -> np.ndarray:
    """``(2, 4)`` xyxy image px: per hand (left, right) the bounding square of its
    :func:`hand_discs` disc about the hand centre of ``keypoints (17, 3)`` (image px; NaN where
    the elbow or wrist is NaN)."""
    kp = np.asarray(keypoints, float)
    centres = hand_centres(kp[None])[0]
    out = np.full((2, 4), np.nan)
    for k, side in enumerate(("left", "right")):
        r = hand_radius * float(np.linalg.norm(kp[WRIST[side], :2] - kp[ELBOW[side], :2]))
        out[k] = [centres[k, 0] - r, centres[k, 1] - r, centres[k, 0] + r, centres[k, 1] + r]
    return out


def person_box(keypoints: np.ndarray, region: np.ndarray, margin: float = PERSON_MARGIN) -> np.ndarray:
    """``(4,)`` xyxy image px: the extent of the finite ``keypoints (17, 3)`` grown by ``margin``
    of its width and height on every side and clipped to ``region``; the region itself where
    fewer than two keypoints are finite."""
    xy = np.asarray(keypoints, float)[:, :2]
    xy = xy[np.isfinite(xy).all(1)]
    if len(xy) < 2:
        return np.asarray(region, float).copy()
    lo, hi = xy.min(0), xy.max(0)
    grow = margin * (hi - lo)
    box = np.concatenate([lo - grow, hi + grow])
    return np.clip(box, np.tile(region[:2], 2), np.tile(region[2:], 2))


class Sam2Segmentation:
    """``segmentation: sam2`` (module docstring): SAM 2 on each person's region, prompted with
    the :func:`person_box` and the two :func:`hand_boxes`.

    Each region is resampled to the model's square input (stretched, as SAM 2's image processor
    resizes: bilinear, RGB in [0, 1], ImageNet-normalised); one image embedding per person feeds
    the mask decoder three box prompts at once (``multimask_output=False``, SAM 2's single best
    mask). A prompt's mask counts where its logit is positive and its object score says an
    object is there; its logits are area-averaged onto the ``body.seg`` grid. Classes: ``body``
    on the person's mask, then each hand's class where the hand's mask lies inside its box (the
    larger logit where the two hands' overlap).

    Args:
        directory: a ``save_pretrained`` directory of transformers' ``Sam2Model`` (``config.json``
            and ``model.safetensors``), read with ``local_files_only``.
        input_size: the square input, px (a multiple of 32); default the checkpoint's (1024 for
            the released models). A room view's person is a few hundred px at most, so 512
            resamples the crop no coarser than the frame and costs a fifth of 1024's
            (``bench/backend_timing.py``); the weights do not depend on it (Hiera interpolates its
            positional embedding to the input).
        hand_radius: the hand box's half side, in forearm lengths.
        person_margin: :func:`person_box`'s margin.
        batch: persons per forward pass.
    Raises:
        FileFieldError: the config is not SAM 2's (``model_type`` ``sam2``), or its image encoder
            and prompt encoder disagree on the input size.
        ValueError: ``input_size`` is not a positive multiple of 32.
    """

    def __init__(
        self,
        directory: str | Path,
        input_size: int | None = None,
        hand_radius: float = HAND_RADIUS,
        person_margin: float = PERSON_MARGIN,
        batch: int = 4,
    ):
        from transformers import AutoConfig, Sam2Model

        d = Path(directory)
        config = AutoConfig.from_pretrained(d, local_files_only=True)
        if config.model_type != "sam2":
            raise FileFieldError(d / "config.json", f"model_type {config.model_type!r}: expected 'sam2'", "model_type")
        size = config.prompt_encoder_config.image_size
        if list(config.vision_config.backbone_config.image_size) != [size, size]:
            raise FileFieldError(
                d / "config.json",
                f"image encoder input {config.vision_config.backbone_config.image_size} differs from the "
                f"prompt encoder's {size}",
                "vision_config.backbone_config.image_size",
            )
        if input_size is not None:
            if input_size <= 0 or input_size % INPUT_MULTIPLE:
                raise ValueError(
                    f"segmentation 'sam2': input_size {input_size} must be a positive multiple of {INPUT_MULTIPLE}"
                )
            size = int(input_size)
            sam2_input_size(config, size)
        self.model = Sam2Model.from_pretrained(d, config=config, local_files_only=True).eval()
        self.input_size = int(size)
        self.hand_radius, self.person_margin, self.batch = hand_radius, person_margin, int(batch)

    def preprocess(self, crops: np.ndarray) -> torch.Tensor:
        """``crops (N, S, S, 3)`` BGR uint8 at the model's input size → ``(N, 3, S, S)`` float32
        RGB, rescaled to [0, 1] and ImageNet-normalised (SAM 2's image processor's values)."""
        return normalised(crops)

    def prompts(self, body: RoomBody, index: np.ndarray) -> np.ndarray:
        """``(len(index), 3, 4)`` xyxy box prompts in model-input px (person, left hand, right
        hand) for the persons ``index`` of ``body``; NaN rows for a hand with no elbow or wrist."""
        S = (self.input_size, self.input_size)
        out = np.empty((len(index), 3, 4))
        for j, i in enumerate(index):
            boxes = np.vstack(
                [
                    person_box(body.keypoints[i], body.regions[i], self.person_margin),
                    hand_boxes(body.keypoints[i], self.hand_radius),
                ]
            )
            out[j] = bm.image_to_crop(body.regions[i], S, boxes.reshape(-1, 2)).reshape(3, 4)
        return out

    @torch.no_grad()
    def __call__(self, frames: np.ndarray, body: RoomBody) -> np.ndarray:
        seg = np.zeros_like(body.seg)
        h, w = seg.shape[1:]
        S = (self.input_size, self.input_size)
        people = np.flatnonzero(np.isfinite(body.regions).all(1))
        for start in range(0, len(people), self.batch):
            index = people[start : start + self.batch]
            crops = np.stack([bm.person_crops(frames[i], body.regions[i][None], S)[0] for i in index])
            boxes = self.prompts(body, index)
            missing = ~np.isfinite(boxes).all(-1)  # (n, 3)
            boxes[missing] = boxes[:, :1].repeat(3, 1)[missing]  # a placeholder prompt, its mask dropped
            out = self.model(
                pixel_values=self.preprocess(crops),
                input_boxes=torch.as_tensor(boxes, dtype=torch.float32),
                multimask_output=False,
            )
            logits = torch.nn.functional.adaptive_avg_pool2d(out.pred_masks[:, :, 0], (h, w)).numpy()  # (n, 3, h, w)
            present = (out.object_score_logits[:, :, 0] > 0).numpy() & ~missing
            for j, i in enumerate(index):
                seg[i] = sam2_classes(logits[j], present[j], boxes[j], self.input_size)
        return seg


def sam2_classes(logits: np.ndarray, present: np.ndarray, boxes: np.ndarray, input_size: int) -> np.ndarray:
    """``(h, w)`` uint8 :data:`SEG_CLASSES` from SAM 2's three prompts on one person.

    Args:
        logits: ``(3, h, w)`` mask logits of the person, left-hand and right-hand prompts on the
            seg grid (over the model's ``input_size``² input).
        present: ``(3,)`` bool, whether each prompt's mask counts (an object there, a real prompt).
        boxes: ``(3, 4)`` the prompts' xyxy boxes, model-input px.
    Returns:
        ``body`` where the person's logit is positive; a hand's class where its logit is positive
        inside its box, the larger logit's where both hands' are; else ``background``.
    """
    h, w = logits.shape[1:]
    masks = (logits > 0) & np.asarray(present, bool)[:, None, None]
    cells = _cell_centres((h, w), (input_size, input_size))
    left, right = (_inside(cells, boxes[k]) & masks[k] for k in (1, 2))
    left_wins = logits[1] >= logits[2]
    seg = np.zeros((h, w), np.uint8)
    seg[masks[0]] = SEG_CLASSES.index("body")
    seg[left & (left_wins | ~right)] = SEG_CLASSES.index("left_hand")
    seg[right & ~(left & left_wins)] = SEG_CLASSES.index("right_hand")
    return seg


def _cell_centres(seg_hw: tuple[int, int], size_hw: tuple[int, int]) -> np.ndarray:
    """``(h, w, 2)`` xy: the centres of a ``seg_hw`` grid's cells in px of an image ``size_hw``."""
    (h, w), (H, W) = seg_hw, size_hw
    u = (np.arange(w) + 0.5) * W / w - 0.5
    v = (np.arange(h) + 0.5) * H / h - 0.5
    return np.stack(np.meshgrid(u, v), -1)


def _inside(xy: np.ndarray, box: np.ndarray) -> np.ndarray:
    """``xy (..., 2)`` within the xyxy ``box``."""
    return (xy[..., 0] >= box[0]) & (xy[..., 0] <= box[2]) & (xy[..., 1] >= box[1]) & (xy[..., 1] <= box[3])
