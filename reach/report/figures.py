"""The report's figures as PNG bytes, from plain arrays (no file reading here).

* :func:`qualitative_png` — rows = reference frames, columns = the input room views cropped
  around the hands, then each method's 3D estimate and the ground truth projected onto the first
  input view (left hand red, right hand blue; the caller decides where the estimates sit — the
  report draws each pose at the true wrist; dashed where the caller marks an estimate);
* :func:`trajectory_png` — x, y, z of one wrist over time for several methods and the truth,
  occluded frames shaded;
* :func:`curves_png` — training curves (``loss_total`` and the ``val_*`` curves) of several runs.

Figures are drawn on a bare :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot
state, no display) and saved without the software/date metadata, so equal inputs give
byte-identical PNGs.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from reach.body.joints import PARENTS

HAND_COLOURS = ("#d62728", "#1f77b4")  # left red, right blue (the paper's convention)
HAND_NAMES = ("left", "right")
TRUTH_STYLE = {"color": "black", "lw": 1.6}
_METHOD_COLOURS = ("#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")


def _figure(w_in: float, h_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_in, h_in))
    FigureCanvasAgg(fig)
    return fig


def _png(fig, dpi: int, palette: bool = False) -> bytes:
    """PNG bytes without metadata; ``palette``: quantise to 256 colours (median cut, deterministic)
    to keep photo-like figures small."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    if not palette:
        return buf.getvalue()
    from PIL import Image

    buf.seek(0)
    img = Image.open(buf).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=True)
    return out.getvalue()


def placeholder_png(title: str, message: str) -> bytes:
    """A small PNG that says why a figure could not be drawn (so the output always exists)."""
    fig = _figure(6.0, 1.6)
    fig.text(0.5, 0.62, title, ha="center", va="center", fontsize=11, weight="bold")
    fig.text(0.5, 0.32, message, ha="center", va="center", fontsize=8, wrap=True)
    return _png(fig, 80)


# ------------------------------------------------------------------------------------------------
# frame choice and projection


def choose_frames(
    gt_joints: np.ndarray,
    hand_seg_px: np.ndarray,
    view_ok: np.ndarray,
    video_frame: np.ndarray,
    cams: Sequence[int],
    k: int = 3,
) -> list[int]:
    """Up to ``k`` reference-frame indices to show: frames with ground truth for both hands (or,
    if there is none, for one) and a video frame in every camera of ``cams``, ordered by how
    occluded a hand is in some view (smallest visible hand area, 0 where the person was not
    found), then by how visible it is in another view (largest area), then by frame; picks are at
    least ``F // (2k)`` frames apart. Returned sorted.

    Args:
        gt_joints: ``(F, 2, 21, 3)`` world truth (NaN where none).
        hand_seg_px: ``(F, C, 2)`` visible hand area per view and hand (px²).
        view_ok: ``(F, C)`` bool, the person was found in that view.
        video_frame: ``(F, C)`` int video frame per view, -1 where none.
        cams: camera indices (into C) of the input views.
    """
    F = gt_joints.shape[0]
    if gt_joints.shape[1:] != (2, 21, 3) or hand_seg_px.shape[::2] != (F, 2) or view_ok.shape[0] != F:
        raise ValueError(
            f"choose_frames: shapes gt {gt_joints.shape}, seg {hand_seg_px.shape}, view_ok "
            f"{view_ok.shape} do not agree on (F, 2, 21, 3), (F, C, 2), (F, C)"
        )
    cams = np.asarray(cams, int)
    has = np.isfinite(gt_joints).all(axis=(2, 3))  # (F, 2)
    have_video = (video_frame[:, cams] >= 0).all(1)
    cand = have_video & has.all(1)
    if not cand.any():
        cand = have_video & has.any(1)
    idx = np.flatnonzero(cand)
    if idx.size == 0:
        return []
    vis = np.where(view_ok[:, cams, None], np.nan_to_num(hand_seg_px[:, cams, :], nan=0.0), 0.0)[idx]
    lo, hi = vis.min(axis=(1, 2)), vis.max(axis=(1, 2))
    order = idx[np.lexsort((idx, -hi, lo))]
    gap = max(1, F // (2 * k))
    picked: list[int] = []
    for f in order:
        if all(abs(int(f) - p) >= gap for p in picked):
            picked.append(int(f))
        if len(picked) == k:
            break
    return sorted(picked)


def project_hands(camera, joints: np.ndarray) -> np.ndarray:
    """World joints ``(..., 21, 3)`` [m] -> pixels ``(..., 21, 2)`` in ``camera`` (NaN where the
    joint is NaN or behind the camera)."""
    j = np.asarray(joints, np.float64)
    uv = np.full(j.shape[:-1] + (2,), np.nan)
    ok = np.isfinite(j).all(-1)
    if ok.any():
        uv[ok] = np.asarray(camera.project(j[ok]), np.float64)
    return uv


def crop_box(uv: np.ndarray, width: int, height: int, scale: float = 3.0, min_frac: float = 0.35) -> tuple[float, ...]:
    """Square crop ``(x0, y0, x1, y1)`` [px] around the finite points ``uv (..., 2)``: side
    ``scale`` x their extent, at least ``min_frac`` of the shorter image side, at most the shorter
    side, shifted to stay inside the image; the whole image when no point is finite."""
    pts = np.asarray(uv, float).reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(1)]
    pts = pts[(pts[:, 0] > -width) & (pts[:, 0] < 2 * width) & (pts[:, 1] > -height) & (pts[:, 1] < 2 * height)]
    if pts.size == 0:
        return (-0.5, -0.5, width - 0.5, height - 0.5)
    short = min(width, height)
    c = (pts.min(0) + pts.max(0)) / 2
    side = float(np.clip(scale * (pts.max(0) - pts.min(0)).max(), min_frac * short, short))
    x0 = float(np.clip(c[0] - side / 2, -0.5, width - 0.5 - side))
    y0 = float(np.clip(c[1] - side / 2, -0.5, height - 0.5 - side))
    return (x0, y0, x0 + side, y0 + side)


