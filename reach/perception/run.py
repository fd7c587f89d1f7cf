"""Pretraining and evaluation of the perception models (``reach pretrain``, ``reach perception-eval``).

``reach pretrain`` trains every perception role on the pretraining corpus (``pretrain/corpus``,
rendered by ``reach pretrain-corpus`` from people, rooms and cameras the twin never draws) and
writes the weights the pipeline then uses frozen, as the paper uses HaMeR's and ViTPose's
released weights. ``reach perception-eval`` scores those frozen weights on the twin's
validation and test people, whom no weight has seen.

Outputs of ``reach pretrain``::

    <out>/person_detector.pt  body.pt  hand_detector.pt  hand_regressor.pt   (checkpoints + config)
    <out>/<model>.card.json, <out>/README.md                                  (model cards)
    <curves>/<model>/plots/metrics/*.tsv, metrics.json                        (dvclive layout, x: step)
    <metrics>                                                                 (held-out corpus, flat JSON)
    <work>/<model>-<key>.pt                                                   (finished models: a rerun resumes)

A model whose settings and corpus are unchanged is taken from ``<work>`` instead of being
trained again, so an interrupted ``reach pretrain`` resumes after the last finished model; with
an empty ``<work>`` (a fresh clone), a checkpoint already in ``<out>`` that was trained with the
same settings on the same corpus (its ``meta.key``) is reused, with its curves from ``<curves>``,
so that changing one model's settings retrains that model only.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import shutil
import time
from dataclasses import asdict, dataclass, is_dataclass, replace
from pathlib import Path

import numpy as np
import torch

from reach.body.coco import WRIST
from reach.curves import Curves
from reach.io.atomic import atomic_dir, atomic_file, write_json_atomic
from reach.io.capture import find_captures, load_capture
from reach.perception import body_data as bd
from reach.perception import body_model as bm
from reach.perception import detector as det
from reach.perception import hand_regressor as hr
from reach.perception.backends import CHECKPOINTS, ReachBody
from reach.perception.background import room_backgrounds
from reach.perception.checkpoint import build_from_checkpoint, save_checkpoint
from reach.perception.training import body_metrics, detector_recall, train_body, train_detector
from reach.split import assign_splits

log = logging.getLogger(__name__)

#: a chest hand counts as labelled for the hand detector from this many visible pixels
MIN_HAND_PX = 30

#: the chest hand detector's classes, one heatmap each
HAND_CLASSES = ("left_hand", "right_hand")

#: the command that reproduces the shipped weights (their model cards say it)
PRETRAIN_COMMAND = "make pretrain"


@dataclass(frozen=True)
class PretrainSettings:
    """Plain settings of ``reach pretrain`` and ``reach perception-eval`` (``params.yaml:
    pretrain``; :func:`pretrain_settings`). The corpus's last ``n_val`` people by id are held out."""

    seed: int = 1000
    n_val: int = 2
    sample_stride: int = 1
    val_stride: int = 2
    person_detector_steps: int = 400
    body_steps: int = 1800
    hand_detector_steps: int = 600
    hand_regressor_steps: int = 150
    batch: int = 16
    lr: float = 1e-2
    threads: int = 2
    min_hand_px: int = MIN_HAND_PX
    visible_hand_px: int = 200
    score_min: float = 0.3
    hand_feature_dim: int = 256
    person_detector: det.DetectorConfig = det.DetectorConfig(background=True)  # fixed cameras: frame + difference
    body: bm.BodyNetConfig = bm.BodyNetConfig()
    hand_detector: det.DetectorConfig = det.DetectorConfig(classes=HAND_CLASSES, input_hw=(192, 192))
    hand_regressor_lr: float = 1e-3
    hand_regressor_batch: int = 64
    hand_regressor: hr.HandRegressorConfig | None = None  # None: the demo config at hand_feature_dim
    hand_view_scale: float = 1.25  # FoV factor of the training crops over the box (annotate.box_scale)

    def __post_init__(self) -> None:
        if self.hand_regressor is None:
            object.__setattr__(self, "hand_regressor", hr.HandRegressorConfig(feature_dim=self.hand_feature_dim))


