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
  wrist keypoints as the tokens place the hand crops (:func:`reach.tokens.build.hand_centres`'
  rule), of radius ``hand_radius`` × the forearm's length.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import cv2
import numpy as np

from reach.artifacts.body2d import SEG_CLASSES
from reach.body.coco import ELBOW, WRIST, hand_centres
from reach.perception import body_model as bm

if TYPE_CHECKING:
    from reach.perception.backends import RoomBody

#: crop px per segmentation cell that MediaPipe's selfie segmentation reads
CROP_PER_CELL = 4
#: the hand disc's radius, in forearm lengths (a hand is about 0.7 forearms long)
HAND_RADIUS = 0.45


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