def _draw_skeleton(ax, uv: np.ndarray, colour: str, dashed: bool = False, lw: float = 1.3) -> None:
    """Bones of one hand ``uv (21, 2)`` (NaN joints skipped) and a dot at the wrist."""
    for j in range(1, uv.shape[0]):
        a, b = uv[j], uv[PARENTS[j]]
        if np.isfinite(a).all() and np.isfinite(b).all():
            ax.plot([a[0], b[0]], [a[1], b[1]], color=colour, lw=lw, ls="--" if dashed else "-", solid_capstyle="round")
    if np.isfinite(uv[0]).all():
        ax.plot([uv[0, 0]], [uv[0, 1]], "o", color=colour, ms=2.5)


def _show(ax, image: np.ndarray | None, camera, box) -> None:
    if image is None:
        image = np.full((camera.height, camera.width, 3), 128, np.uint8)
    ax.imshow(image[..., ::-1], interpolation="nearest")
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[3], box[1])
    ax.set_xticks([])
    ax.set_yticks([])


def _rect(box):
    from matplotlib.patches import Rectangle

    return Rectangle((box[0], box[1]), box[2] - box[0], box[3] - box[1], fill=False, ec="white", lw=0.8, ls=":")


def qualitative_png(
    images: Sequence[Sequence[np.ndarray | None]],
    cameras: Sequence,
    camera_names: Sequence[str],
    estimates: Mapping[str, tuple[np.ndarray, np.ndarray]],
    truth: np.ndarray,
    row_titles: Sequence[str],
    dpi: int = 80,
) -> bytes:
    """The qualitative grid: the input views cropped around the hands with some context (the
    first view marks the zoomed region), then per method and for the truth a close-up of that
    region of the first view with the hands drawn.

    Args:
        images: ``R`` rows of ``n`` BGR uint8 room frames (H, W, 3) of the input views (None: no frame).
        cameras: ``n`` :class:`~reach.geometry.cameras.PinholeCamera` of those views; the estimates
            and the truth are drawn on ``cameras[0]``.
        camera_names: ``n`` names for the column titles.
        estimates: method label -> ``(joints (R, 2, 21, 3) world [m], dashed (R, 2) bool)``, in
            column order; NaN joints are not drawn.
        truth: ``(R, 2, 21, 3)`` world ground truth [m].
        row_titles: ``R`` labels (e.g. the reference frame and time).
    """
    R, n = len(images), len(cameras)
    truth = np.asarray(truth, float)
    if truth.shape != (R, 2, 21, 3) or len(row_titles) != R or any(len(r) != n for r in images):
        raise ValueError(
            f"qualitative_png: expected {R} rows of {n} images, truth ({R}, 2, 21, 3) and {R} titles; "
            f"got truth {truth.shape}, {len(row_titles)} titles"
        )
    titles = [f"Input: {c}" for c in camera_names] + list(estimates) + ["Ground truth"]
    ncol = len(titles)
    fig = _figure(1.55 * ncol, 1.6 * R + 0.35)
    axes = fig.subplots(R, ncol, squeeze=False)
    for r in range(R):
        boxes = [crop_box(project_hands(cam, truth[r]), cam.width, cam.height) for cam in cameras]
        uv_truth = project_hands(cameras[0], truth[r])
        zoom = crop_box(uv_truth, cameras[0].width, cameras[0].height, scale=1.5, min_frac=0.12)
        for c in range(n):
            _show(axes[r, c], images[r][c], cameras[c], boxes[c])
        if n and all(np.isfinite(zoom)):
            axes[r, 0].add_patch(_rect(zoom))
        for k, (_label, (joints, dashed)) in enumerate(estimates.items()):
            ax = axes[r, n + k]
            _show(ax, images[r][0], cameras[0], zoom)
            uv = project_hands(cameras[0], np.asarray(joints, float)[r])
            for h in range(2):
                _draw_skeleton(ax, uv[h], HAND_COLOURS[h], dashed=bool(np.asarray(dashed)[r, h]))
        ax = axes[r, ncol - 1]
        _show(ax, images[r][0], cameras[0], zoom)
        for h in range(2):
            _draw_skeleton(ax, uv_truth[h], HAND_COLOURS[h])
        axes[r, 0].set_ylabel(row_titles[r], fontsize=7)
    for c, t in enumerate(titles):
        axes[0, c].set_title(t, fontsize=7, weight="bold")
    fig.subplots_adjust(left=0.03, right=0.995, top=1 - 0.3 / (1.6 * R + 0.35), bottom=0.01, wspace=0.04, hspace=0.06)
    return _png(fig, dpi, palette=True)