def pretrain_settings(params) -> PretrainSettings:
    """The :class:`PretrainSettings` of a validated :class:`reach.params.Params`.

    ``pretrain.scale`` picks the networks' sizes (``pretrain.hand_detector_widths`` /
    ``hand_detector_input`` the chest hand detector's at either scale): ``demo`` the dataclass defaults, ``paper``
    :meth:`BodyNetConfig.paper <reach.perception.body_model.BodyNetConfig.paper>` and
    :meth:`HandRegressorConfig.paper <reach.perception.hand_regressor.HandRegressorConfig.paper>`
    (at ``pretrain.hand_feature_dim``; either with ``pretrain.hand_regressor_backbone``). The hand crops are cut at ``annotate.box_scale``, the
    factor the annotation will crop with."""
    p = params.pretrain
    paper = p.scale == "paper"
    return PretrainSettings(
        seed=p.seed,
        n_val=p.n_val,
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
        hand_regressor=replace(
            hr.HandRegressorConfig.paper(feature_dim=p.hand_feature_dim)
            if paper
            else hr.HandRegressorConfig(feature_dim=p.hand_feature_dim),
            backbone=p.hand_regressor_backbone,
        ),
        hand_view_scale=params.annotate.box_scale,
        person_detector=det.DetectorConfig(background=True, input_hw=tuple(p.person_detector_input)),
        hand_detector=det.DetectorConfig(
            classes=HAND_CLASSES,
            input_hw=(p.hand_detector_input, p.hand_detector_input),
            widths=tuple(p.hand_detector_widths),
        ),
    )


def _subjects(dirs: list[Path]) -> dict[str, str]:
    return {d.name: load_capture(d).subject.subject_id for d in dirs}


def corpus_split(captures: Path, truth: Path, cfg: PretrainSettings):
    """The corpus's takes and people: ``(dirs, subjects, splits, train, val)`` — its take
    directories, take → person, person → ``train`` / ``val`` (the last ``cfg.n_val`` people by
    id held out) and the (capture, truth) take pairs of each split."""
    dirs = find_captures(captures)
    subjects = _subjects(dirs)
    splits = assign_splits(subjects.values(), cfg.n_val, 0, method="last", seed=cfg.seed)
    pick = lambda split: [(d, truth / d.name) for d in dirs if splits[subjects[d.name]] == split]  # noqa: E731
    return dirs, subjects, splits, pick("train"), pick("val")


def train_hand_detector(chest: bd.ChestSamples, camera, cfg: PretrainSettings, log=None) -> det.CenterDetector:
    """The chest hand detector (``cfg.hand_detector``, ``cfg.hand_detector_steps``) trained on
    ``chest`` (its boxes in the pixels of ``camera``, the chest calibration entry), with left/right
    flips, at the pretraining's batch, rate, seed and threads."""
    scale = _input_scale(cfg.hand_detector, camera)
    model, _ = train_detector(
        chest.frames,
        chest.boxes * np.tile(scale, 2),
        cfg.hand_detector,
        steps=cfg.hand_detector_steps,
        batch=cfg.batch,
        lr=cfg.lr,
        seed=cfg.seed,
        threads=cfg.threads,
        log=log,
        desc="hand detector",
        flip_perm=(1, 0),
    )
    return model


@dataclass
class _HeldOut:
    """Samples of the held-out people, in the inputs each model was trained on."""

    room: bd.RoomSamples
    chest: bd.ChestSamples
    hands: object  # reach.perception.hand_data.HandSamples
    person_scale: np.ndarray
    hand_scale: np.ndarray


