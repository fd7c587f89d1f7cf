"""What the twin contains, measured from its ground truth: ``reports/twin_stats.json``, the
contact sheet ``reports/figures/twin.png`` (one frame of every camera, ground-truth hands drawn)
and ``reports/figures/twin_hands.png`` (room-view hands at each distance, at full resolution).
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np

from reach.body.hand import mirror_points, mirror_pose
from reach.body.joints import BONES
from reach.geometry.rotations import axis_angle_to_matrix
from reach.io.atomic import atomic_path
from reach.io.capture import load_capture, read_json
from reach.io.shards import read_arrays
from reach.io.video import read_frames
from reach.metrics import pa_mpjpe
from reach.synth.truth import interp_at

DISTANCE_BINS = (("near_lt4m", 0.0, 4.0), ("medium_4to8m", 4.0, 8.0), ("distant_gt8m", 8.0, np.inf))
#: The paper's hand sizes in its 2704x2028 room views (about 40 px at 4 m, 20 px at 8 m), read
#: off the twin's hands at those distances (+-0.5 m, +-1 m): name -> (from, to) m.
PAPER_DISTANCES = (("at_4m", 3.5, 4.5), ("at_8m", 7.0, 9.0))
OCCLUDED_BELOW = 0.5  # a hand is occluded when less than this share of its unoccluded pixels shows
SIDES = ("left", "right")
#: BGR colours of the paper's figures: left hand red, right hand blue.
HAND_BGR = {"left": (40, 40, 230), "right": (230, 120, 30)}


def twin_stats(take_dirs: list[Path], truth_root: Path, splits: dict[str, str]) -> dict:
    """Flat statistics over all takes.

    Keys: counts (takes, subjects, rooms, room/chest frames); the hand's size in room views (the
    largest extent of its projected joints, px): median and 10th/90th percentile per distance
    bin (:data:`DISTANCE_BINS`), the median at the paper's distances (``hand_px_at_4m_p50``,
    ``hand_px_at_8m_p50``: :data:`PAPER_DISTANCES`), and each bin's share of the test
    subjects' in-view room hand-frames (``test_share_<bin>``; ``splits``: subject_id -> split);
    per room camera slot and hand, the share of in-view frames where the hand is occluded.
    """
    takes, subjects, rooms = set(), set(), set()
    room_frames = chest_frames = 0
    spans: list[np.ndarray] = []
    dists: list[np.ndarray] = []
    is_test: list[np.ndarray] = []
    occl: dict[str, list[bool]] = {}
    for take_dir in take_dirs:
        cap = load_capture(take_dir, check_videos=False)
        takes.add(cap.take.take_id)
        subjects.add(cap.subject.subject_id)
        rooms.add(cap.take.room_id)
        fr = read_arrays(truth_root / cap.take.take_id / "frames")
        cams = fr["camera"].astype(str)
        is_chest = np.char.startswith(cams, "chest_")
        chest_frames += int(is_chest.sum())
        room_frames += int((~is_chest).sum())
        slot = {c: i for i, c in enumerate(cap.room_camera_ids)}
        for side in SIDES:
            full, vis = fr[f"{side}_full_px"], fr[f"{side}_visible_px"]
            span, dist = fr[f"{side}_span_px"], fr[f"{side}_distance_m"]
            sel = ~is_chest & (full > 0) & np.isfinite(span)
            spans.append(span[sel])
            dists.append(dist[sel])
            is_test.append(np.full(int(sel.sum()), splits.get(cap.subject.subject_id) == "test"))
            for cam in cap.room_camera_ids:
                sel = (cams == cam) & (full > 0)
                occl.setdefault(f"occluded_{side}_cam{slot[cam]}", []).extend(
                    (vis[sel] < OCCLUDED_BELOW * full[sel]).tolist()
                )
    span, dist, test = np.concatenate(spans), np.concatenate(dists), np.concatenate(is_test)
    out: dict[str, float] = {
        "takes": len(takes),
        "subjects": len(subjects),
        "rooms": len(rooms),
        "room_frames": room_frames,
        "chest_frames": chest_frames,
    }
    for name, lo, hi in DISTANCE_BINS:
        v = span[(dist >= lo) & (dist < hi)]
        out[f"hand_px_{name}_count"] = int(v.size)
        for q in (10, 50, 90):
            out[f"hand_px_{name}_p{q}"] = float(np.percentile(v, q)) if v.size else -1.0
        in_bin = (dist[test] >= lo) & (dist[test] < hi)
        out[f"test_share_{name}"] = float(in_bin.mean()) if in_bin.size else -1.0
    for name, lo, hi in PAPER_DISTANCES:
        v = span[(dist >= lo) & (dist < hi)]
        out[f"hand_px_{name}_count"] = int(v.size)
        out[f"hand_px_{name}_p50"] = float(np.median(v)) if v.size else -1.0
    for key, flags in sorted(occl.items()):
        out[key] = float(np.mean(flags)) if flags else -1.0
    return out


def motion_stats(take_dirs: list[Path], truth_root: Path, splits: dict[str, str]) -> dict:
    """How much the hands move, over every hand-frame of the truth's motion grid (both hands,
    the left mirrored onto the right):

    - ``grasp_top_share``: the commonest grasp or gesture label's share of hand-frames (the
      label itself is logged: the metrics file holds numbers only); ``grasp_labels``: how many
      labels occur;
    - ``hand_theta_spread_deg``: per MANO joint, the RMS distance of its axis-angle from its mean
      over all hand-frames, averaged over the 15 joints (deg);
    - ``mean_pose_pa_mpjpe_test_mm``: PA-MPJPE (mm) on the test subjects' hand-frames of the
      training subjects' mean hand (the 21 joints in the canonical hand frame, wrist at 0): the
      error of the trivial predictor that a learned model must beat.

    ``splits``: subject_id -> 'train' | 'val' | 'test'.
    """
    labels, poses = [], []
    local = {"train": [], "test": []}
    for take_dir in take_dirs:
        cap = load_capture(take_dir, check_videos=False)
        part = splits.get(cap.subject.subject_id)
        cols = [f"{side}_{k}" for side in SIDES for k in ("grasp", "hand_pose", "global_orient", "joints", "transl")]
        h = read_arrays(truth_root / cap.take.take_id / "hands", columns=cols)
        for side in SIDES:
            labels.append(h[f"{side}_grasp"].astype(str))
            pose = h[f"{side}_hand_pose"]  # MANO_LEFT mirrors MANO_RIGHT in x
            poses.append((mirror_pose(pose) if side == "left" else pose).reshape(-1, 15, 3))
            if part in local:
                R = axis_angle_to_matrix(h[f"{side}_global_orient"])
                rel = np.einsum("tji,tkj->tki", R, h[f"{side}_joints"] - h[f"{side}_transl"][:, None])
                local[part].append(mirror_points(rel) if side == "left" else rel)
    lab = np.concatenate(labels)
    names, counts = np.unique(lab, return_counts=True)
    top = int(np.argmax(counts))
    theta = np.concatenate(poses)
    spread = np.sqrt(np.mean(np.sum((theta - theta.mean(0)) ** 2, -1), 0))
    logging.getLogger(__name__).info("commonest hand label: %s", names[top])
    out: dict[str, float] = {
        "grasp_labels": len(names),
        "grasp_top_share": float(counts[top] / lab.size),
        "hand_theta_spread_deg": float(np.rad2deg(spread.mean())),
        "mean_pose_pa_mpjpe_test_mm": -1.0,
    }
    if local["train"] and local["test"]:
        mean = np.concatenate(local["train"]).mean(0)
        test = np.concatenate(local["test"])
        err = pa_mpjpe(np.broadcast_to(mean, test.shape), test)
        out["mean_pose_pa_mpjpe_test_mm"] = float(1000 * np.nanmean(err))
    return out


def _draw_hand(img: np.ndarray, uv: np.ndarray, colour, scale: float) -> None:
    if not np.isfinite(uv).all():
        return
    p = np.round(uv * scale).astype(int)
    for a, b in BONES:
        cv2.line(img, tuple(p[a]), tuple(p[b]), colour, 1, cv2.LINE_AA)
    for q in p:
        cv2.circle(img, tuple(q), 1, colour, -1, cv2.LINE_AA)


def contact_sheet(take_dir: Path, truth_root: Path, out_png: Path, tile_width: int = 480) -> None:
    """One frame (the take's middle) of every camera, ground-truth hands drawn, tiled in a grid."""
    cap = load_capture(take_dir, check_videos=False)
    truth = truth_root / cap.take.take_id
    hands = read_arrays(truth / "hands", columns=["time", "left_joints", "right_joints"])
    fr = read_arrays(truth / "frames", columns=["camera", "frame", "time", "cam_from_world"])
    cams = fr["camera"].astype(str)
    tiles = []
    views = [(c, cap.room_camera(c), cap.room_videos[c]) for c in cap.room_camera_ids]
    views += [(f"chest_{s}", None, cap.chest_videos[s]) for s in ("left", "right")]
    for name, cam, video in views:
        sel = np.flatnonzero(cams == name)
        k = sel[len(sel) // 2]
        frame_idx, t = int(fr["frame"][k]), float(fr["time"][k])
        if cam is None:  # chest: its pose at that frame
            T = fr["cam_from_world"][k]
            cam = cap.chest_camera(name.removeprefix("chest_"), R=T[:3, :3], t=T[:3, 3])
        img = read_frames(video, [frame_idx])[0]
        scale = tile_width / img.shape[1]
        img = cv2.resize(img, (tile_width, int(round(img.shape[0] * scale))), interpolation=cv2.INTER_AREA)
        for side in SIDES:
            joints = interp_at(hands["time"], hands[f"{side}_joints"], t)
            _draw_hand(img, cam.project(joints), HAND_BGR[side], scale)
        cv2.putText(
            img, f"{name}  frame {frame_idx}", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
        )
        tiles.append(img)
    h = max(t.shape[0] for t in tiles)
    tiles = [cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT) for t in tiles]
    cols = 3
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    grid = np.vstack([np.hstack(tiles[i : i + cols]) for i in range(0, len(tiles), cols)])
    _write_png(out_png, grid)


def hand_crops(
    take_dirs: list[Path], truth_root: Path, out_png: Path, *, per_bin: int = 6, crop_px: int = 96, zoom: int = 2
) -> None:
    """Room-view hands by distance, one row per :data:`DISTANCE_BINS` bin: ``per_bin`` hands
    spread over the bin's distances (at the quantiles ``(i + 1/2) / per_bin``; hands at least
    80 % visible, in recorded frames no strobe flash lights: no dropped slot, which repeats the
    image before it), each a ``crop_px``² window of the
    full-resolution frame centred on the hand, enlarged ``zoom``× nearest-neighbour so that its
    pixels show, with its distance and projected size."""
    rows: list[tuple] = []  # (distance, span, take_dir, camera, frame, time, side)
    for take_dir in take_dirs:
        cap = load_capture(take_dir, check_videos=False)
        fr = read_arrays(truth_root / cap.take.take_id / "frames")
        cams = fr["camera"].astype(str)
        clocks = read_json(truth_root / cap.take.take_id / "clocks.json")["cameras"]
        skip = {c: {*v["flash_frames"], *v["dropped"]} for c, v in clocks.items()}
        lit = np.array([int(f) in skip[c] for c, f in zip(cams, fr["frame"])], bool)
        for side in SIDES:
            full, vis = fr[f"{side}_full_px"], fr[f"{side}_visible_px"]
            span, dist = fr[f"{side}_span_px"], fr[f"{side}_distance_m"]
            ok = ~np.char.startswith(cams, "chest_") & ~lit & (full > 0) & (vis >= 0.8 * full) & np.isfinite(span)
            for k in np.flatnonzero(ok):
                rows.append(
                    (float(dist[k]), float(span[k]), take_dir, cams[k], int(fr["frame"][k]), float(fr["time"][k]), side)
                )
    size = crop_px * zoom
    blank = np.zeros((size, size, 3), np.uint8)
    grid = []
    for name, lo, hi in DISTANCE_BINS:
        in_bin = sorted(r for r in rows if lo <= r[0] < hi)
        picks = [in_bin[int((i + 0.5) / per_bin * len(in_bin))] for i in range(per_bin)] if in_bin else []
        tiles = []
        for dist, span, take_dir, camera, frame, t, side in picks:
            cap = load_capture(take_dir, check_videos=False)
            hands = read_arrays(truth_root / cap.take.take_id / "hands", columns=["time", f"{side}_joints"])
            uv = cap.room_camera(camera).project(interp_at(hands["time"], hands[f"{side}_joints"], t))
            img = read_frames(cap.room_videos[camera], [frame])[0]
            half = crop_px // 2  # the window stays within the padded frame when the centre is off it
            cx, cy = np.clip(
                np.round(uv.mean(0)).astype(int), -half, [img.shape[1] - 1 + half, img.shape[0] - 1 + half]
            )
            pad = cv2.copyMakeBorder(img, crop_px, crop_px, crop_px, crop_px, cv2.BORDER_CONSTANT)
            crop = pad[cy + crop_px // 2 : cy + crop_px // 2 + crop_px, cx + crop_px // 2 : cx + crop_px // 2 + crop_px]
            tile = cv2.resize(crop, (size, size), interpolation=cv2.INTER_NEAREST)
            for text, y in ((f"{dist:.1f} m", 14), (f"{span:.0f} px", size - 6)):
                cv2.putText(tile, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
        tiles += [blank] * (per_bin - len(tiles))
        label = np.zeros((size, 120, 3), np.uint8)
        cv2.putText(label, name, (4, size // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
        grid.append(np.hstack([label, *tiles]))
    _write_png(out_png, np.vstack(grid))


def _write_png(out_png: Path, image: np.ndarray) -> None:
    """``image`` (uint8 BGR) to ``out_png``, atomically; ``OSError`` naming the file if OpenCV cannot."""
    out_png.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_png) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"{out_png}: could not write PNG")