# ------------------------------------------------------------------------------------------------
# trajectory across an occlusion


def occluded_mask(view_ok: np.ndarray, hand_seg_px: np.ndarray, cams: Sequence[int], min_px: float = 1.0) -> np.ndarray:
    """``(F, 2)`` bool: in none of the views ``cams`` is the hand visible, i.e. every view either
    has no person or less than ``min_px`` px² of that hand in the segmentation.
    ``view_ok (F, C)`` bool, ``hand_seg_px (F, C, 2)``."""
    cams = np.asarray(cams, int)
    vis = np.where(view_ok[:, cams, None], np.nan_to_num(hand_seg_px[:, cams, :], nan=0.0), 0.0)
    return ~(vis >= min_px).any(axis=1)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[(start, stop)]`` (stop exclusive) of True in a 1-D bool array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def pick_occlusion(occluded: np.ndarray, valid: np.ndarray) -> tuple[int, int, int] | None:
    """``(hand, start, stop)`` of the longest occluded run (within the frames with a true wrist,
    ``valid (F, 2)``) that leaves some valid frame visible, i.e. an occlusion with a before or
    after; ties go to the earlier hand, then the earlier start. None when no hand has both
    occluded and visible valid frames."""
    best = None
    for h in range(2):
        occ = occluded[:, h] & valid[:, h]
        if not occ.any() or not (valid[:, h] & ~occluded[:, h]).any():
            continue
        for s, e in runs(occ):
            if best is None or e - s > best[2] - best[1]:
                best = (h, s, e)
    return best


