"""``reach train-perception``: train the perception stand-ins on the training subjects, validate
on the validation subjects, write checkpoints, curves and metrics.

Outputs::

    <out>/person_detector.pt  body.pt  hand_detector.pt  hand_regressor.pt   (checkpoints + config)
    <curves>/<model>/plots/metrics/*.tsv, metrics.json                        (dvclive layout, x: step)
    <metrics>                                                                 (flat JSON)
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from reach.curves import Curves
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.capture import find_captures, load_capture
from reach.perception import body_data as bd
from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception import hand_regressor as hr
from reach.perception.backends import CHECKPOINTS
from reach.perception.background import room_backgrounds
from reach.perception.checkpoint import save_checkpoint
from reach.perception.training import body_metrics, detector_recall, train_body, train_detector
from reach.split import assign_splits

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PerceptionTraining:
    """Plain settings of ``train-perception`` (from ``params.yaml: perception``)."""

    seed: int = 0
    n_val: int = 2
    n_test: int = 2
    split_method: str = "last"
    sample_stride: int = 1
    val_stride: int = 2
    person_detector_steps: int = 400
    body_steps: int = 1800
    hand_detector_steps: int = 600
    hand_regressor_steps: int = 150
    batch: int = 16
    lr: float = 1e-2
    threads: int = 2
    min_hand_px: int = 30
    visible_hand_px: int = 200
    score_min: float = 0.3
    hand_feature_dim: int = 256
    person_detector: det.DetectorConfig = det.DetectorConfig(background=True)  # fixed cameras: frame + difference
    body: bm.BodyNetConfig = bm.BodyNetConfig()
    hand_detector: det.DetectorConfig = det.DetectorConfig(classes=("left_hand", "right_hand"), input_hw=(192, 192))
    hand_regressor_lr: float = 1e-3
    hand_regressor_batch: int = 64
    hand_regressor: hr.HandRegressorConfig | None = None  # None: the demo config at hand_feature_dim
    hand_view_scale: float = 1.25  # FoV factor of the training crops over the box (annotate.box_scale)

    def __post_init__(self) -> None:
        if self.hand_regressor is None:
            object.__setattr__(self, "hand_regressor", hr.HandRegressorConfig(feature_dim=self.hand_feature_dim))


def training_settings(params) -> PerceptionTraining:
    """The :class:`PerceptionTraining` of a validated :class:`reach.params.Params`.

    ``perception.scale`` picks the networks' sizes: ``demo`` the dataclass defaults, ``paper``
    :meth:`BodyNetConfig.paper <reach.perception.body_model.BodyNetConfig.paper>` and
    :meth:`HandRegressorConfig.paper <reach.perception.hand_regressor.HandRegressorConfig.paper>`
    (at ``perception.hand_feature_dim``). The hand crops are cut at ``annotate.box_scale``, the
    factor the annotation will crop with."""
    p = params.perception
    paper = p.scale == "paper"
    return PerceptionTraining(
        seed=params.base.seed,
        n_val=params.split.n_val,
        n_test=params.split.n_test,
        split_method=params.split.method,
        sample_stride=p.sample_stride,
        person_detector_steps=p.person_detector_steps,
        body_steps=p.body_steps,
        hand_detector_steps=p.hand_detector_steps,
        hand_regressor_steps=p.hand_regressor_steps,
        batch=p.batch,
        lr=p.lr,
        threads=p.threads,
        hand_regressor_batch=p.hand_regressor_batch,
        hand_regressor_lr=p.hand_regressor_lr,
        score_min=params.body2d.person_score_min,
        hand_feature_dim=p.hand_feature_dim,
        body=bm.BodyNetConfig.paper() if paper else bm.BodyNetConfig(),
        hand_regressor=hr.HandRegressorConfig.paper(feature_dim=p.hand_feature_dim) if paper else None,
        hand_view_scale=params.annotate.box_scale,
    )


def _takes(captures: Path, truth: Path):
    dirs = find_captures(captures)
    subjects = {d.name: load_capture(d).subject.subject_id for d in dirs}
    return dirs, subjects


def train_perception(
    captures: Path, truth: Path, out: Path, curves: Path, metrics: Path, cfg: PerceptionTraining
) -> dict:
    """Train and validate every default perception model; returns the metrics written."""
    dirs, subjects = _takes(captures, truth)
    splits = assign_splits(subjects.values(), cfg.n_val, cfg.n_test, method=cfg.split_method, seed=cfg.seed)
    pick = lambda split: [(d, truth / d.name) for d in dirs if splits[subjects[d.name]] == split]  # noqa: E731
    train, val = pick("train"), pick("val")
    if not val:
        raise ValueError("train-perception: the validation split is empty (set split.n_val >= 1)")
    result: dict[str, float] = {}
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    # the cameras' empty rooms, from the frames of every take (images only; see reach.perception.background)
    backgrounds = room_backgrounds(dirs) if cfg.person_detector.background else None
    room_tr = bd.room_samples(
        train,
        splits,
        ("train",),
        cfg.body,
        cfg.person_detector,
        stride=cfg.sample_stride,
        seed=cfg.seed,
        jitter=True,
        backgrounds=backgrounds,
    )
    room_va = bd.room_samples(
        val,
        splits,
        ("val",),
        cfg.body,
        cfg.person_detector,
        stride=cfg.val_stride,
        seed=cfg.seed,
        jitter=False,
        backgrounds=backgrounds,
    )
    chest_tr = bd.chest_samples(
        train, splits, ("train",), cfg.hand_detector, stride=cfg.sample_stride, min_hand_px=cfg.min_hand_px
    )
    chest_va = bd.chest_samples(
        val, splits, ("val",), cfg.hand_detector, stride=cfg.val_stride, min_hand_px=cfg.min_hand_px
    )
    timings["prepare_s"] = time.perf_counter() - t0
    log.info(
        "samples: %d room frames, %d person crops, %d chest frames (%.0f s)",
        len(room_tr.frames),
        len(room_tr.crops),
        len(chest_tr.frames),
        timings["prepare_s"],
    )
    meta = {
        "seed": cfg.seed,
        "train_subjects": sorted(s for s, v in splits.items() if v == "train"),
        "val_subjects": sorted(s for s, v in splits.items() if v == "val"),
    }
    with atomic_dir(out) as tmp, atomic_dir(curves) as tmp_curves:
        # person detector (room frames at detector size; boxes scaled into those pixels)
        t = time.perf_counter()
        calib = load_capture(dirs[0]).calibration
        scale = _input_scale(cfg.person_detector, next(iter(calib.room_cameras.values())))
        logger = Curves(tmp_curves / "person_detector")
        model, _ = train_detector(
            room_tr.frames,
            room_tr.person_box[:, None] * np.tile(scale, 2),
            cfg.person_detector,
            steps=cfg.person_detector_steps,
            batch=cfg.batch,
            lr=cfg.lr,
            seed=cfg.seed,
            threads=cfg.threads,
            log=logger,
            desc="person detector",
            flip_perm=(0,),
        )
        logger.close()
        boxes, scores = det.detect_prepared(model, room_va.frames, np.ones(2))
        m = detector_recall(boxes, scores, room_va.person_box[:, None] * np.tile(scale, 2), score_min=cfg.score_min)
        result.update({f"person_detector_{k}": v for k, v in m.items()})
        save_checkpoint(
            tmp / CHECKPOINTS["person_detector"],
            "person_detector",
            cfg.person_detector,
            model.state_dict(),
            {
                **meta,
                "steps": cfg.person_detector_steps,
                "val": m,
                "input": "room frame resized to input_hw"
                + (", + its difference from the camera's background" if cfg.person_detector.background else ""),
            },
        )
        timings["person_detector_s"] = time.perf_counter() - t
        log.info(
            "%s: %.0f s, %s",
            "person_detector",
            timings["person_detector_s"],
            {k: round(v, 3) for k, v in result.items() if k.startswith("person_detector")},
        )
        # body model
        t = time.perf_counter()
        logger = Curves(tmp_curves / "body")
        model, _ = train_body(
            room_tr,
            cfg.body,
            steps=cfg.body_steps,
            batch=cfg.batch,
            lr=cfg.lr,
            seed=cfg.seed,
            threads=cfg.threads,
            log=logger,
        )
        logger.close()
        m = body_metrics(model, room_va)
        result.update({f"body_{k}": v for k, v in m.items()})
        save_checkpoint(
            tmp / CHECKPOINTS["body"], "body", cfg.body, model.state_dict(), {**meta, "steps": cfg.body_steps, "val": m}
        )
        timings["body_s"] = time.perf_counter() - t
        log.info(
            "%s: %.0f s, %s",
            "body",
            timings["body_s"],
            {k: round(v, 3) for k, v in result.items() if k.startswith("body")},
        )
        # chest hand detector
        t = time.perf_counter()
        hscale = _input_scale(cfg.hand_detector, calib.chest_cameras["left"])
        logger = Curves(tmp_curves / "hand_detector")
        model, _ = train_detector(
            chest_tr.frames,
            chest_tr.boxes * np.tile(hscale, 2),
            cfg.hand_detector,
            steps=cfg.hand_detector_steps,
            batch=cfg.batch,
            lr=cfg.lr,
            seed=cfg.seed,
            threads=cfg.threads,
            log=logger,
            desc="hand detector",
            flip_perm=(1, 0),
        )
        logger.close()
        boxes, scores = det.detect(model, chest_va.frames)
        visible = chest_va.visible_px >= cfg.visible_hand_px
        truth_boxes = np.where(visible[..., None], chest_va.boxes * np.tile(hscale, 2), np.nan)
        m = detector_recall(boxes, scores, truth_boxes, score_min=cfg.score_min)
        result.update({f"hand_detector_{k}": v for k, v in m.items()})
        save_checkpoint(
            tmp / CHECKPOINTS["hand_detector"],
            "hand_detector",
            cfg.hand_detector,
            model.state_dict(),
            {**meta, "steps": cfg.hand_detector_steps, "val": m, "input": "chest frame resized to input_hw"},
        )
        timings["hand_detector_s"] = time.perf_counter() - t
        log.info(
            "%s: %.0f s, %s",
            "hand_detector",
            timings["hand_detector_s"],
            {k: round(v, 3) for k, v in result.items() if k.startswith("hand_detector")},
        )
        # hand regressor (HaMeR stand-in)
        t = time.perf_counter()
        result.update(_train_hand_regressor(train, val, splits, cfg, tmp, tmp_curves, meta))
        timings["hand_regressor_s"] = time.perf_counter() - t
        log.info(
            "%s: %.0f s, %s",
            "hand_regressor",
            timings["hand_regressor_s"],
            {k: round(v, 3) for k, v in result.items() if k.startswith("hand_regressor")},
        )
    result.update({f"time_{k}": v for k, v in timings.items()})
    # a metric without samples (e.g. a validation split where no hand is visible) is null, not NaN
    result = {k: (v if np.isfinite(v) else None) for k, v in result.items()}
    write_json_atomic(metrics, result)
    return result


def _input_scale(cfg: det.DetectorConfig, camera) -> np.ndarray:
    """(x, y) factors from a camera's pixels (calibration entry with width/height) to the detector input."""
    return np.array([cfg.input_hw[1] / camera.width, cfg.input_hw[0] / camera.height])


