"""``reach arctic``: REACH-Net's zero-shot evaluation on ARCTIC (paper, "Generalization to
Different Environments": MPJPE 26.4 mm without fine-tuning vs ArcticNet-LSTM's 22.9 mm).

A model trained on room-corner views is run, unchanged, on ARCTIC's close-range allocentric
views (``arctic.views``, default 1 and 5: two views, as stage 2 is trained with N = 2; the
first is REACH-Net's reference camera). Per sequence and view:

* **hand crops** follow ARCTIC's own protocol, where the crops come from boxes derived from the
  ground truth: the crop centre is the projection of the centroid of the hand's 21 GT joints;
  the side is chosen so that the hand fills the same fraction of the crop as in REACH's room
  tokens. There the side is half the person's height, about ``crop_m`` = 0.85 m at the hand's
  depth for a 1.7 m person (``ReachNetConfig.nominal_half_height_m``), so here
  ``side_px = f · 0.85 m / z_wrist`` (``f`` = fx of the view, ``z_wrist`` the GT wrist depth in
  that camera; :func:`hand_boxes`). Both hands of a view share the larger side (one crop angle
  per view, as :func:`reach.tokens.build.view_inputs` does). A view is usable for a frame where
  both crop centres are in the image.
* **body inputs** come from the ``body`` perception backend run on the frames, as
  ``reach body2d`` does (zeros where it finds no person). ARCTIC's cameras see hands and
  objects at arm's length, not a whole person — on the ARCTIC twin there is no body at all, yet
  the twin-trained detector fires on most of these table scenes: whatever it returns is what the
  model gets, the honest zero-shot condition; ``person_share`` in the metrics says in how many
  (frame, view) pairs it found a "person". A background person detector gets, per sequence and
  view, the median of frames sampled through the sequence's protocol frames as the camera's
  background (ARCTIC's allocentric cameras are static; the subject rarely leaves the table, so
  it is a poor one); it cannot run on ``cropped_images/``, whose crops move every frame.
* **frames** are ARCTIC's (:mod:`reach.arctic.protocol`): its splits drop the first and last
  ``arctic.trim_frames`` = 10 images of every sequence (``src/arctic/split.py``), so only the
  frames between are read, turned into tokens and run; the rest are never seen, as in ARCTIC.
* **images** come from ``images/`` or ARCTIC's ``cropped_images/`` (``arctic.images``; ``auto``
  prefers the full frames, :func:`reach.arctic.reader.image_source`). A cropped image has its
  own intrinsics each frame, from the processed sequence's crop box
  (:func:`reach.arctic.reader.crop_cameras`), and the view's pose.
* the tokens are assembled into a :class:`reach.tokens.dataset.TakeTokens` per sequence (labels:
  the GT in flat-hand-mean, world), REACH-Net runs autoregressively over the sequence's protocol
  frames (:func:`reach.evaluation.predict_reach_net`).

Scoring (:func:`frame_errors`): ARCTIC's ``mpjpe.ra`` (:func:`reach.metrics.arctic_mpjpe_ra`,
wrist-aligned MPJPE averaged over the valid hands of each frame, ``src/utils/eval_modules.py::
eval_mpjpe_ra``) of the 21 joints posed from the predicted world orientation, θ and β through the
hand model REACH-Net's labels are in (:func:`reach.body.hand_model.labels_hand_model`: β has
that model's basis) vs the GT joints (ARCTIC's MANO parameters through its model,
:func:`reach.arctic.reader.hand_models`), both root-relative; a hand counts in a frame where ARCTIC's ``left_valid`` / ``right_valid`` × ``is_valid`` hold in at least
one of ``arctic.views`` (:func:`eval_masks`: from ``processed_seqs/`` where the sequence has
one, else ARCTIC's hand rule against the full image), and a frame with no valid hand is not
scored (NaN). PA-MPJPE (per valid hand, averaged over hands) for reference; and the trivial
**mean-pose reference** (the REACH training labels' mean θ, β and world orientation,
:func:`reach.evaluation.mean_pose_model`) on the same frames and hands. The mean world
orientation is expressed in REACH's room frame, which ARCTIC's world frame is not: it is only
a floor that a model that learnt nothing transferable would reach.

Outputs: ``<out>/per_frame.parquet`` (subject, sequence, frame, mpjpe_ra_mm, pa_mpjpe_mm,
mean_pose_mpjpe_ra_mm, views_ok, person_views, left_valid, right_valid; one row per protocol
frame), ``<out>/per_sequence.parquet`` (the means, ``n_frames`` protocol frames, ``n_scored``
frames with a valid hand, person_share, ``images`` the folder read, ``valid_source``
``processed_seqs`` or ``image_bounds``) and the flat metrics JSON (``mpjpe_ra_mm``,
``mpjpe_ra_mm_std``, ``pa_mpjpe_mm``, ``mean_pose_mpjpe_ra_mm``, ``n_frames`` the scored frames,
``n_sequences``, ``n_views``, ``person_share``; null where undefined).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from reach import metrics as M
from reach.arctic import protocol as P
from reach.arctic import reader as A
from reach.body.hand import HandLayer, HandModelData
from reach.io.atomic import atomic_dir, write_json_atomic
from reach.io.errors import CaptureError
from reach.models.registry import check_input_dims
from reach.perception.background import FRAMES_PER_TAKE, median_background
from reach.prediction import mean_pose_model, predict_reach_net, root_relative_joints
from reach.tokens.build import view_inputs
from reach.tokens.dataset import LABEL_KEYS, VIEW_KEYS, TakeTokens, load_tokens

log = logging.getLogger(__name__)

CROP_M = 0.85
"""the hand crop's side in metres at the wrist's depth (REACH: half a 1.7 m person's height)."""
CHUNK = 32
"""frames decoded and run through the backbones at once (ARCTIC's images are 2800 × 2000)."""
ARCTIC_FPS = 30.0
METRIC_KEYS = (
    "mpjpe_ra_mm",
    "mpjpe_ra_mm_std",
    "pa_mpjpe_mm",
    "mean_pose_mpjpe_ra_mm",
    "n_frames",
    "n_sequences",
    "n_views",
    "person_share",
)


def hand_boxes(joints: np.ndarray, camera, crop_m: float = CROP_M) -> np.ndarray:
    """``(T, 2, 3)`` hand crops (centre x, y, side; image px) of both hands in ``camera`` from the
    GT world joints ``(T, 2, 21, 3)``: the projected centroid of the 21 joints and
    ``side = fx · crop_m / z_wrist`` (module docstring). NaN where the hand is behind the camera."""
    J = np.asarray(joints, np.float64)
    uv = np.asarray(camera.project(J.mean(2)))  # (T, 2, 2), NaN where invalid
    z = (J[:, :, 0] @ np.asarray(camera.R).T + np.asarray(camera.t))[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        side = np.where(z > 1e-6, camera.K[0, 0] * crop_m / z, np.nan)
    return np.concatenate([uv, side[..., None]], -1)


def _body(body_backend, frames: np.ndarray, background: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``keypoints (B, 17, 3)``, ``regions (B, 4)`` and ``person (B,)`` from the body backend."""
    res = body_backend(frames, background=background) if background is not None else body_backend(frames)
    return res.keypoints, res.regions, np.isfinite(res.person_box).all(1)


def sequence_tokens(
    root: Path,
    subject: str,
    seq: str,
    misc: A.ArcticSubject,
    views: Sequence[int],
    labels: Mapping[str, np.ndarray],
    body_backend,
    features,
    regressor,
    *,
    conf_min: float,
    crop_px: int,
    crop_m: float = CROP_M,
    chunk: int = CHUNK,
    frames: np.ndarray | None = None,
    source: str = "images",
    processed: A.ArcticProcessed | None = None,
) -> tuple[TakeTokens, np.ndarray]:
    """The MANO ``frames`` of one sequence (default all; the evaluation passes ARCTIC's,
    :func:`reach.arctic.protocol.protocol_frames`) as REACH-Net input: a :class:`TakeTokens`
    with ``cameras = views`` (in the given order) and the per-(frame, view) person flags
    ``(F, C)`` of the body backend. ``labels``: the whole sequence's :func:`reach.arctic.reader.
    gt_labels`. ``source``: the image folder; ``cropped_images`` need ``processed`` (its boxes
    give each frame's intrinsics, :func:`reach.arctic.reader.crop_cameras`).

    Raises:
        CaptureError: an image is missing or malformed, or ``cropped_images`` with a background
            person detector (the crops move with ARCTIC's box every frame: no fixed background).
    """
    T_all = len(labels["label_joints"])
    fr = np.arange(T_all, dtype=np.int64) if frames is None else np.asarray(frames, np.int64)
    F = len(fr)
    J = np.asarray(labels["label_joints"])[fr]
    needs_background = getattr(body_backend, "needs_background", False)
    if source == "cropped_images":
        if processed is None:
            raise ValueError("source 'cropped_images' needs the processed sequence's crop boxes")
        if needs_background:
            raise CaptureError(
                Path(root) / "cropped_images" / subject / seq,
                "cropped images move with ARCTIC's box every frame, so a background person detector "
                "(perception.body) has no fixed background: use images/ (arctic.images)",
            )
    cams = A.arctic_cameras(misc)
    per_view, person = [], np.zeros((F, len(views)), bool)
    for c, v in enumerate(views):
        cam = cams[v - 1]
        frame_cams = None if processed is None or source == "images" else A.crop_cameras(misc, v, processed.bbox[fr, v])
        if frame_cams is None:
            boxes = hand_boxes(J, cam, crop_m)
        else:
            boxes = np.concatenate([hand_boxes(J[i : i + 1], frame_cams[i], crop_m) for i in range(F)])
        background = None
        if needs_background:  # ARCTIC's allocentric cameras are static
            pick = fr[np.unique(np.linspace(0, F - 1, FRAMES_PER_TAKE).round().astype(int))]
            background = median_background(A.read_frames(root, subject, seq, v, pick, misc, source))
        parts = []
        for s in range(0, F, chunk):
            idx = np.arange(s, min(s + chunk, F))
            images = A.read_frames(root, subject, seq, v, fr[idx], misc, source)
            kp, regions, found = _body(body_backend, images, background)
            person[idx, c] = found
            if frame_cams is None:
                parts.append(
                    view_inputs(images, kp, regions, cam, features, regressor, conf_min, crop_px, hand_boxes=boxes[idx])
                )
                continue
            for k, i in enumerate(idx):  # a camera per cropped frame
                parts.append(
                    view_inputs(
                        images[k : k + 1],
                        kp[k : k + 1],
                        regions[k : k + 1],
                        frame_cams[i],
                        features,
                        regressor,
                        conf_min,
                        crop_px,
                        hand_boxes=boxes[i : i + 1],
                    )
                )
        cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        centre = cam.center
        cols.update(
            {
                "cam_R": np.broadcast_to(np.asarray(cam.R, float), (F, 3, 3)).copy(),
                "cam_t": np.broadcast_to(np.asarray(cam.t, float), (F, 3)).copy(),
                "distance_m": np.linalg.norm(J[:, :, 0] - centre, axis=-1),
                "hand_seg_px": np.zeros((F, 2), np.float32),
            }
        )
        per_view.append(cols)
    tensors = {}
    for k in VIEW_KEYS:
        a = np.stack([pv[k] for pv in per_view], 1)  # (F, C, ...)
        tensors[k] = (
            torch.from_numpy(a)
            if a.dtype in (bool, np.uint8)
            else torch.from_numpy(np.nan_to_num(a).astype(np.float32))
        )
    lab = {}
    for k in LABEL_KEYS:
        a = np.asarray(labels[k])[fr]
        lab[k] = torch.from_numpy(a) if a.dtype == bool else torch.from_numpy(np.nan_to_num(a).astype(np.float32))
    image_index = np.broadcast_to(fr[:, None] + misc.ioi_offset, (F, len(views))).copy()
    take = TakeTokens(
        take=f"{subject}/{seq}",
        subject=subject,
        room="arctic",
        cameras=[str(v) for v in views],
        ref_frame=fr.copy(),
        time_ref=fr / ARCTIC_FPS,
        views=tensors,
        labels=lab,
        frames=image_index,
    )
    return take, person


def sequence_protocol(
    root: Path,
    subject: str,
    seq: str,
    misc: A.ArcticSubject,
    n_frames: int,
    views: Sequence[int],
    images: str = "auto",
    trim: int = P.TRIM_FRAMES,
) -> tuple[np.ndarray, A.ArcticProcessed | None, str]:
    """What the protocol evaluates of one sequence of ``n_frames`` MANO frames: its frames
    (:func:`reach.arctic.protocol.protocol_frames`), its processed sequence (None where
    ``processed_seqs/`` has none) and the image folder read (:func:`reach.arctic.reader.image_source`).

    Raises:
        CaptureError: no frame is left after the trimming (naming the MANO file), a malformed
            processed sequence, no image folder, or ``cropped_images`` without the processed
            sequence that gives their intrinsics (naming the missing file).
    """
    keep = P.protocol_frames(n_frames, misc.ioi_offset, trim)
    if not len(keep):
        raise CaptureError(
            A.mano_path(root, subject, seq),
            f"{n_frames} frames leave none to evaluate: ARCTIC's protocol drops images < {trim} and "
            f">= {n_frames - trim} (arctic.trim_frames; ioi_offset {misc.ioi_offset})",
        )
    has_processed = A.processed_path(root, subject, seq).is_file()
    processed = A.read_processed(root, subject, seq, n_frames) if has_processed else None
    source = A.image_source(root, subject, seq, views, images)
    if source == "cropped_images" and processed is None:
        raise CaptureError(
            A.processed_path(root, subject, seq),
            "file missing: cropped_images/ need ARCTIC's per-frame crop boxes ('bbox') of the "
            "processed sequence (scripts_data/process_seqs.py) for their intrinsics",
        )
    return keep, processed, source


def eval_masks(
    misc: A.ArcticSubject,
    views: Sequence[int],
    joints: np.ndarray,
    frames: np.ndarray,
    processed: A.ArcticProcessed | None,
) -> np.ndarray:
    """``(F, 2)`` bool (left, right): the hands ARCTIC's protocol scores at MANO ``frames`` seen
    from ``views`` (:func:`reach.arctic.protocol.frame_valid`): ``left_valid`` / ``right_valid`` ×
    ``is_valid`` of the processed sequence where there is one, else ARCTIC's hand rule against
    each view's full image (:func:`reach.arctic.protocol.bounds_valid`; ``joints (T, 2, 21, 3)``
    the whole sequence's GT world joints)."""
    fr = np.asarray(frames, np.int64)
    vs = [int(v) for v in views]
    if processed is not None:
        hand = np.stack([processed.left_valid[fr][:, vs], processed.right_valid[fr][:, vs]], -1)  # (F, V, 2)
        return P.frame_valid(hand, processed.is_valid[fr][:, vs])
    J = np.asarray(joints)[fr]
    hand = np.stack([P.bounds_valid(J, misc.world2cam[v - 1], misc.K[v - 1], misc.size(v)) for v in vs], 1)
    return P.frame_valid(hand, np.ones(hand.shape[:2], bool))


def flat_layers(hands: Mapping[str, HandModelData]) -> list[HandLayer]:
    """Flat-hand-mean float64 layers (left, right) that θ predictions are posed through."""
    return [HandLayer(hands[s], flat_hand_mean=True, dtype=torch.float64) for s in A.SIDES]


def frame_errors(
    O_world: np.ndarray,
    hand_pose: np.ndarray,
    betas: np.ndarray,
    labels: Mapping[str, np.ndarray],
    layers: Sequence[HandLayer],
    valid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per frame ``(T,)`` mm: ARCTIC's ``mpjpe.ra`` and PA-MPJPE (mean over the valid hands; NaN
    where none) of predictions ``O_world (T,2,3,3)``, ``hand_pose (T,2,45)`` flat-hand-mean,
    ``betas (T,2,k)`` against the labels' joints; ``valid (T, 2)`` the hands to score (default the
    labels' ``label_valid``; the evaluation passes :func:`eval_masks`)."""
    valid = np.asarray(labels["label_valid"] if valid is None else valid, bool)
    gt = np.asarray(labels["label_joints"], np.float64)
    pred = np.stack([root_relative_joints(layers[h], O_world[:, h], hand_pose[:, h], betas[:, h]) for h in range(2)], 1)
    gt_rel = gt - gt[:, :, :1]
    ra = M.arctic_mpjpe_ra(pred[:, 0], gt_rel[:, 0], pred[:, 1], gt_rel[:, 1], valid[:, 0], valid[:, 1])
    pa = np.stack([M.pa_mpjpe(pred[:, h], gt_rel[:, h], valid=valid[:, h]) for h in range(2)], 1)
    n = np.isfinite(pa).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        pa_mean = np.where(n > 0, np.where(np.isfinite(pa), pa, 0.0).sum(1) / np.maximum(n, 1), np.nan)
    return 1000 * ra, 1000 * pa_mean


def training_mean_pose(tokens_dir: str | Path) -> dict[str, np.ndarray]:
    """:func:`reach.evaluation.mean_pose_model` of the training tokens.

    Raises:
        CaptureError: no training tokens, or a hand without any label.
    """
    try:
        return mean_pose_model(load_tokens(tokens_dir, ("train",)))
    except ValueError as err:
        raise CaptureError(Path(tokens_dir) / "train", str(err)) from None


def summarize(per_frame: pd.DataFrame, n_sequences: int, n_views: int, person_share: float | None) -> dict:
    """The flat metrics (module docstring); None (JSON null) where nothing is defined."""

    def stat(col: str, fn) -> float | None:
        v = per_frame[col].to_numpy(float)
        v = v[np.isfinite(v)]
        return float(fn(v)) if len(v) else None

    return {
        "mpjpe_ra_mm": stat("mpjpe_ra_mm", np.mean),
        "mpjpe_ra_mm_std": stat("mpjpe_ra_mm", np.std),
        "pa_mpjpe_mm": stat("pa_mpjpe_mm", np.mean),
        "mean_pose_mpjpe_ra_mm": stat("mean_pose_mpjpe_ra_mm", np.mean),
        "n_frames": int(np.isfinite(per_frame["mpjpe_ra_mm"].to_numpy(float)).sum()),
        "n_sequences": int(n_sequences),
        "n_views": int(n_views),
        "person_share": None if person_share is None else float(person_share),
    }


def run_arctic(
    root: str | Path,
    net,
    body_backend,
    features,
    regressor,
    mean_pose: Mapping[str, np.ndarray],
    out: Path,
    metrics_path: Path,
    *,
    views: Sequence[int] = (1, 5),
    hands: Mapping[str, HandModelData] | None = None,
    prediction_hands: Mapping[str, HandModelData] | None = None,
    subjects: Sequence[str] | None = None,
    conf_min: float = 0.3,
    crop_px: int = 32,
    trim: int = P.TRIM_FRAMES,
    images: str = "auto",
    checkpoint: str | Path = "model.pt",
    progress: bool = True,
) -> dict:
    """Evaluate ``net`` zero-shot on every sequence under ``root`` (of ``subjects``); writes
    ``out`` (rewritten atomically) and ``metrics_path``; returns the metrics plus ``seconds``.

    ``body_backend``, ``features``, ``regressor``: the ``body``, ``body_features`` and
    ``hand_regressor`` perception backends; ``mean_pose``: :func:`training_mean_pose`;
    ``hands``: ARCTIC's hand model, its GT parameters' (:func:`reach.arctic.reader.hand_models`;
    default the built-in hand of the twin's size); ``prediction_hands``: the model of REACH-Net's
    θ/β and of the mean pose, their training labels' (same default); ``trim``: the images ARCTIC's
    splits drop at each end (``arctic.trim_frames``); ``images``: ``auto``, ``images`` or
    ``cropped_images`` (``arctic.images``, :func:`reach.arctic.reader.image_source`);
    ``checkpoint``: named in errors.

    Raises:
        CaptureError: a malformed ARCTIC file (naming it), a sequence with no frame left after
            the trimming, cropped images without their processed sequence; CheckpointError:
            feature widths differ.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    root = Path(root)
    views = [int(v) for v in views]
    for v in views:
        if v not in A.ALLOCENTRIC_VIEWS:
            raise ValueError(f"views: expected allocentric view ids 1–8, got {views}")
    check_input_dims(
        net.cfg,
        {"body_dim": features.channels, "hand_dim": regressor.cfg.feature_dim},
        checkpoint,
        "use the perception checkpoints the model's tokens were made with",
    )
    misc = A.read_misc(root)
    seqs = A.list_sequences(root, subjects)
    unknown = sorted({s for s, _ in seqs} - set(misc))
    if unknown:
        raise CaptureError(A.misc_path(root), f"no cameras for subject(s) {unknown} that raw_seqs holds")
    hands = hands or A.hand_models(None)
    layers = flat_layers(prediction_hands or A.hand_models(None))
    net.eval()
    rows, seq_info, n_person, n_view_frames = [], [], 0, 0
    for subject, seq in tqdm(seqs, desc="arctic", unit="seq", disable=not progress):
        m = misc[subject]
        mano = A.read_mano(root, subject, seq)
        labels = A.gt_labels(mano, hands)
        T_all = len(labels["label_joints"])
        keep, processed, source = sequence_protocol(root, subject, seq, m, T_all, views, images, trim)
        valid = eval_masks(m, views, labels["label_joints"], keep, processed)
        take, person = sequence_tokens(
            root,
            subject,
            seq,
            m,
            views,
            labels,
            body_backend,
            features,
            regressor,
            conf_min=conf_min,
            crop_px=crop_px,
            crop_m=net.cfg.nominal_half_height_m,
            frames=keep,
            source=source,
            processed=processed,
        )
        kept = {k: np.asarray(v)[keep] for k, v in labels.items()}
        pred = predict_reach_net(net, take, np.arange(len(views)))
        ra, pa = frame_errors(pred.O_world, pred.hand_pose, pred.betas, kept, layers, valid)
        F = len(keep)
        mp = {k: np.repeat(np.asarray(v, np.float64)[None], F, 0) for k, v in mean_pose.items()}
        mean_ra, _ = frame_errors(mp["O_world"], mp["hand_pose"], mp["betas"], kept, layers, valid)
        n_person += int(person.sum())
        n_view_frames += person.size
        seq_info.append(
            {
                "subject": subject,
                "sequence": seq,
                "images": source,
                "valid_source": "processed_seqs" if processed is not None else "image_bounds",
            }
        )
        rows.append(
            pd.DataFrame(
                {
                    "subject": subject,
                    "sequence": seq,
                    "frame": keep,
                    "mpjpe_ra_mm": ra,
                    "pa_mpjpe_mm": pa,
                    "mean_pose_mpjpe_ra_mm": mean_ra,
                    "views_ok": take.views["view_ok"].sum(1).numpy().astype(np.int64),
                    "person_views": person.sum(1).astype(np.int64),
                    "left_valid": valid[:, 0],
                    "right_valid": valid[:, 1],
                }
            )
        )
    frames = pd.concat(rows, ignore_index=True)
    g = frames.groupby(["subject", "sequence"], sort=True)
    per_seq = g[["mpjpe_ra_mm", "pa_mpjpe_mm", "mean_pose_mpjpe_ra_mm"]].mean()
    per_seq["n_frames"] = g.size()
    per_seq["n_scored"] = g["mpjpe_ra_mm"].count()
    per_seq["person_share"] = g["person_views"].sum() / (per_seq["n_frames"] * len(views))
    per_seq = per_seq.reset_index().merge(pd.DataFrame(seq_info), on=["subject", "sequence"], how="left")
    summary = summarize(frames, len(seqs), len(views), n_person / n_view_frames if n_view_frames else None)
    with atomic_dir(out) as tmp:
        frames.to_parquet(tmp / "per_frame.parquet", index=False)
        per_seq.to_parquet(tmp / "per_sequence.parquet", index=False)
    write_json_atomic(metrics_path, summary, allow_nan=False)
    seconds = time.perf_counter() - t0
    log.info(
        "arctic: %d sequences, %d protocol frames (%d scored), %d views in %.1f s",
        len(seqs),
        len(frames),
        summary["n_frames"],
        len(views),
        seconds,
    )
    return {**summary, "seconds": seconds}
