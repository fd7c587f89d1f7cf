"""Training and validation of the room-view body model, the person detector and the chest hand
detector (the hand regressor has its own module, :mod:`reach.perception.hand_regressor`).

Every function takes its samples and plain settings and returns ``(model, history)``; metrics
functions return flat dicts. Augmentation: brightness/colour/noise jitter (the strobe flashes,
sensor noise and unseen subjects' colours) and horizontal flips that swap the left/right
semantics with the image (class channels of the hand detector, keypoints and hand classes of
the body model): a flipped left hand is a right hand.
"""

from __future__ import annotations

import numpy as np
import torch

from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception.body_data import RoomSamples
from reach.perception.nets import LogFn, deterministic, fit, to_tensor


def photometric(images: np.ndarray, rng: np.random.Generator, augment: bool = True) -> torch.Tensor:
    """Random gain (×0.6–1.6, and ×0.75–1.3 per colour channel: skin tones and clothes the
    training subjects do not cover), offset (±0.08) and noise (σ ≤ 0.03) per image → network input."""
    x = to_tensor(images)
    if not augment:
        return x
    B = x.shape[0]
    gain = torch.from_numpy(
        (rng.uniform(0.6, 1.6, (B, 1, 1, 1)) * rng.uniform(0.75, 1.3, (B, 3, 1, 1))).astype(np.float32)
    )
    offset = torch.from_numpy(rng.uniform(-0.08, 0.08, (B, 1, 1, 1)).astype(np.float32))
    sigma = torch.from_numpy(rng.uniform(0.0, 0.03, (B, 1, 1, 1)).astype(np.float32))
    noise = torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))
    return (x * gain + offset + sigma * noise).clamp(0, 1)


def detector_input(small: np.ndarray, rng: np.random.Generator, augment: bool = True) -> torch.Tensor:
    """:func:`photometric` on the colour channels of detector inputs ``(B, h, w, 3 | 4)``
    (:func:`reach.perception.detector.prepare`); a background-difference channel passes unchanged."""
    return det.input_tensor(small, photometric(np.ascontiguousarray(small[..., :3]), rng, augment))