def _train_hand_regressor(train, val, splits, cfg: PerceptionTraining, out: Path, curves: Path, meta: dict) -> dict:
    """The HaMeR stand-in on chest-view virtual crops and room-view crops of the training subjects."""
    from reach.perception import hand_data as hd

    # boxes: the joints' extent + margin, the crop's FoV that × hand_view_scale (as annotate-hands crops)
    data_cfg = hd.HandDataConfig(crop_size=cfg.hand_regressor.input_size, view_scale=cfg.hand_view_scale)
    tr = hd.build_hand_samples(train, splits, ("train",), data_cfg, cfg.seed)
    va = hd.build_hand_samples(val, splits, ("val",), replace(data_cfg, jitter_center=0.0, jitter_scale=0.0), cfg.seed)
    logger = Curves(curves / "hand_regressor")
    model, _ = hr.train_hand_regressor(
        tr,
        va,
        cfg.hand_regressor,
        steps=cfg.hand_regressor_steps,
        batch=cfg.hand_regressor_batch,
        lr=cfg.hand_regressor_lr,
        seed=cfg.seed,
        threads=cfg.threads,
        log=logger,
        eval_every=max(cfg.hand_regressor_steps // 4, 1),
    )
    logger.close()
    m = hr.evaluate_hand_regressor(model, va)
    hr.save_hand_regressor(
        out / CHECKPOINTS["hand_regressor"],
        model,
        {
            **meta,
            "steps": cfg.hand_regressor_steps,
            "val": m,
            "train_samples": len(tr.crops),
            "view_scale": data_cfg.view_scale,
        },
    )
    return {f"hand_regressor_{k}": v for k, v in m.items()}
