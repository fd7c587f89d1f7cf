"""Top-down body keypoint models a user supplies, as ``body`` backends: ViTPose through
transformers (``vitpose``) and any ONNX top-down COCO-17 model through onnxruntime (``onnx``:
RTMPose, or an exported ViTPose / HRNet / SimpleBaseline).

Both run as ViTPose does in the paper: the pretrained person detector gives a box per frame and
the keypoint model reads a crop of it. These models have no segmentation and no body feature
map, so :class:`TopDownBody` takes both from the pretrained body model on the same box (the
paper, too, takes them from other networks: SAM2 and a ResNet).

Keypoints are in image px with OpenCV's convention (pixel ``i`` centred at ``i``), confidences in
[0, 1] (a model's raw score clipped).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.io.errors import FileFieldError
from reach.perception import body_model as bm
from reach.perception import detector as det

#: ``(frames (n, H, W, 3) BGR uint8, boxes (n, 4) xyxy px) -> keypoints (n, 17, 3)`` (x, y px, confidence)
KeypointModel = Callable[[np.ndarray, np.ndarray], np.ndarray]
N_COCO = 17
#: mmpose's / RTMPose's input normalisation (RGB, 0..255)
MMPOSE_MEAN, MMPOSE_STD = (123.675, 116.28, 103.53), (58.395, 57.12, 57.375)


class TopDownBody:
    """The ``body`` role from a top-down keypoint model on the pretrained detector's boxes;
    segmentation from the pretrained body model over its crop region of the same box."""

    def __init__(
        self, detector: det.CenterDetector, body: bm.BodyNet, keypoints: KeypointModel, *, score_min: float = 0.3
    ):
        self.detector, self.body, self.keypoints, self.score_min = detector, body, keypoints, score_min

    @property
    def needs_background(self) -> bool:
        return self.detector.cfg.background

    @torch.no_grad()
    def __call__(self, frames: np.ndarray, *, background: np.ndarray | None = None):
        """As :meth:`reach.perception.backends.ReachBody.__call__`: ``frames (B, H, W, 3)`` BGR uint8 of
        one camera → :class:`reach.perception.backends.RoomBody`."""
        from reach.perception.backends import RoomBody, detect_people

        frames = np.asarray(frames)
        box, score, kp, seg, regions = detect_people(self.detector, self.body.cfg, frames, background)
        idx = np.flatnonzero(score >= self.score_min)
        if len(idx):
            pred = bm.predict_frames(self.body, frames[idx], box[idx])
            seg[idx], regions[idx] = pred.seg, pred.regions
            kp[idx] = self.keypoints(frames[idx], box[idx])
        box[score < self.score_min] = np.nan
        return RoomBody(person_box=box, person_score=score, keypoints=kp, seg=seg, regions=regions)


class VitPoseKeypoints:
    """ViTPose (transformers ``VitPoseForPoseEstimation`` + its image processor) from a local
    directory (``save_pretrained`` layout: ``config.json``, ``model.safetensors``,
    ``preprocessor_config.json``), offline. Its processor crops each box (COCO xywh) at the
    model's input size and maps the heatmap peaks back to the image; ViTPose+ (mixture-of-experts)
    checkpoints read ``dataset_index`` (0: COCO)."""

    def __init__(self, directory: str | Path, dataset_index: int = 0):
        from transformers import AutoImageProcessor, AutoModelForPoseEstimation

        d = Path(directory)
        self.processor = AutoImageProcessor.from_pretrained(d, local_files_only=True)
        self.model = AutoModelForPoseEstimation.from_pretrained(d, local_files_only=True).eval()
        if self.model.config.num_labels != N_COCO:
            raise FileFieldError(
                d / "config.json", f"{self.model.config.num_labels} keypoints, expected COCO's 17", "num_labels"
            )
        experts = getattr(self.model.config.backbone_config, "num_experts", 1)
        self.dataset_index = dataset_index if experts > 1 else None

    @torch.no_grad()
    def __call__(self, frames: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        xywh = [[[b[0], b[1], b[2] - b[0], b[3] - b[1]]] for b in np.asarray(boxes, float)]
        images = [np.ascontiguousarray(f[..., ::-1]) for f in frames]
        inputs = self.processor(images=images, boxes=xywh, return_tensors="pt")
        extra = {} if self.dataset_index is None else {"dataset_index": torch.full((len(frames),), self.dataset_index)}
        out = self.model(pixel_values=inputs["pixel_values"], **extra)
        people = self.processor.post_process_pose_estimation(out, boxes=xywh)
        kp = np.zeros((len(frames), N_COCO, 3))
        for i, (person,) in enumerate(people):
            kp[i, :, :2] = np.asarray(person["keypoints"], float)
            kp[i, :, 2] = np.clip(np.asarray(person["scores"], float), 0.0, 1.0)
        return kp


class OnnxKeypoints:
    """A top-down COCO-17 model in ONNX through onnxruntime, offline (``providers``: CUDA where
    onnxruntime has it, else CPU). Input ``(1, 3, H, W)`` float (the size read from the model):
    the box grown by ``pad`` (1.25, mmpose's) and widened to W:H, warped to H×W, RGB, normalised
    with ``mean``/``std`` (mmpose's ImageNet values on 0..255). Outputs, recognised by shape:

    * one ``(1, 17, h, w)`` heatmap: a keypoint at its peak cell ``(i + 0.5)·W/w − 0.5`` crop px,
      confidence the peak value;
    * two SimCC vectors ``(1, 17, k·W)`` and ``(1, 17, k·H)`` (RTMPose; k the split ratio): a
      keypoint at ``argmax / k``, confidence the smaller of the two maxima (mmpose's rule).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        pad: float = 1.25,
        mean: tuple[float, float, float] = MMPOSE_MEAN,
        std: tuple[float, float, float] = MMPOSE_STD,
    ):
        import onnxruntime as ort

        self.path = Path(path)
        available = ort.get_available_providers()
        providers = [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in available]
        try:
            self.session = ort.InferenceSession(str(self.path), providers=providers)
        except Exception as e:  # noqa: BLE001 (onnxruntime's errors derive from Exception only)
            raise FileFieldError(self.path, f"onnxruntime cannot load it ({str(e).splitlines()[0]})") from None
        inp = self.session.get_inputs()[0]
        shape = inp.shape
        if len(shape) != 4 or not all(isinstance(s, int) for s in shape[2:]):
            raise FileFieldError(self.path, f"input {inp.name} {shape}: expected (N, 3, H, W) with fixed H, W")
        self.input_name, self.hw = inp.name, (int(shape[2]), int(shape[3]))
        self.pad = pad
        self.mean, self.std = np.asarray(mean, np.float32), np.asarray(std, np.float32)

    def __call__(self, frames: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        H, W = self.hw
        kp = np.zeros((len(frames), N_COCO, 3))
        for i, (frame, box) in enumerate(zip(frames, np.asarray(boxes, float))):
            region = bm.grow_box(box, self.pad, self.hw)
            crop = cv2.warpAffine(frame, bm.crop_affine(region, self.hw), (W, H), flags=cv2.INTER_LINEAR)
            x = ((crop[..., ::-1].astype(np.float32) - self.mean) / self.std).transpose(2, 0, 1)[None]
            outs = self.session.run(None, {self.input_name: np.ascontiguousarray(x)})
            crop_xy, conf = self._decode(outs)
            kp[i, :, :2] = bm.crop_to_image(region, self.hw, crop_xy)
            kp[i, :, 2] = np.clip(conf, 0.0, 1.0)
        return kp

    def _decode(self, outs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Model outputs → crop px ``(17, 2)`` and raw confidences ``(17,)``."""
        H, W = self.hw
        shapes = [tuple(o.shape) for o in outs]
        if len(outs) == 1 and len(shapes[0]) == 4 and shapes[0][:2] == (1, N_COCO):
            heat = outs[0][0].reshape(N_COCO, -1)
            h, w = shapes[0][2:]
            peak = heat.argmax(1)
            xy = np.stack([(peak % w + 0.5) * W / w - 0.5, (peak // w + 0.5) * H / h - 0.5], 1)
            return xy, heat.max(1)
        if len(outs) == 2 and all(len(s) == 3 and s[:2] == (1, N_COCO) for s in shapes):
            sx, sy = outs[0][0], outs[1][0]
            k = sx.shape[1] / W
            xy = np.stack([sx.argmax(1), sy.argmax(1)], 1) / k
            return xy, np.minimum(sx.max(1), sy.max(1))
        raise FileFieldError(
            self.path, f"outputs {shapes}: expected a (1, 17, h, w) heatmap or two (1, 17, n) SimCC vectors"
        )
