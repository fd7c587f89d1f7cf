"""``reach report``: read what the evaluation stages wrote, build every table and figure in memory,
then write them (each file atomically) and ``reports/README.md``.

Inputs (read only; a missing one gives ``—`` cells or a placeholder figure and a warning, which
the README lists under "Missing inputs"):

* ``<metrics>/<model>.json`` for every model in :data:`reach.report.tables.MODEL_NAMES`, plus
  ``arctic.json`` and ``annotation.json``;
* ``<eval>/<model>/per_clip.parquet`` (p-values), ``<eval>/reach_net/per_frame.parquet`` (the
  full model on the cross-room test room), ``<eval>/<model>/predictions/<take>.npz`` (figures);
* ``<captures>/<take>/`` (calibration and room videos of the figure's take; every take's
  take.json, calibration.json and room-video headers for the dataset table);
* ``<curves>/<run>/plots/metrics/*.tsv`` (dvclive layout), ``<twin_stats>``, ``<tokens>/manifest.json``.

Outputs: ``<tables>/<name>.{md,tex,csv}`` for the tables of :func:`reach.report.tables.all_tables`
(``baselines``, ``distance``, ``ablations``, ``generalisation``, ``annotation_accuracy``,
``dataset``), ``<figures>/{qualitative,trajectory,curves}.png`` and the README. Equal inputs give
byte-identical outputs.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reach.io.atomic import atomic_file
from reach.io.errors import FileFieldError
from reach.report import figures as FG
from reach.report import tables as T

log = logging.getLogger(__name__)

TABLE_FORMATS = ("md", "tex", "csv")
FIGURES = ("qualitative", "trajectory", "curves")
METRIC_COLUMNS = ("pa_mpjpe_mm", "joint_angle_deg", "mpjpe_mm")
PER_FRAME_COLUMNS = ("take", "hand", "room")
#: Runs shown first in the curves figure, in this order (then any other run found, by name).
CURVE_RUNS = ("s1", "s2") + tuple(n for n, _, _ in T.BASELINES if n != "mean_pose")
CURVE_LABELS = {"s1": "s1 (REACH-Net stage 1)", "s2": "s2 (REACH-Net stage 2)"}


class ReportInputError(FileFieldError):
    """An input of the report exists but is malformed (bad JSON, missing column, wrong shape)."""


# ------------------------------------------------------------------------------------------------
# readers


def read_json_or_none(path: Path) -> dict | None:
    """The JSON object in ``path``, or None (with a warning) when the file does not exist."""
    if not path.is_file():
        log.warning("missing input %s: its cells show %s", path, T.MISSING)
        return None
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ReportInputError(path, f"not valid JSON: {err}") from None
    if not isinstance(obj, dict):
        raise ReportInputError(path, f"expected a JSON object, got {type(obj).__name__}")
    return obj


def read_parquet_or_none(path: Path, columns: Sequence[str], shows: str = "its p-values show"):
    """The DataFrame in ``path`` (``columns`` required), or None (with a warning ``missing input
    <path>: <shows> —``) when missing."""
    import pandas as pd

    if not path.is_file():
        log.warning("missing input %s: %s %s", path, shows, T.MISSING)
        return None
    try:
        df = pd.read_parquet(path)
    except Exception as err:  # noqa: BLE001 — pyarrow raises several types for a corrupt file
        raise ReportInputError(path, f"cannot read Parquet: {err}") from None
    lacking = [c for c in columns if c not in df.columns]
    if lacking:
        raise ReportInputError(path, f"missing column(s) {lacking}; have {list(df.columns)}")
    return df


def read_curves(run_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """dvclive curves of one run: ``<run_dir>/plots/metrics/<name>.tsv`` (header ``step<TAB><name>``)
    -> ``{name: (steps (n,), values (n,))}``, sorted by name; {} when the directory is missing."""
    out = {}
    d = run_dir / "plots" / "metrics"
    if not d.is_dir():
        return out
    for f in sorted(d.glob("*.tsv")):
        lines = f.read_text(encoding="utf-8").splitlines()
        if not lines or lines[0].split("\t")[0] != "step":
            raise ReportInputError(f, "expected a dvclive TSV with a 'step' column first")
        try:
            rows = np.array([[float(x) for x in line.split("\t")[:2]] for line in lines[1:] if line.strip()])
        except ValueError as err:
            raise ReportInputError(f, f"non-numeric value: {err}") from None
        if rows.size:
            out[f.stem] = (rows[:, 0], rows[:, 1])
    return out


@dataclass(frozen=True)
class TakePredictions:
    """``pipeline/eval/<model>/predictions/<take>.npz`` (F reference frames, C cameras, V
    prediction sets of n views each): ``ref_frame (F,)`` int, ``time_ref (F,)`` s,
    ``camera_names (C,)``, ``video_frame (F, C)`` int (-1 none), ``views (V, n)`` camera indices
    per prediction set, ``joints`` / ``joints_rel (V, F, 2, 21, 3)`` m world (root-relative in
    world orientation; hand 0 left, 1 right; NaN where none), ``gt_joints (F, 2, 21, 3)``,
    ``view_ok (F, C)`` bool, ``hand_seg_px (F, C, 2)`` px²."""

    ref_frame: np.ndarray
    time_ref: np.ndarray
    camera_names: tuple[str, ...]
    video_frame: np.ndarray
    views: np.ndarray
    joints: np.ndarray
    joints_rel: np.ndarray
    gt_joints: np.ndarray
    view_ok: np.ndarray
    hand_seg_px: np.ndarray

    def view_set(self, camera: str) -> int:
        """Index of the prediction set that saw ``camera`` (the first such; 0 if none did)."""
        for v, cams in enumerate(self.views):
            if camera in [self.camera_names[c] for c in cams]:
                return v
        return 0


def load_predictions(path: Path) -> TakePredictions:
    """Read and validate one predictions file (:class:`TakePredictions`)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise ReportInputError(path, f"cannot read npz: {err}") from None
    need = [f for f in TakePredictions.__dataclass_fields__ if f not in d]
    if need:
        raise ReportInputError(path, f"missing array(s) {need}; have {sorted(d)}")
    F, C = d["ref_frame"].shape[0], d["camera_names"].shape[0]
    views = np.asarray(d["views"])
    V = views.shape[0] if views.ndim == 2 else -1
    want = {
        "ref_frame": (F,),
        "time_ref": (F,),
        "camera_names": (C,),
        "video_frame": (F, C),
        "views": views.shape,
        "joints": (V, F, 2, 21, 3),
        "joints_rel": (V, F, 2, 21, 3),
        "gt_joints": (F, 2, 21, 3),
        "view_ok": (F, C),
        "hand_seg_px": (F, C, 2),
    }
    for k, shape in want.items():
        if d[k].shape != shape or (k == "views" and (views.ndim != 2 or V < 1)):
            raise ReportInputError(path, f"expected shape {shape if k != 'views' else '(V, n)'}, got {d[k].shape}", k)
    if views.size and (views.min() < 0 or views.max() >= C):
        raise ReportInputError(path, f"camera indices must lie in [0, {C})", "views")
    return TakePredictions(
        ref_frame=d["ref_frame"].astype(np.int64),
        time_ref=d["time_ref"].astype(float),
        camera_names=tuple(str(c) for c in d["camera_names"]),
        video_frame=d["video_frame"].astype(np.int64),
        views=views.astype(np.int64),
        joints=d["joints"].astype(float),
        joints_rel=d["joints_rel"].astype(float),
        gt_joints=d["gt_joints"].astype(float),
        view_ok=d["view_ok"].astype(bool),
        hand_seg_px=d["hand_seg_px"].astype(float),
    )