def _held_out(
    pairs, splits, names, body_cfg, person_cfg, hand_det_cfg, hand_crop, view_scale, stride, seed, backgrounds
):
    from reach.perception import hand_data as hd

    calib = load_capture(pairs[0][0]).calibration
    hands_cfg = hd.HandDataConfig(crop_size=hand_crop, view_scale=view_scale, jitter_center=0.0, jitter_scale=0.0)
    return _HeldOut(
        room=bd.room_samples(
            pairs, splits, names, body_cfg, person_cfg, stride=stride, seed=seed, jitter=False, backgrounds=backgrounds
        ),
        chest=bd.chest_samples(pairs, splits, names, hand_det_cfg, stride=stride, min_hand_px=MIN_HAND_PX),
        hands=hd.build_hand_samples(pairs, splits, names, hands_cfg, seed, purpose="held-out hand samples"),
        person_scale=_input_scale(person_cfg, next(iter(calib.room_cameras.values()))),
        hand_scale=_input_scale(hand_det_cfg, calib.chest_cameras["left"]),
    )


def mean_articulation(pairs: list[tuple[Path, Path]]) -> np.ndarray:
    """``(45,)`` the mean right-hand MANO articulation (flat-hand mean; left hands mirrored) over
    every hand-frame of the truth of the (capture, truth) take ``pairs``: the trivial constant
    predictor of people like them."""
    from reach.body.hand import mirror_pose
    from reach.io.shards import read_arrays

    poses = []
    for _, truth_dir in pairs:
        h = read_arrays(truth_dir / "hands", columns=["left_hand_pose", "right_hand_pose"])
        poses += [mirror_pose(h["left_hand_pose"]), h["right_hand_pose"]]
    return np.concatenate(poses).astype(np.float64).mean(0)


def _score(
    models: dict, data: _HeldOut, score_min: float, visible_hand_px: int, references: dict | None = None
) -> dict[str, float]:
    """The flat metrics of the four models on the held-out samples (``references``: constant
    articulations the hand regressor is compared with, :func:`hr.evaluate_hand_regressor`)."""
    result: dict[str, float] = {}
    boxes, scores = det.detect_prepared(models["person_detector"], data.room.frames, np.ones(2))
    m = detector_recall(
        boxes, scores, data.room.person_box[:, None] * np.tile(data.person_scale, 2), score_min=score_min
    )
    result.update({f"person_detector_{k}": v for k, v in m.items()})
    result.update({f"body_{k}": v for k, v in body_metrics(models["body"], data.room).items()})
    boxes, scores = det.detect(models["hand_detector"], data.chest.frames)
    visible = data.chest.visible_px >= visible_hand_px
    truth_boxes = np.where(visible[..., None], data.chest.boxes * np.tile(data.hand_scale, 2), np.nan)
    m = detector_recall(boxes, scores, truth_boxes, score_min=score_min)
    result.update({f"hand_detector_{k}": v for k, v in m.items()})
    m = hr.evaluate_hand_regressor(models["hand_regressor"], data.hands, references=references)
    result.update({f"hand_regressor_{k}": v for k, v in m.items()})
    # a metric without samples (e.g. a split where no hand is visible) is null, not NaN
    return {k: (v if np.isfinite(v) else None) for k, v in result.items()}