def trajectory_png(
    time: np.ndarray,
    tracks: Mapping[str, np.ndarray],
    truth: np.ndarray,
    occluded: np.ndarray,
    title: str,
    dpi: int = 90,
) -> bytes:
    """x, y, z [m] of one wrist vs time [s]: ``tracks`` label -> ``(F, 3)`` (NaN gaps allowed),
    ``truth (F, 3)`` in black, frames where ``occluded (F,)`` shaded grey."""
    t = np.asarray(time, float)
    F = t.shape[0]
    if np.asarray(truth).shape != (F, 3) or np.asarray(occluded).shape != (F,):
        raise ValueError(
            f"trajectory_png: expected truth ({F}, 3) and occluded ({F},), got "
            f"{np.asarray(truth).shape}, {np.asarray(occluded).shape}"
        )
    dt = float(np.median(np.diff(t))) if F > 1 else 1.0
    fig = _figure(6.4, 4.6)
    axes = fig.subplots(3, 1, sharex=True)
    spans = runs(occluded)
    for a, ax in enumerate(axes):
        for i, (s, e) in enumerate(spans):
            ax.axvspan(
                t[s] - dt / 2,
                t[e - 1] + dt / 2,
                color="0.85",
                lw=0,
                label="not visible in any input view" if a == 0 and i == 0 else None,
            )
        ax.plot(t, np.asarray(truth)[:, a], label="ground truth" if a == 0 else None, **TRUTH_STYLE)
        for k, (label, xyz) in enumerate(tracks.items()):
            ax.plot(
                t,
                np.asarray(xyz, float)[:, a],
                color=_METHOD_COLOURS[k % len(_METHOD_COLOURS)],
                lw=1.1,
                label=label if a == 0 else None,
            )
        ax.set_ylabel(f"{'xyz'[a]} (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("time (s)", fontsize=8)
    axes[0].set_title(title, fontsize=9)
    fig.legend(fontsize=7, loc="lower center", ncol=4, frameon=False)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.93, bottom=0.17, hspace=0.12)
    return _png(fig, dpi)


# ------------------------------------------------------------------------------------------------
# training curves

_VAL_PREFERRED = ("val_loss", "val_pa_mpjpe_mm", "val_joint_angle_deg")


def curves_png(
    groups: Mapping[str, Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]]],
    max_val_panels: int = 3,
    dpi: int = 80,
) -> bytes:
    """Training curves, one row per group of runs (e.g. REACH-Net, baselines, ablations): columns
    ``loss_total`` vs step, then up to ``max_val_panels`` ``val_*`` curves (``val_loss``,
    ``val_pa_mpjpe_mm``, ``val_joint_angle_deg`` first), one line per run. ``groups``: group
    name -> run name -> curve name -> ``(steps (n,), values (n,))``. Loss panels use a log scale
    when their positive values span more than a factor 20."""
    groups = {g: runs_ for g, runs_ in groups.items() if runs_}
    names = {k for runs_ in groups.values() for curves in runs_.values() for k in curves}
    val = [k for k in _VAL_PREFERRED if k in names] + sorted(
        k for k in names if k.startswith("val_") and k not in _VAL_PREFERRED
    )
    panels = (["loss_total"] if "loss_total" in names else []) + val[:max_val_panels]
    if not panels:
        return placeholder_png("Training curves", "no loss_total or val_* curves in the runs found")
    colours = [f"C{i}" for i in range(10)]
    fig = _figure(3.0 * len(panels) + 1.6, 2.3 * len(groups) + 0.2)
    axes = fig.subplots(len(groups), len(panels), squeeze=False)
    for row, (group, runs_) in zip(axes, groups.items()):
        for ax, key in zip(row, panels):
            lo, hi = np.inf, -np.inf
            for k, (run, curves) in enumerate(runs_.items()):
                if key not in curves:
                    continue
                steps, values = (np.asarray(v, float) for v in curves[key])
                lo, hi = min(lo, float(np.nanmin(values))), max(hi, float(np.nanmax(values)))
                ax.plot(
                    steps,
                    values,
                    color=colours[k % 10],
                    lw=1.0,
                    ls="-" if k < 10 else "--",
                    marker="o" if len(steps) < 8 else None,
                    ms=3,
                    label=run,
                )
            if "loss" in key and lo > 0 and hi / lo > 20:
                ax.set_yscale("log")
            ax.set_title(f"{group}: {key}", fontsize=8)
            ax.tick_params(which="both", labelsize=7)
            ax.grid(alpha=0.3)
        row[-1].legend(fontsize=6.5, frameon=False, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    for ax in axes[-1]:
        ax.set_xlabel("step", fontsize=8)
    fig.tight_layout()
    return _png(fig, dpi)