def capture_summary(captures: Path) -> dict | None:
    """``{"takes": n, "cameras": [room cameras per take], "duration_s": Σ longest room video /
    fps, "activities": {take: its activities, comma-separated}}`` over the take directories under ``captures`` (metadata and video headers only); None
    (with a warning) when there are none."""
    from reach.io.capture import find_captures, load_capture
    from reach.io.video import probe_video

    takes = find_captures(captures) if captures.is_dir() else []
    if not takes:
        log.warning(
            "missing input %s: no takes, the dataset table's camera and duration rows show %s", captures, T.MISSING
        )
        return None
    cams, duration, activities = [], 0.0, {}
    for take_dir in takes:
        cap = load_capture(take_dir, check_videos=False)
        cams.append(len(cap.room_camera_ids))
        frames = max(probe_video(p, verify="header").frame_count for p in cap.room_videos.values())
        duration += frames / cap.take.fps
        activities[cap.take.take_id] = ", ".join(cap.take.activities)
    return {"takes": len(takes), "cameras": cams, "duration_s": duration, "activities": activities}


# ------------------------------------------------------------------------------------------------
# figures


def _predictions_for(eval_dir: Path, take: str, names: Sequence[str]) -> dict[str, TakePredictions]:
    out = {}
    for name in names:
        p = eval_dir / name / "predictions" / f"{take}.npz"
        if p.is_file():
            out[name] = load_predictions(p)
    return out


