"""How good the automatic annotation is, against the twin's truth
(paper, "Accuracy of Hand Pose Annotation"). The only annotation stage that reads
``pipeline/truth``.

Reported (flat keys, mm / degrees / ms):

* ``sync_error_ms_{median,max}``: over the cameras synchronised to each take's reference, each
  camera's worst frame-time error; ``sync_cameras_failed``: cameras the sync could not place;
* ``chest_ate_mm`` and ``chest_rot_deg`` (median over frames; mean over cameras) over the chest
  frames the annotation uses — posed within ``max_marker_gap_s`` of a marker-posed frame —
  and ``chest_ate_mm_all`` / ``chest_rot_deg_all`` over every posed frame;
  ``chest_cameras_not_posed``: chest videos without any pose (no markers seen);
  ``chest_posed_frame_share`` / ``chest_used_frame_share``: the share of chest video frames with a
  pose / with one the annotation uses (per take and side in ``chest_posed_share_by_take``, which
  the table lists and the flat metrics file leaves out);
* ``wrist_error_mm_{consensus,paper}``: triangulated COCO wrists vs the truth's body wrists
  (medians), ``wrist_error_mm_p90`` the consensus wrists' 90th percentile, and
  ``wrist_wrong_side_share`` the share of triangulated wrists nearer the other side's true wrist;
  ``hand_keypoint_error_mm``: the hand keypoint vs the truth's MANO wrist;
* ``annotation_mpjpe_mm`` / ``annotation_pa_mpjpe_mm`` / ``annotation_joint_angle_deg`` over all
  annotated frames; ``annotation_velocity_deg_per_frame`` and ``truth_velocity_deg_per_frame``
  (mean inter-frame change of the 15 finger joints' local rotations);
* ``coverage_{left,right}``: share of reference frames annotated;
* ``mean_pose_{pa_mpjpe_mm,joint_angle_deg}``: the trivial reference on the same annotated frames,
  the training takes' mean annotated θ on each subject's hand;
* the same annotation, reference, manual and coverage figures over the held-out subjects only
  (validation and test; suffix ``_heldout``, :data:`HELD_OUT_KEYS`): the perception models that
  make the annotation were trained on the training subjects' truth;
* ``manual_*``: the paper's protocol — 100 random annotated frames; 2D hand keypoints in every
  clear room view (the truth's projections + noise standing in for manual clicks), triangulated
  by DLT, compared with the annotation (MPJPE, PA-MPJPE). The clicks' noise is ``click_noise_px``
  at an image ``click_reference_width_px`` wide (default: the paper's 2704 px cameras), scaled
  to each camera's width: a person clicking a knuckle errs by a share of the hand's size, and
  the twin's 640 px views show the hands ~4x smaller than the paper's, so 2 px there are ~0.5 px
  here. Unscaled, the protocol reported 35.8 mm PA-MPJPE for labels 2.9 mm from the truth.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reach import metrics as M
from reach.annotate.chest_pose import trajectory_errors
from reach.artifacts.annotations import read_hand_labels
from reach.artifacts.chest_pose import read_chest_poses
from reach.artifacts.sync import frame_times_ref, read_time_model
from reach.artifacts.triangulation import read_joints
from reach.artifacts.truth import read_truth_clocks, read_truth_frames, read_truth_hands
from reach.body.coco import WRIST
from reach.body.hand_model import HandModel
from reach.geometry.rotations import axis_angle_to_matrix
from reach.geometry.triangulate import triangulate_rays_dlt
from reach.io.atomic import atomic_file, write_json_atomic
from reach.io.capture import load_capture
from reach.synth.truth import interp_at, reference_to_true_time

SIDES = ("left", "right")


def sync_errors_ms(time_model: Mapping, clocks_truth: Mapping) -> dict[str, float]:
    """Per camera synchronised to the reference (the reference itself is left out: its error is
    0 by construction), the worst error (ms) over all its frames of the predicted minus the true
    reference-clock time.

    The truth (``truth/<take>/clocks.json``) gives each camera's true clock
    ``t = a · k / fps + b``; true times map onto the reference camera's clock by
    ``t_ref = (t - b_ref) / a_ref``. Failed cameras get NaN. Only for evaluation.
    """
    truth = clocks_truth["cameras"]
    ref = truth[time_model["reference"]]
    a_ref, b_ref = 1.0 + ref["drift_ppm"] * 1e-6, ref["start_s"]
    out = {}
    for cam, entry in time_model["cameras"].items():
        if cam == time_model["reference"]:
            continue
        if entry["status"] != "ok":
            out[cam] = float("nan")
            continue
        c = truth[cam]
        k = np.arange(c["n_frames"])
        t_true = (c["start_s"] + k * (1.0 + c["drift_ppm"] * 1e-6) / c["fps"] - b_ref) / a_ref
        err = frame_times_ref(time_model, cam, k) - t_true
        out[cam] = float(1e3 * np.abs(err).max())
    return out


def angular_velocity_deg(pose: np.ndarray) -> np.ndarray:
    """Mean over the 15 finger joints of the angle between consecutive frames' local rotations,
    ``pose (T, 45)`` axis-angle → ``(T-1,)`` degrees per frame."""
    R = axis_angle_to_matrix(pose.reshape(len(pose), 15, 3))
    rel = np.einsum("tjba,tjbc->tjac", R[:-1], R[1:])
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    return np.degrees(np.arccos(cos)).mean(-1)


def _take_rows(
    cap_dir: Path,
    truth: Path,
    sync: Path,
    chest: Path,
    tri: Path,
    ann: Path,
    rng,
    n_manual: int,
    click_noise_px: float,
    click_reference_width_px: int,
    clear_px: int,
    max_marker_gap_s: float,
) -> dict:
    cap = load_capture(cap_dir)
    take = cap.take.take_id
    model = read_time_model(sync, take)
    clocks = read_truth_clocks(truth, take)
    errors = sync_errors_ms(model, clocks)
    out: dict = {
        "sync_ms": [v for v in errors.values() if np.isfinite(v)],
        "sync_failed": [sum(1 for v in errors.values() if not np.isfinite(v))],
        "subject": cap.subject.subject_id,
        "hand_size": (cap.subject.hand_length_m, cap.subject.hand_width_m),
        "take": take,
        "reference": {},
    }
    # chest trajectories
    tf = read_truth_frames(truth, take)
    poses = read_chest_poses(chest, take)
    out["ate_mm"], out["rot_deg"], out["ate_mm_all"], out["rot_deg_all"] = [], [], [], []
    for side in SIDES:
        sel_t = tf["camera"] == f"chest_{side}"
        truth_T = dict(zip(tf["frame"][sel_t].tolist(), tf["cam_from_world"][sel_t]))
        sel = poses["camera"] == side
        frames = poses["frame"][sel]
        est = poses["cam_from_world"][sel]
        ok = np.isfinite(est).all((1, 2)) & np.array([int(f) in truth_T for f in frames])
        posed = np.isfinite(est).all((1, 2))
        used = posed & (poses["marker_gap_s"][sel] <= max_marker_gap_s)
        out.setdefault("not_posed", []).append(float(not posed.any()))
        out.setdefault("posed_share", {})[side] = float(posed.mean()) if len(posed) else 0.0
        out.setdefault("used_share", {})[side] = float(used.mean()) if len(used) else 0.0
        for keep, suffix in ((ok & used, ""), (ok, "_all")):
            if keep.any():
                e = trajectory_errors(est[keep], np.stack([truth_T[int(f)] for f in frames[keep]]))
                out[f"ate_mm{suffix}"].append(e["ate_mm"])
                out[f"rot_deg{suffix}"].append(e["rot_deg_median"])
    # triangulation and annotation at the reference times
    hands = read_truth_hands(truth, take)
    J = read_joints(tri, take)
    A = read_hand_labels(ann, take)
    t_true = reference_to_true_time(clocks, model["reference"], J["time_ref"])
    body = interp_at(hands["time"], hands["body_joints"], t_true)
    for m in ("consensus", "paper"):
        err = [np.linalg.norm(J[f"joints_{m}"][:, WRIST[s]] - body[:, WRIST[s]], axis=-1) for s in SIDES]
        out[f"wrist_mm_{m}"] = list(1000 * np.concatenate(err))
    # a triangulated wrist nearer the other side's true wrist: the views' left and right mixed up
    near, other = (
        np.concatenate([np.linalg.norm(J["joints"][:, WRIST[s]] - body[:, WRIST[o]], axis=-1) for s, o in pairs])
        for pairs in ((("left", "left"), ("right", "right")), (("left", "right"), ("right", "left")))
    )
    out["wrist_wrong_side"] = list((other < near)[np.isfinite(near)].astype(float))
    out["hand_kp_mm"], out["mpjpe"], out["pa"], out["angle"], out["vel_ann"], out["vel_truth"] = [], [], [], [], [], []
    out["coverage"] = {}
    manual_pool = []
    for s in SIDES:
        gt_j = interp_at(hands["time"], hands[f"{s}_joints"], t_true)
        gt_pose = interp_at(hands["time"], hands[f"{s}_hand_pose"], t_true)
        out["hand_kp_mm"] += list(1000 * np.linalg.norm(A[f"{s}_hand_keypoint"] - gt_j[:, 0], axis=-1))
        valid = A[f"{s}_valid"]
        out["coverage"][s] = float(valid.mean())
        if valid.any():
            out["mpjpe"] += list(1000 * M.mpjpe(A[f"{s}_joints"][valid], gt_j[valid]))
            out["pa"] += list(1000 * M.pa_mpjpe(A[f"{s}_joints"][valid], gt_j[valid]))
            out["angle"] += list(M.joint_angle_error(A[f"{s}_hand_pose"][valid], gt_pose[valid]))
        # what the training labels' mean pose needs on the same frames (see _mean_pose_errors)
        out["reference"][s] = {
            "pose": A[f"{s}_hand_pose"][valid],
            "betas": A[f"{s}_betas"][valid],
            "truth_joints": gt_j[valid],
            "truth_pose": gt_pose[valid],
        }
        run = valid[1:] & valid[:-1]
        if run.any():
            out["vel_ann"] += list(angular_velocity_deg(A[f"{s}_hand_pose"])[run])
            out["vel_truth"] += list(angular_velocity_deg(gt_pose)[run])
        manual_pool += [(s, k) for k in np.flatnonzero(valid)]
    # the paper's manual protocol
    out["manual_mpjpe"], out["manual_pa"] = [], []
    if manual_pool:
        pick = rng.choice(len(manual_pool), min(n_manual, len(manual_pool)), replace=False)
        cams = {c: cap.room_camera(c) for c in cap.room_camera_ids}
        for i in pick:
            s, k = manual_pool[i]
            gt = interp_at(hands["time"], hands[f"{s}_joints"], t_true[k : k + 1])[0]
            origins, dirs = [], []
            for cam_id, cam in cams.items():
                f = _nearest_truth_frame(tf, cam_id, t_true[k])
                if f is None or tf[f"{s}_visible_px"][f] < clear_px:
                    continue
                uv = simulated_clicks(cam, gt, rng, click_noise_px, click_reference_width_px)
                o, d = cam.pixel_rays_world(uv)
                origins.append(np.broadcast_to(o, d.shape))
                dirs.append(d)
            if len(dirs) < 2:
                continue
            X = np.asarray(triangulate_rays_dlt(np.stack(origins, 1), np.stack(dirs, 1)))
            out["manual_mpjpe"].append(1000 * float(M.mpjpe(A[f"{s}_joints"][k], X)))
            out["manual_pa"].append(1000 * float(M.pa_mpjpe(A[f"{s}_joints"][k], X)))
    return out


def simulated_clicks(
    camera, joints: np.ndarray, rng: np.random.Generator, noise_px: float, reference_width_px: int
) -> np.ndarray:
    """A person's clicks on ``joints (J, 3)`` (m, world) in one view: their projections ``(J, 2)``
    px plus Gaussian noise of ``noise_px`` at an image ``reference_width_px`` wide, scaled to
    ``camera.width`` (the same share of the hand at any resolution)."""
    sigma = noise_px * camera.width / reference_width_px
    return camera.project(joints) + rng.normal(0, sigma, (len(joints), 2))


def _nearest_truth_frame(tf: dict, camera: str, t: float) -> int | None:
    sel = np.flatnonzero(tf["camera"] == camera)
    if not len(sel):
        return None
    i = sel[np.argmin(np.abs(tf["time"][sel] - t))]
    return int(i)


HELD_OUT_KEYS = (
    "annotation_mpjpe_mm",
    "annotation_pa_mpjpe_mm",
    "annotation_joint_angle_deg",
    "mean_pose_pa_mpjpe_mm",
    "mean_pose_joint_angle_deg",
    "manual_frames",
    "manual_mpjpe_mm",
    "manual_pa_mpjpe_mm",
    "coverage_left",
    "coverage_right",
)
"""The metrics also reported over the held-out subjects only, with the suffix ``_heldout``."""


def _mean_pose_reference(per: list[dict], training: list[bool]) -> dict[str, np.ndarray]:
    """Per side, the mean of the training takes' annotated θ ``(45,)``: the labels' mean pose, the
    trivial predictor the annotation must beat (as REACH-Net's evaluation uses it)."""
    out = {}
    for s in SIDES:
        poses = [p["reference"][s]["pose"] for p, t in zip(per, training) if t and s in p["reference"]]
        if poses:
            out[s] = np.concatenate(poses).mean(0)
    return out


def _mean_pose_errors(
    p: dict, mean_pose: dict[str, np.ndarray], hand_model: HandModel
) -> tuple[list[float], list[float]]:
    """PA-MPJPE (mm) and joint-angle error (deg) of the labels' mean pose on one take's annotated
    frames: the mean θ on the subject's hand with the annotation's β, posed with the annotation's
    ``hand_model`` (PA-MPJPE removes the global rotation, translation and scale, so only θ and β matter)."""
    import torch

    pa, angle = [], []
    layers = hand_model.layers(p["hand_size"], dtype=torch.float64)
    for s, ref in p["reference"].items():
        if s not in mean_pose or not len(ref["pose"]):
            continue
        n = len(ref["pose"])
        layer = layers[s]
        theta = np.broadcast_to(mean_pose[s], (n, 45))
        with torch.no_grad():
            joints = layer(
                torch.zeros(n, 3, dtype=torch.float64),
                torch.as_tensor(theta.copy()),
                torch.as_tensor(ref["betas"], dtype=torch.float64),
                torch.zeros(n, 3, dtype=torch.float64),
            ).joints.numpy()
        pa += list(1000 * M.pa_mpjpe(joints, ref["truth_joints"]))
        angle += list(M.joint_angle_error(theta, ref["truth_pose"]))
    return pa, angle


def _summary(per: list[dict]) -> dict:
    """The flat metrics dict over the takes' rows ``per`` (module docstring; ``ref_pa`` and
    ``ref_angle`` of each row from :func:`_mean_pose_errors`)."""
    cat = lambda k: np.asarray([v for p in per for v in p[k]], float)  # noqa: E731
    med = lambda k: float(np.nanmedian(cat(k))) if len(cat(k)) else float("nan")  # noqa: E731
    mean = lambda k: float(np.nanmean(cat(k))) if len(cat(k)) else float("nan")  # noqa: E731
    res = {
        "sync_error_ms_median": med("sync_ms"),
        "sync_error_ms_max": float(np.max(cat("sync_ms"))) if len(cat("sync_ms")) else float("nan"),
        "sync_cameras_failed": int(cat("sync_failed").sum()),
        "chest_ate_mm": mean("ate_mm"),
        "chest_rot_deg": mean("rot_deg"),
        "chest_ate_mm_all": mean("ate_mm_all"),
        "chest_rot_deg_all": mean("rot_deg_all"),
        "chest_used_frame_share": float(np.mean([v for p in per for v in p["used_share"].values()]))
        if per
        else float("nan"),
        "chest_cameras_not_posed": int(cat("not_posed").sum()),
        "wrist_error_mm_consensus": med("wrist_mm_consensus"),
        "wrist_error_mm_paper": med("wrist_mm_paper"),
        "wrist_error_mm_p90": float(np.nanpercentile(cat("wrist_mm_consensus"), 90))
        if np.isfinite(cat("wrist_mm_consensus")).any()
        else float("nan"),
        "wrist_wrong_side_share": mean("wrist_wrong_side"),
        "hand_keypoint_error_mm": med("hand_kp_mm"),
        "annotation_mpjpe_mm": mean("mpjpe"),
        "annotation_pa_mpjpe_mm": mean("pa"),
        "annotation_joint_angle_deg": mean("angle"),
        "mean_pose_pa_mpjpe_mm": mean("ref_pa"),
        "mean_pose_joint_angle_deg": mean("ref_angle"),
        "annotation_velocity_deg_per_frame": mean("vel_ann"),
        "truth_velocity_deg_per_frame": mean("vel_truth"),
        "manual_frames": int(len(cat("manual_mpjpe"))),
        "manual_mpjpe_mm": mean("manual_mpjpe"),
        "manual_pa_mpjpe_mm": mean("manual_pa"),
    }
    for s in SIDES:
        res[f"coverage_{s}"] = float(np.mean([p["coverage"][s] for p in per])) if per else float("nan")
    shares = [v for p in per for v in p["posed_share"].values()]
    res["chest_posed_frame_share"] = float(np.mean(shares)) if shares else float("nan")
    res["chest_posed_share_by_take"] = {
        p["take"]: {s: (p["posed_share"][s], p["used_share"][s]) for s in p["posed_share"]} for p in per
    }
    return res


def annotation_accuracy(
    captures: list[Path],
    truth: Path,
    sync: Path,
    chest: Path,
    tri: Path,
    ann: Path,
    *,
    training_subjects: set[str],
    seed: int = 0,
    n_manual: int = 100,
    click_noise_px: float = 2.0,
    click_reference_width_px: int = 2704,
    clear_px: int = 30,
    max_marker_gap_s: float = 0.5,
    hand_model: HandModel = HandModel(),
) -> dict:
    """The flat metrics dict over all ``captures`` (module docstring), plus :data:`HELD_OUT_KEYS`
    over the takes of subjects outside ``training_subjects`` (suffix ``_heldout``; NaN when every
    take is a training subject's).

    The held-out subjects are those REACH-Net never trains on; their figures are what a new
    capture gets. ``mean_pose_*`` is the trivial reference on the same annotated frames: the
    training takes' mean annotated θ (:func:`_mean_pose_reference`), posed with ``hand_model``,
    the model of the annotation's θ/β (:func:`reach.body.hand_model.labels_hand_model`; default
    the built-in hand of the ``reach`` regressor)."""
    rng = np.random.default_rng([seed, 31])
    per = [
        _take_rows(
            c,
            truth,
            sync,
            chest,
            tri,
            ann,
            rng,
            max(1, n_manual // len(captures)),
            click_noise_px,
            click_reference_width_px,
            clear_px,
            max_marker_gap_s,
        )
        for c in captures
    ]
    training = [p["subject"] in training_subjects for p in per]
    mean_pose = _mean_pose_reference(per, training)
    for p in per:
        p["ref_pa"], p["ref_angle"] = _mean_pose_errors(p, mean_pose, hand_model)
    res = _summary(per)
    held_out = _summary([p for p, t in zip(per, training) if not t])
    res.update({f"{k}_heldout": held_out[k] for k in HELD_OUT_KEYS})
    return res


TABLE_ROWS = [
    (
        "Sync error, each camera's worst frame (ms, median / max over non-reference cameras)",
        "sync_error_ms_median",
        "sync_error_ms_max",
    ),
    ("Cameras the sync could not place", "sync_cameras_failed", None),
    ("Chest camera ATE, frames the annotation uses (mm)", "chest_ate_mm", None),
    ("Chest camera rotation error, frames the annotation uses (deg)", "chest_rot_deg", None),
    ("Chest camera ATE / rotation error, every posed frame (mm / deg)", "chest_ate_mm_all", "chest_rot_deg_all"),
    ("Chest cameras not posed (no markers seen)", "chest_cameras_not_posed", None),
    (
        "Chest camera frames posed / used by the annotation (share, all videos)",
        "chest_posed_frame_share",
        "chest_used_frame_share",
    ),
    ("Wrist triangulation, consensus / paper rule (mm)", "wrist_error_mm_consensus", "wrist_error_mm_paper"),
    (
        "Triangulated wrists: 90th percentile error (mm, consensus) / share on the wrong side",
        "wrist_error_mm_p90",
        "wrist_wrong_side_share",
    ),
    ("Hand keypoint vs MANO wrist (mm)", "hand_keypoint_error_mm", None),
    ("Annotation MPJPE / PA-MPJPE vs truth (mm)", "annotation_mpjpe_mm", "annotation_pa_mpjpe_mm"),
    ("Annotation joint-angle error (deg)", "annotation_joint_angle_deg", None),
    (
        "Training labels' mean pose on the annotated frames, PA-MPJPE (mm) / joint angles (deg)",
        "mean_pose_pa_mpjpe_mm",
        "mean_pose_joint_angle_deg",
    ),
    (
        "Joint-angle velocity, annotation / truth (deg/frame)",
        "annotation_velocity_deg_per_frame",
        "truth_velocity_deg_per_frame",
    ),
    ("Manual protocol MPJPE / PA-MPJPE (mm; paper 30.60 / 11.30)", "manual_mpjpe_mm", "manual_pa_mpjpe_mm"),
    ("Coverage, left / right hand (share of frames)", "coverage_left", "coverage_right"),
    (
        "Held-out subjects: annotation MPJPE / PA-MPJPE vs truth (mm)",
        "annotation_mpjpe_mm_heldout",
        "annotation_pa_mpjpe_mm_heldout",
    ),
    ("Held-out subjects: annotation joint-angle error (deg)", "annotation_joint_angle_deg_heldout", None),
    (
        "Held-out subjects: training labels' mean pose, PA-MPJPE (mm) / joint angles (deg)",
        "mean_pose_pa_mpjpe_mm_heldout",
        "mean_pose_joint_angle_deg_heldout",
    ),
    (
        "Held-out subjects: manual protocol MPJPE / PA-MPJPE (mm)",
        "manual_mpjpe_mm_heldout",
        "manual_pa_mpjpe_mm_heldout",
    ),
    ("Held-out subjects: coverage, left / right hand", "coverage_left_heldout", "coverage_right_heldout"),
]


def markdown_table(res: dict) -> str:
    """The annotation-accuracy table (Markdown)."""
    fmt = lambda v: "n/a" if v is None or not np.isfinite(v) else str(v) if isinstance(v, int) else f"{v:.2f}"  # noqa: E731
    lines = ["| Quantity | Value |", "|---|---|"]
    for label, a, b in TABLE_ROWS:
        val = fmt(res.get(a)) + ("" if b is None else f" / {fmt(res.get(b))}")
        lines.append(f"| {label} | {val} |")
    by_take = res.get("chest_posed_share_by_take") or {}
    if by_take:
        lines += ["", "Chest camera frames posed / used by the annotation, per take (share of the video's frames):", ""]
        lines += ["| Take | " + " | ".join(SIDES) + " |", "|---|" + "---:|" * len(SIDES)]
        cell = lambda v: "n/a" if v is None else f"{fmt(v[0])} / {fmt(v[1])}"  # noqa: E731
        lines += [f"| {t} | " + " | ".join(cell(v.get(s)) for s in SIDES) + " |" for t, v in sorted(by_take.items())]
    return "\n".join(lines) + "\n"


def write_accuracy(res: dict, metrics: Path, table: Path) -> None:
    """``metrics``: the flat numbers of ``res`` (JSON, NaN as null); ``table``: the Markdown
    table (:func:`markdown_table`), which also lists the per-take chest pose shares."""
    flat = {k: v for k, v in res.items() if not isinstance(v, dict)}
    write_json_atomic(
        metrics, {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in flat.items()}
    )
    with atomic_file(table, "w") as fh:
        fh.write(markdown_table(res))


def trajectory_figure(capture_dir: Path, truth: Path, chest: Path, path: Path) -> None:
    """Top view (x, y) and height over frames of both chest cameras of one take: the truth, the
    estimate, and which frames came from SfM, marker PnP or interpolation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    take = load_capture(capture_dir).take.take_id
    tf = read_truth_frames(truth, take)
    poses = read_chest_poses(chest, take)
    centre = lambda T: -np.einsum("nji,nj->ni", T[:, :3, :3], T[:, :3, 3])  # noqa: E731
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = {"sfm": "tab:blue", "pnp": "tab:orange", "interp": "tab:purple", "none": "tab:gray"}
    for side, marker in (("left", "o"), ("right", "s")):
        sel_t = tf["camera"] == f"chest_{side}"
        ct = centre(tf["cam_from_world"][sel_t])
        axes[0].plot(ct[:, 0], ct[:, 1], "k-", lw=1, label="truth" if side == "left" else None)
        axes[1].plot(tf["frame"][sel_t], ct[:, 2], "k-", lw=1)
        sel = poses["camera"] == side
        T = poses["cam_from_world"][sel]
        ok = np.isfinite(T).all((1, 2))
        c = centre(T[ok])
        src = poses["source"][sel][ok]
        for s, col in colours.items():
            m = src == s
            if m.any():
                axes[0].scatter(c[m, 0], c[m, 1], s=9, c=col, marker=marker, label=f"{side}: {s}")
                axes[1].scatter(poses["frame"][sel][ok][m], c[m, 2], s=9, c=col, marker=marker)
    axes[0].set(xlabel="x (m)", ylabel="y (m)", title=f"{take}: chest camera centres (top view)", aspect="equal")
    axes[1].set(xlabel="frame", ylabel="height z (m)", title="height over the take")
    axes[0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