def pipeline_body_metrics(body, pairs: list[tuple[Path, Path]], backgrounds, stride: int) -> dict[str, float | None]:
    """The ``body`` backend as ``reach body2d`` runs it (person detector, then the body model on
    its box) on every ``stride``-th frame of every room camera of the (capture, truth) take ``pairs``,
    against the projected true joints, for the frames with the person in view (half the body
    joints inside the image): the share of those frames with a person found (``found``), PCK@0.1
    over the COCO-17 keypoints inside the image (a keypoint is correct within 0.1 × the longer
    side of the box around the person's projected joints; a frame without a person found counts
    every keypoint wrong), and the keypoints' and the wrists' median error (image px, over the
    found frames). :func:`reach.perception.training.body_metrics` scores the body model alone, on
    crops of the true person box; this scores what the triangulation and the tokens get."""
    from reach.io.video import read_frames

    found, correct, err, wrist = [], [], [], []
    for cap_dir, truth_dir in pairs:
        cap = load_capture(cap_dir)
        for cam_id, cam, truth in bd.camera_truths(cap, truth_dir, stride):
            view = np.isfinite(truth.joint_box).all(1)
            if not view.any():
                continue
            images = read_frames(cap.room_videos[cam_id], truth.frames[view])
            bg = backgrounds[(cap.take.take_id, cam_id)] if body.needs_background else None
            kp = body(images, background=bg).keypoints[..., :2]
            true, box = truth.uv[view, : bm.N_KEYPOINTS], truth.joint_box[view]
            inside = ((true >= 0) & (true < [cam.width, cam.height])).all(-1)
            e = np.linalg.norm(kp - true, axis=-1)
            side = (box[:, 2:] - box[:, :2]).max(1, keepdims=True)
            hit = np.isfinite(kp).all(1).all(1)
            found.append(hit)
            correct.append(np.where(np.isfinite(e), e < 0.1 * side, False)[inside])
            err.append(e[hit][inside[hit]])
            wrist.append(e[hit][:, [WRIST["left"], WRIST["right"]]].ravel())
    if not found:
        return {}
    median = lambda x: float(np.median(x)) if len(x) else None  # noqa: E731  (null without a found person)
    w = np.concatenate(wrist)
    return {
        "found": float(np.concatenate(found).mean()),
        "pck10": float(np.concatenate(correct).mean()),
        "median_px": median(np.concatenate(err)),
        "wrist_median_px": median(w[np.isfinite(w)]),
    }


def load_models(weights: Path) -> dict:
    """``{name: (model in eval mode, config, meta)}`` of the four checkpoints of a weights
    directory (:func:`reach.perception.checkpoint.build_from_checkpoint`)."""
    classes = {
        "person_detector": (det.CenterDetector, det.DetectorConfig),
        "body": (bm.BodyNet, bm.BodyNetConfig),
        "hand_detector": (det.CenterDetector, det.DetectorConfig),
        "hand_regressor": (hr.HandRegressor, hr.HandRegressorConfig),
    }
    models = {}
    for name, (cls, cfg_cls) in classes.items():
        models[name] = build_from_checkpoint(weights / CHECKPOINTS[name], None, cls, cfg_cls)
    return models


def evaluate_perception(
    weights: Path,
    captures: Path,
    truth: Path,
    splits: dict[str, str],
    names: tuple[str, ...],
    metrics: Path,
    *,
    stride: int = 2,
    score_min: float = 0.3,
    visible_hand_px: int = 200,
) -> dict:
    """``reach perception-eval``: the frozen weights on the people of the ``names`` splits of the
    takes under ``captures`` (their truth under ``truth``), every ``stride``-th frame; writes and
    returns the flat metrics (``n_subjects`` says how many people they cover). Besides the
    weights' own prior (their training labels' mean pose), the hand regressor is compared with
    the mean articulation of these takes' ``train`` people (``..._twin_mean_...``): the mean pose
    that REACH-Net's evaluation holds up, and the harder reference when the corpus's poses are
    broader than the twin's."""
    built = load_models(weights)
    models = {k: v[0] for k, v in built.items()}
    dirs = find_captures(captures)
    subjects = _subjects(dirs)
    pairs = [(d, truth / d.name) for d in dirs if splits.get(subjects[d.name]) in names]
    if not pairs:
        raise ValueError(f"perception-eval: no take of the {'/'.join(names)} split under {captures}")
    person_cfg = built["person_detector"][1]
    backgrounds = room_backgrounds(dirs) if person_cfg.background else None
    view_scale = float(built["hand_regressor"][2].get("view_scale", 1.25))
    data = _held_out(
        pairs,
        splits,
        names,
        built["body"][1],
        person_cfg,
        built["hand_detector"][1],
        models["hand_regressor"].cfg.input_size,
        view_scale,
        stride,
        0,
        backgrounds,
    )
    train_pairs = [(d, truth / d.name) for d in dirs if splits.get(subjects[d.name]) == "train"]
    references = {"twin_mean": mean_articulation(train_pairs)} if train_pairs else None
    result = _score(models, data, score_min, visible_hand_px, references)
    body = ReachBody(models["person_detector"], models["body"], score_min=score_min)
    piped = pipeline_body_metrics(body, pairs, backgrounds, stride)
    result.update({f"body_pipeline_{k}": v for k, v in piped.items()})
    result["n_subjects"] = len({subjects[d.name] for d, _ in pairs})
    write_json_atomic(metrics, result)
    return result