def _pick_take(eval_dir: Path, captures: Path, take: str | None) -> str | None:
    pred_dir = eval_dir / T.FULL_MODEL / "predictions"
    if take is not None:
        return take
    found = sorted(p.stem for p in pred_dir.glob("*.npz")) if pred_dir.is_dir() else []
    with_capture = [t for t in found if (captures / t).is_dir()]
    return (with_capture or [None])[0]


def _aligned(
    pred: TakePredictions, ref_frames: np.ndarray, camera: str, rel_anchor: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """World joints ``(R, 2, 21, 3)`` of the set that saw ``camera`` at ``ref_frames`` (with
    ``rel_anchor (R, 2, 3)``: the root-relative joints placed there), and an ``(R, 2)`` mask of
    estimates to draw dashed (none)."""
    v = pred.view_set(camera)
    pos = {int(f): i for i, f in enumerate(pred.ref_frame)}
    R = len(ref_frames)
    joints = np.full((R, 2, 21, 3), np.nan)
    dashed = np.zeros((R, 2), bool)
    for r, f in enumerate(ref_frames):
        i = pos.get(int(f))
        if i is None:
            continue
        if rel_anchor is None:
            joints[r] = pred.joints[v, i]
        else:  # the pose (and world orientation) at the true wrist: the figure compares hand poses
            joints[r] = pred.joints_rel[v, i] + rel_anchor[r][:, None]
    return joints, dashed


def _method_order(preds: Mapping[str, TakePredictions]) -> list[str]:
    return [n for n, _, _ in T.BASELINES if n in preds and n != "mean_pose"] + [T.FULL_MODEL]


def qualitative_figure(eval_dir: Path, captures: Path, take: str | None, n_frames: int) -> tuple[bytes, dict]:
    """The qualitative grid PNG of one test take and what it shows (``take``, ``frames``,
    ``camera``, ``methods``); a placeholder PNG when the take, its REACH-Net predictions or its
    capture are missing."""
    from reach.io.capture import load_capture
    from reach.io.video import read_frames

    take = _pick_take(eval_dir, captures, take)
    if take is None:
        log.warning(
            "missing input %s: no REACH-Net predictions with a capture; the qualitative and trajectory "
            "figures are placeholders",
            eval_dir / T.FULL_MODEL / "predictions",
        )
        return FG.placeholder_png("Qualitative results", "no REACH-Net predictions found"), {}
    preds = _predictions_for(eval_dir, take, [n for n, _, _ in T.BASELINES] + [T.FULL_MODEL])
    if T.FULL_MODEL not in preds or not (captures / take).is_dir():
        what = captures / take if T.FULL_MODEL in preds else eval_dir / T.FULL_MODEL / "predictions" / f"{take}.npz"
        log.warning("missing input %s: the qualitative figure is a placeholder", what)
        return FG.placeholder_png("Qualitative results", f"missing {what}"), {}
    full = preds[T.FULL_MODEL]
    cams = [int(c) for c in full.views[0]]
    names = [full.camera_names[c] for c in cams]
    rows = FG.choose_frames(full.gt_joints, full.hand_seg_px, full.view_ok, full.video_frame, cams, n_frames)
    if not rows:
        log.warning("qualitative figure: take %s has no frame with ground truth and video in %s", take, names)
        return FG.placeholder_png("Qualitative results", f"{take}: no frame with ground truth in {names}"), {}
    cap = load_capture(captures / take, check_videos=False)
    unknown = [n for n in names if n not in cap.room_camera_ids]
    if unknown:
        raise ReportInputError(
            eval_dir / T.FULL_MODEL / "predictions" / f"{take}.npz",
            f"cameras {unknown} are not in {captures / take} (has {cap.room_camera_ids})",
            "camera_names",
        )
    cameras = [cap.room_camera(n) for n in names]
    images: list[list[np.ndarray | None]] = [[None] * len(cams) for _ in rows]
    for c, (ci, name) in enumerate(zip(cams, names)):
        idx = [int(full.video_frame[f, ci]) for f in rows]
        ok = [i for i, x in enumerate(idx) if x >= 0]
        if ok:
            got = read_frames(cap.room_videos[name], [idx[i] for i in ok])
            for j, i in enumerate(ok):
                images[i][c] = got[j]
    truth = full.gt_joints[rows]
    ref = full.ref_frame[rows]
    methods = _method_order(preds)
    estimates = {T.LABELS[m]: _aligned(preds[m], ref, names[0], truth[:, :, 0]) for m in methods}
    titles = [f"frame {int(full.ref_frame[f])} (t = {full.time_ref[f]:.2f} s)" for f in rows]
    png = FG.qualitative_png(images, cameras, names, estimates, truth, titles)
    return png, {
        "take": take,
        "frames": [int(x) for x in ref],
        "camera": names[0],
        "cameras": names,
        "methods": [T.LABELS[m] for m in methods],
    }


def _wrist_error_mm(pred: np.ndarray, truth: np.ndarray, sel: np.ndarray) -> float | None:
    e = np.linalg.norm(pred[sel] - truth[sel], axis=-1)
    e = e[np.isfinite(e)]
    return float(1000 * e.mean()) if e.size else None


def trajectory_figure(
    eval_dir: Path, captures: Path, take: str | None, metrics: Mapping[str, Mapping | None], min_px: float
) -> tuple[bytes, dict]:
    """Wrist trajectory PNG of one hand across its longest occlusion (REACH-Net, the baseline with
    the lowest PA-MPJPE among those whose predictions place world wrists, the truth) and what it
    shows."""
    take = _pick_take(eval_dir, captures, take)
    preds = _predictions_for(eval_dir, take, [n for n, _, _ in T.BASELINES] + [T.FULL_MODEL]) if take else {}
    if T.FULL_MODEL not in preds:
        return FG.placeholder_png("Wrist trajectory", "no REACH-Net predictions found"), {}
    full = preds[T.FULL_MODEL]
    cams = [int(c) for c in full.views[0]]
    occ = FG.occluded_mask(full.view_ok, full.hand_seg_px, cams, min_px)
    wrist_gt = full.gt_joints[:, :, 0]  # (F, 2, 3)
    valid = np.isfinite(wrist_gt).all(-1)
    pick = FG.pick_occlusion(occ, valid)
    F = full.ref_frame.shape[0]
    dt = float(np.median(np.diff(full.time_ref))) if F > 1 else 1.0
    if pick is None:
        h, lo, hi, s, e = 1, 0, F, 0, 0
        note = "no occlusion with visible frames around it"
    else:
        h, s, e = pick
        pad = max(e - s, int(round(2.0 / dt)) if dt > 0 else 1)
        lo, hi = max(0, s - pad), min(F, e + pad)
        note = None
    cam0 = full.camera_names[cams[0]]
    baselines = [n for n, _, _ in T.BASELINES if n in preds and n != "mean_pose"]

    def rank(i_name):  # world wrists first, then the lowest PA-MPJPE, then table order
        i, name = i_name
        w = _aligned(preds[name], full.ref_frame, cam0, None)[0][:, :, 0]
        pa = T.metric(metrics.get(name), "pa_mpjpe_mm")
        return (not np.isfinite(w).any(), pa is None, pa or 0.0, i)

    best = min(enumerate(baselines), key=rank)[1] if baselines else None
    tracks, errors = {}, {}
    sel = np.zeros(F, bool)
    sel[s:e] = True
    for name in [T.FULL_MODEL] + ([best] if best else []):
        joints, _ = _aligned(preds[name], full.ref_frame, cam0, None)
        w = joints[:, h, 0]
        label = T.LABELS[name] + ("" if np.isfinite(w[lo:hi]).any() else " (no world wrist)")
        tracks[label] = w[lo:hi]
        errors[name] = _wrist_error_mm(w, wrist_gt[:, h], sel & valid[:, h]) if e > s else None
    side = FG.HAND_NAMES[h]
    title = f"{take}: {side} wrist" + (
        f" ({note})" if note else f", occluded t = {full.time_ref[s]:.2f}–{full.time_ref[e - 1]:.2f} s"
    )
    png = FG.trajectory_png(full.time_ref[lo:hi], tracks, wrist_gt[lo:hi, h], occ[lo:hi, h] & valid[lo:hi, h], title)
    return png, {
        "take": take,
        "hand": side,
        "occluded_s": (float(full.time_ref[s]), float(full.time_ref[e - 1])) if e > s else None,
        "baseline": T.LABELS[best] if best else None,
        "errors_mm": errors,
    }


def _curve_group(run: str) -> str:
    """Row of the curves figure a run belongs to (by its directory name)."""
    if run in ("s1", "s2") or run.startswith(T.CROSS_ROOM):
        return "REACH-Net"
    if any(run == n for n, _, _ in T.BASELINES):
        return "Baselines"
    if any(run.startswith(n) for n, _ in T.ABLATIONS):
        return "Ablations"
    return "Other runs"


def curves_figure(curves_root: Path) -> tuple[bytes, dict]:
    """Training-curves PNG of the runs under ``curves_root`` (every ``<run>/plots/metrics``: s1, s2
    first, then the rest by name; grouped into rows REACH-Net / Baselines / Ablations / Other) and
    ``{"runs": [labels], "last": {run: last loss_total}}``."""
    found = (
        sorted(p.name for p in curves_root.iterdir() if (p / "plots" / "metrics").is_dir())
        if curves_root.is_dir()
        else []
    )
    order = [r for r in CURVE_RUNS if r in found] + [r for r in found if r not in CURVE_RUNS]
    runs = {}
    for name in order:
        c = read_curves(curves_root / name)
        if c:
            runs[name] = c
    if not runs:
        log.warning("missing input %s: no training curves; the curves figure is a placeholder", curves_root)
        return FG.placeholder_png("Training curves", f"no runs under {curves_root}"), {"runs": [], "last": {}}
    last = {run: float(c["loss_total"][1][-1]) for run, c in runs.items() if "loss_total" in c}
    groups: dict[str, dict] = {g: {} for g in ("REACH-Net", "Baselines", "Ablations", "Other runs")}
    for name, c in runs.items():
        groups[_curve_group(name)][CURVE_LABELS.get(name, name)] = c
    return FG.curves_png(groups), {"runs": [CURVE_LABELS.get(n, n) for n in runs], "last": last}


# ------------------------------------------------------------------------------------------------
# README


def _f(x: Any, unit: str = "") -> str:
    s = T.fmt_num(x)
    return s if s == T.MISSING else f"{s}{unit}"


def _sentences(
    metrics: Mapping[str, Mapping | None], per_clip: Mapping[str, Any], gen: T.Table, room: str
) -> dict[str, str]:
    m = lambda name, key: T.metric(metrics.get(name), key)  # noqa: E731
    full = T.FULL_MODEL
    base = [(m(n, "pa_mpjpe_mm"), i, n, lab) for i, (n, lab, _) in enumerate(T.BASELINES) if n != "mean_pose"]
    base = [b for b in base if b[0] is not None]
    if base:
        _, _, bn, bl = min(base)
        best = (
            f"the best baseline, {bl}, {_f(m(bn, 'pa_mpjpe_mm'), ' mm')} / {_f(m(bn, 'joint_angle_deg'), '°')} "
            f"(Welch one-tailed p = {T.fmt_p(T.welch_p(per_clip, bn, 'pa_mpjpe_mm'))} on PA-MPJPE)"
        )
    else:
        best = "no baseline has been evaluated yet"
    n_s, n_c = m(full, "n_samples"), m(full, "n_clips")
    out = {
        "baselines": (
            f"REACH-Net reaches {_f(m(full, 'pa_mpjpe_mm'), ' mm')} PA-MPJPE and {_f(m(full, 'joint_angle_deg'), '°')} "
            f"joint-angle error on the test split ({T.MISSING if n_s is None else int(n_s)} (frame, hand) samples in "
            f"{T.MISSING if n_c is None else int(n_c)} one-second clips); {best}; the trivial mean-pose predictor "
            f"{_f(m('mean_pose', 'pa_mpjpe_mm'), ' mm')} / {_f(m('mean_pose', 'joint_angle_deg'), '°')}."
        )
    }
    out["placement"] = (
        f"With its world orientation REACH-Net's hands are {_f(m(full, 'mpjpe_mm'), ' mm')} MPJPE from the truth "
        f"(mean pose {_f(m('mean_pose', 'mpjpe_mm'), ' mm')}, Welch one-tailed p = "
        f"{T.fmt_p(T.welch_p(per_clip, 'mean_pose', 'mpjpe_mm'))}), its orientation "
        f"{_f(m(full, 'global_orient_deg'), '°')} off ({_f(m('mean_pose', 'global_orient_deg'), '°')}), its wrist "
        f"{_f(m(full, 'wrist_mm_median'), ' mm')} (median; the mean pose placed at the annotation's hand keypoints: "
        f"{_f(m('mean_pose', 'wrist_mm_median'), ' mm')})."
    )
    bins = ", ".join(
        f"{lab.split(' ')[0]} {_f(m(full, f'pa_mpjpe_mm_{b}'), ' mm')} "
        f"(n = {T.MISSING if m(full, f'n_{b}') is None else int(m(full, f'n_{b}'))})"
        for b, lab in T.BINS
    )
    out["distance"] = f"PA-MPJPE by hand-to-camera distance; REACH-Net: {bins}."
    abl = "; ".join(
        f"{lab} {_f(m(n, 'pa_mpjpe_mm'), ' mm')} (p = {T.fmt_p(T.welch_p(per_clip, n, 'pa_mpjpe_mm'))})"
        for n, lab in T.ABLATIONS
    )
    out["ablations"] = (
        f"The full model's PA-MPJPE is {_f(m(full, 'pa_mpjpe_mm'))} ± {_f(m(full, 'pa_mpjpe_mm_std'))} "
        f"mm; with a component removed: {abl}."
    )
    g = gen.rows
    out["generalisation"] = (
        f"On {room}, REACH-Net trained on all rooms reaches {_f(g[0]['pa'], ' mm')} / {_f(g[0]['ja'], '°')} and "
        f"trained without {room} {_f(g[1]['pa'], ' mm')} / {_f(g[1]['ja'], '°')}; on ARCTIC without fine-tuning "
        f"its MPJPE-RA is {_f(g[2]['ra'], ' mm')} (mean pose {_f(g[3]['ra'], ' mm')})."
    )
    a = lambda key: T.metric(metrics.get("annotation"), key)  # noqa: E731
    out["annotation_accuracy"] = (
        f"The automatic annotation is {_f(a('annotation_mpjpe_mm'), ' mm')} MPJPE / "
        f"{_f(a('annotation_pa_mpjpe_mm'), ' mm')} PA-MPJPE and {_f(a('annotation_joint_angle_deg'), '°')} from the "
        f"truth (the training labels' mean pose on the same frames: {_f(a('mean_pose_pa_mpjpe_mm'), ' mm')} / "
        f"{_f(a('mean_pose_joint_angle_deg'), '°')}); on the held-out subjects, whose truth no perception model "
        f"was trained on, {_f(a('annotation_pa_mpjpe_mm_heldout'), ' mm')} / "
        f"{_f(a('annotation_joint_angle_deg_heldout'), '°')} against {_f(a('mean_pose_pa_mpjpe_mm_heldout'), ' mm')} / "
        f"{_f(a('mean_pose_joint_angle_deg_heldout'), '°')}; the paper's manual protocol gives "
        f"{_f(a('manual_mpjpe_mm'), ' mm')} / {_f(a('manual_pa_mpjpe_mm'), ' mm')} here (paper: 30.60 / 11.30 mm)."
    )
    return out


_TABLE_TITLES = {
    "baselines": "Comparison with the baselines",
    "placement": "Hands in the world",
    "per_take": "Per test take",
    "distance": "Accuracy by distance",
    "ablations": "Ablations",
    "generalisation": "Generalisation (new room, ARCTIC)",
    "annotation_accuracy": "Annotation accuracy",
    "dataset": "Dataset",
}


def _rel(path: Path, start: Path) -> str:
    return Path(os.path.relpath(path, start)).as_posix()


def readme_text(
    tables: Sequence[T.Table],
    sentences: Mapping[str, str],
    figs: Mapping[str, dict],
    tables_dir: Path,
    figures_dir: Path,
    readme: Path,
    warnings: Sequence[str],
) -> str:
    """The README: every table (Markdown embedded, links to .tex/.csv) and figure with a sentence."""
    base = readme.parent
    lines = [
        "# REACH report",
        "",
        "Written by `reach report` from the evaluation outputs; do not edit (it is rewritten on every run).",
        "Numbers are measured on the pipeline's data (by default the synthetic twin at demo scale); the "
        "paper's own values (REACH-Net 14.47 mm PA-MPJPE / 14.48° on the real REACH data) are not comparable.",
        f"`{T.MISSING}`: input missing (model not evaluated yet, or no sample in that range); empty: not "
        "applicable. Bold: the best value in a column. p: Welch's one-tailed t-test on per-clip (1 s) means, "
        "H1 = the full model's error is lower.",
        "",
    ]
    for t in tables:
        links = ", ".join(f"[{ext}]({_rel(tables_dir / f'{t.name}.{ext}', base)})" for ext in ("tex", "csv"))
        lines += [f"## {_TABLE_TITLES.get(t.name, t.name)}", ""]
        if t.name in sentences:
            lines += [sentences[t.name], ""]
        lines += [T.to_markdown(t).rstrip("\n"), "", f"{t.caption} ({links})", ""]
    q, tr, cu = figs.get("qualitative", {}), figs.get("trajectory", {}), figs.get("curves", {})
    lines += ["## Figures", ""]
    if q:
        lines.append(
            f"![qualitative]({_rel(figures_dir / 'qualitative.png', base)})  \n"
            f"Qualitative results on test take {q['take']}, reference frames "
            f"{', '.join(str(f) for f in q['frames'])} (chosen where a hand is least visible in an input "
            f"view): the input views {', '.join(q['cameras'])} cropped around the hands, then "
            f"{', '.join(q['methods'])} and the ground truth projected onto {q['camera']} "
            "(left hand red, right hand blue; each estimate's pose and world orientation drawn at the true "
            "wrist, so the panels compare hand poses; the wrist positions are in the trajectory figure)."
        )
    else:
        lines.append(
            f"![qualitative]({_rel(figures_dir / 'qualitative.png', base)})  \n"
            "Qualitative results: not drawn (no REACH-Net predictions with a capture yet)."
        )
    lines.append("")
    if tr:
        err = tr["errors_mm"]
        occ = tr["occluded_s"]
        span = (
            f"while it is not visible in any input view ({occ[0]:.2f}–{occ[1]:.2f} s, shaded)"
            if occ
            else "(no occlusion with visible frames around it was found)"
        )
        errs = ", ".join(f"{T.LABELS[n]} {_f(v, ' mm')}" for n, v in err.items())
        lines.append(
            f"![trajectory]({_rel(figures_dir / 'trajectory.png', base)})  \n"
            f"World trajectory (x, y, z over time) of the {tr['hand']} wrist in take {tr['take']} "
            f"{span}: REACH-Net, {tr['baseline'] or 'no baseline'} and the ground truth"
            + (f"; mean wrist error over the occluded frames: {errs}." if occ else ".")
        )
    else:
        lines.append(
            f"![trajectory]({_rel(figures_dir / 'trajectory.png', base)})  \n"
            "Wrist trajectory: not drawn (no REACH-Net predictions yet)."
        )
    lines.append("")
    last = ", ".join(f"{run} {v:.4g}" for run, v in cu.get("last", {}).items())
    lines.append(
        f"![curves]({_rel(figures_dir / 'curves.png', base)})  \n"
        + (
            f"Training curves (total loss and validation curves vs step) of {', '.join(cu['runs'])}; "
            f"final total loss: {last or T.MISSING}."
            if cu.get("runs")
            else "Training curves: no runs found yet."
        )
    )
    lines.append("")
    if warnings:
        lines += ["## Missing inputs", ""] + [f"- {w}" for w in warnings] + [""]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------
# the stage


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def write_report(
    metrics_dir: Path,
    eval_dir: Path,
    captures: Path,
    curves: Path,
    twin_stats: Path,
    tokens_manifest: Path,
    tables_dir: Path,
    figures_dir: Path,
    readme: Path,
    *,
    cross_room_test_room: str = "living_b",
    take: str | None = None,
    n_frames: int = 3,
    occluded_px: float = 1.0,
) -> dict:
    """Build the report and write it.

    Args:
        metrics_dir: ``reports/metrics`` (``<model>.json``, ``arctic.json``, ``annotation.json``).
        eval_dir: ``pipeline/eval`` (``<model>/per_clip.parquet``, ``reach_net/per_frame.parquet``,
            ``<model>/predictions/<take>.npz``).
        captures: ``pipeline/captures``. curves: ``reports/train`` (dvclive runs).
        twin_stats: ``reports/twin_stats.json``. tokens_manifest: ``pipeline/tokens/manifest.json``.
        tables_dir, figures_dir, readme: where the outputs go.
        cross_room_test_room: the room the cross-room model was tested on (the full model is
            restricted to it for the comparison).
        take: the test take of the qualitative and trajectory figures (default: the first, by
            name, with REACH-Net predictions and a capture).
        n_frames: reference frames (rows) in the qualitative figure.
        occluded_px: a hand counts as not visible in a view below this segmented area (px²).

    Returns:
        ``{"tables": [paths], "figures": [paths], "readme": path, "warnings": [messages]}``.

    Every output is computed before the first is written; each file is written atomically.
    """
    collect = _Collect()
    logger = logging.getLogger("reach.report")
    level = logger.level
    if logger.getEffectiveLevel() > logging.WARNING:  # the README lists the warnings whatever the log level
        logger.setLevel(logging.WARNING)
    logger.addHandler(collect)
    try:
        models = list(T.MODEL_NAMES)
        metrics = {n: read_json_or_none(metrics_dir / f"{n}.json") for n in models}
        arctic = read_json_or_none(metrics_dir / "arctic.json")
        metrics["annotation"] = annotation = read_json_or_none(metrics_dir / "annotation.json")
        per_clip = {
            n: read_parquet_or_none(eval_dir / n / "per_clip.parquet", METRIC_COLUMNS)
            for n in models
            if n != T.CROSS_ROOM
        }
        per_frame = {
            n: read_parquet_or_none(
                eval_dir / n / "per_frame.parquet", PER_FRAME_COLUMNS + METRIC_COLUMNS, "its per-take row shows"
            )
            for n, _, _ in T.BASELINES + ((T.FULL_MODEL, T.FULL_LABEL, 3),)
        }
        full_frame = per_frame[T.FULL_MODEL]
        twin = read_json_or_none(twin_stats)
        manifest = read_json_or_none(tokens_manifest)
        caps = capture_summary(captures)
        tables = T.all_tables(
            metrics, per_clip, full_frame, arctic, annotation, twin, manifest, caps, cross_room_test_room, per_frame
        )
        gen = next(t for t in tables if t.name == "generalisation")
        sentences = _sentences(metrics, per_clip, gen, cross_room_test_room)
        q_png, q_info = qualitative_figure(eval_dir, captures, take, n_frames)
        t_png, t_info = trajectory_figure(eval_dir, captures, take, metrics, occluded_px)
        c_png, c_info = curves_figure(curves)
    finally:
        logger.removeHandler(collect)
        logger.setLevel(level)
    warnings = list(dict.fromkeys(collect.messages))
    outputs: dict[Path, bytes] = {}
    for t in tables:
        for ext, text in T.render(t).items():
            outputs[tables_dir / f"{t.name}.{ext}"] = text.encode("utf-8")
    for name, png in zip(FIGURES, (q_png, t_png, c_png)):
        outputs[figures_dir / f"{name}.png"] = png
    figs = {"qualitative": q_info, "trajectory": t_info, "curves": c_info}
    outputs[readme] = readme_text(tables, sentences, figs, tables_dir, figures_dir, readme, warnings).encode("utf-8")
    for path, data in outputs.items():
        with atomic_file(path, "wb") as fh:
            fh.write(data)
    log.info(
        "report: %d tables under %s, %d figures under %s, %s (%d missing inputs)",
        len(tables),
        tables_dir,
        len(FIGURES),
        figures_dir,
        readme,
        len(warnings),
    )
    return {
        "tables": [p for p in outputs if p.parent == tables_dir and p != readme],
        "figures": [figures_dir / f"{n}.png" for n in FIGURES],
        "readme": readme,
        "warnings": warnings,
    }