def shift(
    x: torch.Tensor, tgt: dict[str, torch.Tensor], rng: np.random.Generator, max_cells: int = 4
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Translate a batch by a whole number of heatmap cells (≤ ``max_cells``, zero fill), moving
    the detector targets with it; objects shifted out of the map are dropped."""
    dx, dy = (int(v) for v in rng.integers(-max_cells, max_cells + 1, 2))
    if dx == 0 and dy == 0:
        return x, tgt
    s = det.STRIDE
    x = torch.roll(x, (dy * s, dx * s), (2, 3))
    if dy > 0:
        x[:, :, : dy * s] = 0
    elif dy < 0:
        x[:, :, dy * s :] = 0
    if dx > 0:
        x[..., : dx * s] = 0
    elif dx < 0:
        x[..., dx * s :] = 0
    heat = torch.roll(tgt["heat"], (dy, dx), (2, 3))
    h, w = heat.shape[-2:]
    if dy > 0:
        heat[:, :, :dy] = 0
    elif dy < 0:
        heat[:, :, dy:] = 0
    if dx > 0:
        heat[..., :dx] = 0
    elif dx < 0:
        heat[..., dx:] = 0
    cell = tgt["cell"] + torch.tensor([dx, dy])
    inside = (cell[..., 0] >= 0) & (cell[..., 0] < w) & (cell[..., 1] >= 0) & (cell[..., 1] < h)
    return x, {**tgt, "heat": heat, "cell": cell.clamp_min(0), "present": tgt["present"] & inside}


def flip_boxes(boxes: np.ndarray, width: int, class_perm: tuple[int, ...]) -> np.ndarray:
    """Boxes ``(N, C, 4)`` of images flipped left-right (``width`` px), classes permuted."""
    b = np.asarray(boxes, float)[:, list(class_perm)]
    return np.stack([width - 1 - b[..., 2], b[..., 1], width - 1 - b[..., 0], b[..., 3]], -1)


def train_detector(
    frames: np.ndarray,
    boxes: np.ndarray,
    cfg: det.DetectorConfig,
    *,
    steps: int,
    batch: int,
    lr: float,
    seed: int,
    threads: int | None = None,
    log: LogFn | None = None,
    desc: str = "detector",
    flip_perm: tuple[int, ...] | None = None,
    augment: bool = True,
):
    """Train a :class:`~reach.perception.detector.CenterDetector` on detector inputs ``frames (N, h, w, 3 | 4)``
    (:func:`reach.perception.detector.prepare`, as ``cfg.in_channels`` says)
    with ``boxes (N, C, 4)`` in the *same* (detector-input) pixels (NaN: absent). ``flip_perm``:
    class permutation of a left-right flip (e.g. ``(1, 0)`` for left/right hands; None: no flips);
    ``augment=False`` turns off the photometric, shift and flip augmentation."""
    if len(frames) == 0:
        raise ValueError(f"{desc}: no training samples")
    if frames.shape[-1] != cfg.in_channels:
        raise ValueError(f"{desc}: frames have {frames.shape[-1]} channels, the detector takes {cfg.in_channels}")
    with deterministic(seed, threads):
        model = det.CenterDetector(cfg)
        tgt_all = det.targets(cfg, boxes, np.ones(2))
        if flip_perm is not None:
            tgt_flip = det.targets(cfg, flip_boxes(boxes, frames.shape[2], flip_perm), np.ones(2))
            frames_flip = frames[:, :, ::-1]

        def batch_loss(rng):
            i = rng.integers(0, len(frames), batch)
            flip = augment and flip_perm is not None and rng.random() < 0.5
            images, tgt = (frames_flip, tgt_flip) if flip else (frames, tgt_all)
            x, tgt = detector_input(images[i], rng, augment), {k: v[i] for k, v in tgt.items()}
            if augment:
                x, tgt = shift(x, tgt, rng)
            return det.loss(model(x), tgt)

        history = fit(model, batch_loss, steps=steps, lr=lr, weight_decay=1e-4, seed=seed, log=log, desc=desc)
    return model, history


def train_body(
    samples: RoomSamples,
    cfg: bm.BodyNetConfig,
    *,
    steps: int,
    batch: int,
    lr: float,
    seed: int,
    threads: int | None = None,
    log: LogFn | None = None,
    augment: bool = True,
):
    """Train the :class:`~reach.perception.body_model.BodyNet` on person crops (``augment``:
    photometric jitter and mirrored crops)."""
    if len(samples.crops) == 0:
        raise ValueError("body model: no training samples")
    with deterministic(seed, threads):
        model = bm.BodyNet(cfg)
        tgt = {False: bm.targets(cfg, samples.keypoints, samples.seg)}
        kp = samples.keypoints[:, list(bm.FLIP_KEYPOINTS)].copy()
        kp[..., 0] = cfg.crop_hw[1] - 1 - kp[..., 0]
        tgt[True] = bm.targets(cfg, kp, np.array([0, 1, 3, 2], np.uint8)[samples.seg[:, :, ::-1]])
        crops = {False: samples.crops, True: samples.crops[:, :, ::-1]}

        def batch_loss(rng):
            i = rng.integers(0, len(samples.crops), batch)
            flip = augment and bool(rng.random() < 0.5)
            out = model(photometric(crops[flip][i], rng, augment))
            return bm.loss(cfg, out, {k: v[i] for k, v in tgt[flip].items()})

        history = fit(model, batch_loss, steps=steps, lr=lr, weight_decay=1e-4, seed=seed, log=log, desc="body model")
    return model, history


def detector_recall(
    pred_boxes: np.ndarray, scores: np.ndarray, true_boxes: np.ndarray, *, score_min: float, iou_min: float = 0.5
) -> dict[str, float]:
    """Recall (share of present objects found with IoU ≥ ``iou_min`` and score ≥ ``score_min``),
    precision of the detections, and mean IoU of the found objects, over ``(N, C, 4)`` boxes."""
    present = np.isfinite(true_boxes).all(-1)
    iou = det.box_iou(pred_boxes, np.where(present[..., None], true_boxes, 0.0))
    fired = scores >= score_min
    hit = present & fired & (iou >= iou_min)
    return {
        "recall_iou50": float(hit.sum() / max(present.sum(), 1)),
        "precision_iou50": float(hit.sum() / max(fired.sum(), 1)),
        "mean_iou": float(iou[hit].mean()) if hit.any() else 0.0,
    }


def body_metrics(model: bm.BodyNet, samples: RoomSamples) -> dict[str, float]:
    """On the samples' crops: PCK@0.1 of the person box (a keypoint is correct within 0.1 × the
    true box's longer side; keypoints inside the crop), the keypoints' median error (px), and the
    IoU of the body and hand segmentation (pooled over the samples)."""
    cfg = model.cfg
    pred_kp, ious = [], {c: [0, 0] for c in (1, 2, 3)}
    with torch.no_grad():
        for i in range(0, len(samples.crops), 64):
            out = model(to_tensor(samples.crops[i : i + 64]))
            p = bm.decode(cfg, out, samples.crop_regions[i : i + 64])
            pred_kp.append(p.keypoints)
            for c in ious:
                a, b = p.seg == c, samples.seg[i : i + 64] == c
                ious[c][0] += int((a & b).sum())
                ious[c][1] += int((a | b).sum())
    kp = np.concatenate(pred_kp)
    labelled = np.isfinite(samples.keypoints).all(-1)
    box = samples.crop_person_box
    side = np.maximum(box[:, 2] - box[:, 0], box[:, 3] - box[:, 1])
    err = np.linalg.norm(kp[..., :2] - samples.keypoints_image, axis=-1)
    ok = err[labelled] < 0.1 * np.broadcast_to(side[:, None], err.shape)[labelled]
    return {
        "keypoint_pck10": float(ok.mean()),
        "keypoint_median_px": float(np.median(err[labelled])),
        "seg_iou_body": ious[1][0] / max(ious[1][1], 1),
        "seg_iou_left_hand": ious[2][0] / max(ious[2][1], 1),
        "seg_iou_right_hand": ious[3][0] / max(ious[3][1], 1),
    }