def _key(*parts) -> str:
    """Cache key of a finished model: its settings and the corpus it learns from."""
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _plain(items: tuple) -> list:
    """Dataclass items as dicts (for :func:`_key`)."""
    return [asdict(i) if is_dataclass(i) else i for i in items]


def _corpus_fingerprint(dirs: list[Path]) -> str:
    """The corpus's identity: the path and size of every file of every take."""
    h = hashlib.sha256()
    for d in dirs:
        for f in sorted(p for p in d.rglob("*") if p.is_file()):
            h.update(f"{f.relative_to(d.parent)}:{f.stat().st_size}".encode())
    return h.hexdigest()[:16]


def _machine() -> str:
    device = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "CPU"
    return f"{platform.machine()}, {os.cpu_count()} cores, {device}, torch {torch.__version__}"


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file (the model cards' checksum)."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


#: what each model does and the paper's model it stands for
ROLES = {
    "person_detector": "person detector on room frames + their difference from the camera's empty room (ViTPose's detector)",
    "body": "COCO-17 heatmap keypoints, body/hand segmentation and body feature map on person crops (ViTPose + SAM2 + ResNet)",
    "hand_detector": "left/right hand detector on raw chest fisheye frames (MediaPipe)",
    "hand_regressor": "MANO (6D orientation, θ, β) + hand feature from perspective hand crops (HaMeR)",
}

#: the held-out metrics each card shows, by model (prefix of the flat metric keys)
CARD_PREFIX = {name: f"{name}_" for name in CHECKPOINTS}


def _cards(out: Path, info: dict, result: dict, timings: dict, corpus: dict) -> None:
    rows = []
    for name, file in CHECKPOINTS.items():
        path = out / file
        state = torch.load(path, weights_only=True)["state_dict"]
        card = {
            "model": name,
            "role": ROLES[name],
            "file": file,
            "sha256": sha256_of(path),
            "bytes": path.stat().st_size,
            "parameters": int(sum(v.numel() for v in state.values())),
            "command": PRETRAIN_COMMAND,
            "corpus": corpus,
            "steps": info[name]["steps"],
            "train_samples": info[name]["samples"],
            "seconds": round(timings[name], 1),
            "machine": _machine(),
            "held_out": {
                k.removeprefix(CARD_PREFIX[name]): v for k, v in result.items() if k.startswith(CARD_PREFIX[name])
            },
        }
        write_json_atomic(out / f"{name}.card.json", card)
        rows.append(card)
    lines = [
        "# Pretrained perception weights",
        "",
        f"Trained by `{PRETRAIN_COMMAND}` (`reach pretrain`) on the pretraining corpus: {corpus['people']} people "
        f"({corpus['train_people']} train, {corpus['held_out_people']} held out), {corpus['takes']} takes, seed "
        f"{corpus['seed']} (the twin never draws these people, cameras or furniture). The pipeline uses them frozen. "
        "Each `<model>.card.json` holds the full card; `tests/perception/test_shipped_weights.py` checks each sha256.",
        "",
        "| model | role | parameters | train samples | steps | time | held-out metrics | sha256 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in rows:
        shown = ", ".join(
            f"{k} {v:.3g}" for k, v in c["held_out"].items() if isinstance(v, float) and not k.startswith("n_")
        )
        lines.append(
            f"| {c['model']} | {c['role']} | {c['parameters']:,} | {c['train_samples']:,} | {c['steps']} | "
            f"{c['seconds'] / 60:.1f} min | {shown} | `{c['sha256'][:12]}` |"
        )
    lines += ["", f"Machine: {rows[0]['machine']}.", ""]
    with atomic_file(out / "README.md") as f:
        f.write("\n".join(lines))


def pretrain(
    captures: Path, truth: Path, out: Path, curves: Path, metrics: Path, work: Path, cfg: PretrainSettings
) -> dict:
    """Train every perception model on the corpus's training people, score them on its held-out
    people, write the weights and their model cards; returns the held-out metrics."""
    dirs, subjects, splits, train, val = corpus_split(captures, truth, cfg)
    fingerprint = _corpus_fingerprint(dirs)
    corpus = {
        "seed": cfg.seed,
        "people": len(set(subjects.values())),
        "train_people": len({s for s, v in splits.items() if v == "train"}),
        "held_out_people": len({s for s, v in splits.items() if v == "val"}),
        "takes": len(dirs),
        "fingerprint": fingerprint,
    }
    timings: dict[str, float] = {}
    info: dict[str, dict] = {}
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    backgrounds = room_backgrounds(dirs) if cfg.person_detector.background else None
    calib = load_capture(dirs[0]).calibration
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
    chest_tr = bd.chest_samples(
        train, splits, ("train",), cfg.hand_detector, stride=cfg.sample_stride, min_hand_px=cfg.min_hand_px
    )
    log.info(
        "samples: %d room frames, %d person crops, %d chest frames (%.0f s)",
        len(room_tr.frames),
        len(room_tr.crops),
        len(chest_tr.frames),
        time.perf_counter() - t0,
    )
    pscale = _input_scale(cfg.person_detector, next(iter(calib.room_cameras.values())))
    common = {"batch": cfg.batch, "lr": cfg.lr, "seed": cfg.seed, "threads": cfg.threads}

    def person_detector(log_fn):
        boxes = room_tr.person_box[:, None] * np.tile(pscale, 2)
        model, _ = train_detector(
            room_tr.frames,
            boxes,
            cfg.person_detector,
            steps=cfg.person_detector_steps,
            log=log_fn,
            desc="person detector",
            flip_perm=(0,),
            **common,
        )
        return model, cfg.person_detector, cfg.person_detector_steps, len(room_tr.frames)

    def body(log_fn):
        model, _ = train_body(room_tr, cfg.body, steps=cfg.body_steps, log=log_fn, **common)
        return model, cfg.body, cfg.body_steps, len(room_tr.crops)

    def hand_detector(log_fn):
        model = train_hand_detector(chest_tr, calib.chest_cameras["left"], cfg, log_fn)
        return model, cfg.hand_detector, cfg.hand_detector_steps, len(chest_tr.frames)

    def hand_regressor(log_fn):
        from reach.perception import hand_data as hd

        data_cfg = hd.HandDataConfig(crop_size=cfg.hand_regressor.input_size, view_scale=cfg.hand_view_scale)
        tr = hd.build_hand_samples(train, splits, ("train",), data_cfg, cfg.seed)
        va = hd.build_hand_samples(
            val, splits, ("val",), replace(data_cfg, jitter_center=0.0, jitter_scale=0.0), cfg.seed
        )
        model, _ = hr.train_hand_regressor(
            tr,
            va,
            cfg.hand_regressor,
            steps=cfg.hand_regressor_steps,
            batch=cfg.hand_regressor_batch,
            lr=cfg.hand_regressor_lr,
            seed=cfg.seed,
            threads=cfg.threads,
            log=log_fn,
            eval_every=max(cfg.hand_regressor_steps // 4, 1),
        )
        return model, cfg.hand_regressor, cfg.hand_regressor_steps, len(tr.crops)

    trainers = {
        "person_detector": person_detector,
        "body": body,
        "hand_detector": hand_detector,
        "hand_regressor": hand_regressor,
    }
    shared = {
        "seed": cfg.seed,
        "sample_stride": cfg.sample_stride,
        "min_hand_px": cfg.min_hand_px,
        "n_val": cfg.n_val,
        "threads": cfg.threads,
    }
    own = {
        "person_detector": (cfg.person_detector, cfg.person_detector_steps, cfg.batch, cfg.lr, bd.PERSON_BOX),
        "body": (cfg.body, cfg.body_steps, cfg.batch, cfg.lr, bd.PERSON_BOX, bd.UPPER_BODY_SHARE),
        "hand_detector": (cfg.hand_detector, cfg.hand_detector_steps, cfg.batch, cfg.lr),
        "hand_regressor": (
            cfg.hand_regressor,
            cfg.hand_regressor_steps,
            cfg.hand_regressor_batch,
            cfg.hand_regressor_lr,
            cfg.hand_view_scale,
        ),
    }
    with atomic_dir(out) as tmp, atomic_dir(curves) as tmp_curves:
        for name, train_fn in trainers.items():
            t = time.perf_counter()
            key = _key(name, shared, _plain(own[name]), fingerprint)
            cached = work / f"{name}-{key}.pt"
            _adopt_shipped(out / CHECKPOINTS[name], curves / name, key, cached)
            if cached.is_file():
                log.info("%s: finished earlier, taken from %s", name, cached)
                meta = torch.load(cached, weights_only=True)["meta"]
                info[name] = {"steps": meta["steps"], "samples": meta["train_samples"]}
                timings[name] = meta["seconds"]
                if (work / f"{cached.stem}.curves").is_dir():
                    shutil.copytree(work / f"{cached.stem}.curves", tmp_curves / name)
            else:
                logger = Curves(tmp_curves / name)
                model, model_cfg, steps, n = train_fn(logger)
                logger.close()
                timings[name] = time.perf_counter() - t
                info[name] = {"steps": steps, "samples": n}
                meta = {
                    "seed": cfg.seed,
                    "steps": steps,
                    "train_samples": n,
                    "seconds": timings[name],
                    "corpus": corpus,
                    "view_scale": cfg.hand_view_scale,
                    "key": key,
                }
                save_checkpoint(cached, name, model_cfg, model.state_dict(), meta)
                shutil.copytree(tmp_curves / name, work / f"{cached.stem}.curves", dirs_exist_ok=True)
                log.info("%s: trained in %.0f s", name, timings[name])
            shutil.copy(cached, tmp / CHECKPOINTS[name])
        held = _held_out(
            val,
            splits,
            ("val",),
            cfg.body,
            cfg.person_detector,
            cfg.hand_detector,
            cfg.hand_regressor.input_size,
            cfg.hand_view_scale,
            cfg.val_stride,
            cfg.seed,
            backgrounds,
        )
        models = {k: v[0] for k, v in load_models(tmp).items()}
        result = _score(models, held, cfg.score_min, cfg.visible_hand_px)
        _cards(tmp, info, result, timings, corpus)
    result.update({f"time_{k}_s": v for k, v in timings.items()})
    write_json_atomic(metrics, result)
    return result


def _adopt_shipped(shipped: Path, shipped_curves: Path, key: str, cached: Path) -> None:
    """Copy a shipped checkpoint (and its curves) into the work cache as ``cached`` when the work
    cache lacks it and the checkpoint was trained under ``key`` (same settings, same corpus)."""
    if cached.is_file() or not shipped.is_file():
        return
    if torch.load(shipped, weights_only=True)["meta"].get("key") != key:
        return
    log.info("%s: the shipped checkpoint was trained with these settings on this corpus; reused", shipped)
    if shipped_curves.is_dir():
        shutil.copytree(shipped_curves, cached.parent / f"{cached.stem}.curves", dirs_exist_ok=True)
    shutil.copy(shipped, cached)


def _input_scale(cfg: det.DetectorConfig, camera) -> np.ndarray:
    """(x, y) factors from a camera's pixels (calibration entry with width/height) to the detector input."""
    return np.array([cfg.input_hw[1] / camera.width, cfg.input_hw[0] / camera.height])
