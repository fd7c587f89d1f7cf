"""A small ARCTIC data root written from ARCTIC's own documentation, not from REACH's twin writer.

Sources (github.com/zc-alexfan/arctic): ``docs/data/data_doc.md`` ("Data folder" and
"Documentation on file formats": the fields and shapes of ``raw_seqs/*.mano.npy``, ``.smplx.npy``,
``.egocam.dist.npy``, ``.object.npy``, a split's ``data_dict`` entries with ``cam_coord``,
``bbox`` and ``params``), ``docs/data/README.md`` (``images/`` full frames, ``cropped_images/``
"loosely cropped ... around the object center"), ``meta/misc.json`` as ``src/datasets/
arctic_dataset.py`` and ``scripts_data/process_seqs.py`` read it (``world2cam``, ``intris_mat``,
``image_size``, ``ioi_offset``), and the variants ARCTIC's code accepts: ``fitting_err`` as a list
(``src/arctic/preprocess_dataset.py`` takes only its ``len``), ``shape`` as ``(10,)`` (it
``.repeat(num_frames, 1)`` s it), float image sizes (read through ``np.array`` /
``torch.FloatTensor``).

Sequences of subject ``s01`` (``T`` MANO frames, ``ioi_offset`` 2):

* ``box_grab_01``: ``images/`` (views 1–8) and a processed sequence whose masks have
  ``views = 10`` columns (the documentation's count);
* ``box_use_01``: only ``cropped_images/`` (views 1 and 5, 1000 × 1000) and a processed
  sequence with 9 mask columns (what ``src/arctic/processing.py::forward_valid`` writes);
* ``ketchup_grab_01``: ``images/`` only, no processed sequence (the masks' fallback).

Everything written is returned, so tests compute ARCTIC's protocol from the raw arrays.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch

from reach.arctic.reader import SIDES
from reach.body.hand import HandLayer
from reach.geometry.rotations import matrix_to_axis_angle

T = 24
IOI_OFFSET = 2
W, H = 160, 120  # the allocentric full images (ARCTIC's are 2800 x 2000; small here)
EGO_SIZE = [2800.0, 2000.0]
SUBJECT = "s01"
SEQS = ("box_grab_01", "box_use_01", "ketchup_grab_01")
CROPPED_VIEWS = (1, 5)
VIEWS = (1, 5)  # the views the tests give REACH-Net (the default arctic.views)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """world2cam 4 x 4 of a camera at ``eye`` looking at ``target`` (+z forward, +y down, world +z up)."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, -R @ eye
    return M


def _misc(rng: np.random.Generator) -> dict:
    w2c, K = [], []
    for v in range(8):
        az = 2 * np.pi * v / 8
        eye = np.array([0.9 * np.cos(az), 0.9 * np.sin(az), 0.5])
        w2c.append(_look_at(eye, np.array([0.0, 0.0, 0.0])))
        f = rng.uniform(110, 130)
        K.append([[f, 0.0, W / 2 + rng.uniform(-2, 2)], [0.0, f, H / 2 + rng.uniform(-2, 2)], [0.0, 0.0, 1.0]])
    return {
        SUBJECT: {
            "gender": "female",
            "ioi_offset": IOI_OFFSET,
            "world2cam": np.round(np.stack(w2c), 6).astype(np.float32).astype(float).tolist(),
            "intris_mat": K,
            "image_size": [EGO_SIZE] + [[float(W), float(H)]] * 8,  # floats, as numbers in JSON may be
        }
    }


def _mano(rng: np.random.Generator, variant: int) -> dict:
    out = {}
    for side, x in (("right", -0.12), ("left", 0.12)):
        trans = np.array([x, 0.0, 0.0]) + rng.normal(0, 0.01, (T, 3))
        hand = {
            "rot": rng.normal(0, 0.3, (T, 3)).astype(np.float32),
            "pose": rng.normal(0, 0.2, (T, 45)).astype(np.float32),
            "trans": trans.astype(np.float32),
            "shape": rng.normal(0, 0.5, 10).astype(np.float32),
            "fitting_err": rng.uniform(0, 0.01, T).astype(np.float32),
        }
        if side == "left":
            hand["fitting_err"] = hand["fitting_err"].tolist()  # a list: ARCTIC takes only len()
            hand["pose"] = hand["pose"].tolist()  # nested lists: torch.FloatTensor reads them
        if variant == 1:
            hand["shape"] = np.repeat(hand["shape"][None], T, 0)  # "frames x 10", as documented
        if variant == 2 and side == "right":
            del hand["fitting_err"]  # REACH needs none
        out[side] = hand
    return out


def _others(root: Path, seq: str, rng: np.random.Generator) -> None:
    """The raw files REACH does not read, in their documented shapes."""
    base = root / "raw_seqs" / SUBJECT
    np.save(
        base / f"{seq}.smplx.npy",
        {
            "transl": np.zeros((T, 3), np.float32),
            "global_orient": np.zeros((T, 3), np.float32),
            "body_pose": np.zeros((T, 63), np.float32),
            "jaw_pose": np.zeros((T, 3), np.float32),
            "leye_pose": np.zeros((T, 3), np.float32),
            "reye_pose": np.zeros((T, 3), np.float32),
            "left_hand_pose": np.zeros((T, 45), np.float32),
            "right_hand_pose": np.zeros((T, 45), np.float32),
        },
        allow_pickle=True,
    )
    np.save(
        base / f"{seq}.egocam.dist.npy",
        {
            "R_k_cam_np": np.repeat(np.eye(3, dtype=np.float32)[None], T, 0),
            "T_k_cam_np": np.zeros((T, 3, 1), np.float32),
            "intrinsics": np.array([[1000, 0, 1400], [0, 1000, 1000], [0, 0, 1]], np.float32),
            "ego_markers.ref": np.zeros((4, 3), np.float32),
            "ego_markers.label": ["m0", "m1", "m2", "m3"],
            "R0": np.eye(3, dtype=np.float32),
            "T0": np.zeros((3, 1), np.float32),
            "dist8": np.zeros(8, np.float32),
        },
        allow_pickle=True,
    )
    np.save(base / f"{seq}.object.npy", rng.normal(0, 0.1, (T, 7)).astype(np.float32))


def _masks(rng: np.random.Generator, n_views: int) -> dict[str, np.ndarray]:
    """0/1 int64 masks (T, n_views) with every case among the protocol's frames: both hands,
    one, none, and an invalid image."""
    m = {k: (rng.uniform(size=(T, n_views)) < 0.7).astype(np.int64) for k in ("left_valid", "right_valid")}
    m["is_valid"] = (rng.uniform(size=(T, n_views)) < 0.85).astype(np.int64)
    f0 = 10 - IOI_OFFSET  # the first protocol frame
    for v in CROPPED_VIEWS:  # frame f0: nothing valid in views 1 and 5; f0 + 1: images invalid
        m["left_valid"][f0, v] = m["right_valid"][f0, v] = 0
        m["is_valid"][f0 + 1, v] = 0
        m["left_valid"][f0 + 2, v], m["right_valid"][f0 + 2, v], m["is_valid"][f0 + 2, v] = 1, 0, 1
    return m


def _bbox(rng: np.random.Generator, misc: dict, mano: dict) -> np.ndarray:
    """(T, 9, 3) boxes (cx, cy, scale) per view: around the projected midpoint of the two wrists'
    translations, side 200 * scale px (the documentation's 'bbox')."""
    s = misc[SUBJECT]
    mid = (np.asarray(mano["right"]["trans"], float) + np.asarray(mano["left"]["trans"], float)) / 2
    box = np.zeros((T, 9, 3), np.float32)
    box[:, 0] = [EGO_SIZE[0] / 2, EGO_SIZE[1] / 2, EGO_SIZE[0] / 200]
    for v in range(1, 9):
        M, K = np.array(s["world2cam"][v - 1]), np.array(s["intris_mat"][v - 1])
        X = mid @ M[:3, :3].T + M[:3, 3]
        uv = (X @ K.T)[:, :2] / X[:, 2:]
        box[:, v, :2] = uv + rng.normal(0, 2, (T, 2))
        box[:, v, 2] = rng.uniform(0.45, 0.6, T)
    return box


def _processed(mano: dict, masks: dict, bbox: np.ndarray) -> dict:
    n_views = 10
    cam = {
        "joints.right": np.zeros((T, n_views, 21, 3), np.float32),
        "joints.left": np.zeros((T, n_views, 21, 3), np.float32),
        "bbox3d": np.zeros((T, n_views, 16, 3), np.float32),
        "kp3d": np.zeros((T, n_views, 32, 3), np.float32),
        "rot_r_cam": np.zeros((T, n_views - 1, 3), np.float32),
        "rot_l_cam": np.zeros((T, n_views - 1, 3), np.float32),
        "obj_rot_cam": np.zeros((T, n_views - 1, 3), np.float32),
        **masks,
    }
    params = {}
    for side, c in (("right", "r"), ("left", "l")):
        for k in ("rot", "pose", "trans"):
            params[f"{k}_{c}"] = np.asarray(mano[side][k], np.float32)
        params[f"shape_{c}"] = np.broadcast_to(np.asarray(mano[side]["shape"], np.float32), (T, 10)).copy()
    return {
        "cam_coord": cam,
        "2d": {"joints.right": np.zeros((T, n_views, 21, 2), np.float32)},
        "bbox": bbox,
        "params": params,
    }


def _jpeg(path: Path, w: int, h: int, rng: np.random.Generator) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    img = np.clip(rng.normal(128, 30, (h // 8 + 1, w // 8 + 1, 3)), 0, 255).astype(np.uint8)
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_LINEAR)
    assert cv2.imwrite(str(path), img, [cv2.IMWRITE_JPEG_QUALITY, 80])


def write_documented_arctic(root: Path, seed: int = 0) -> dict:
    """Write the data root (module docstring); returns ``{"misc": …, seq: {"mano", "processed"
    or None, "images" folder}}`` as written."""
    rng = np.random.default_rng(seed)
    root = Path(root)
    misc = _misc(rng)
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "misc.json").write_text(json.dumps(misc))
    (root / "raw_seqs" / SUBJECT).mkdir(parents=True)
    written: dict = {"misc": misc}
    for i, seq in enumerate(SEQS):
        mano = _mano(rng, i)
        np.save(root / "raw_seqs" / SUBJECT / f"{seq}.mano.npy", mano, allow_pickle=True)
        _others(root, seq, rng)
        processed = None
        if seq != "ketchup_grab_01":
            masks = _masks(rng, 10 if seq == "box_grab_01" else 9)
            processed = _processed(mano, masks, _bbox(rng, misc, mano))
            (root / "processed_seqs" / SUBJECT).mkdir(parents=True, exist_ok=True)
            np.save(root / "processed_seqs" / SUBJECT / f"{seq}.npy", processed, allow_pickle=True)
        folder = "cropped_images" if seq == "box_use_01" else "images"
        views = CROPPED_VIEWS if folder == "cropped_images" else range(1, 9)
        size = (1000, 1000) if folder == "cropped_images" else (W, H)
        for v in views:
            for f in range(T):
                _jpeg(root / folder / SUBJECT / seq / str(v) / f"{f + IOI_OFFSET:05d}.jpg", *size, rng)
        written[seq] = {"mano": mano, "processed": processed, "images": folder}
    return written


# ARCTIC's rules as plain loops, for the tests' independent computations


def naive_protocol_frames(n_frames, offset, trim=10):
    """src/arctic/split.py::glob_fnames + arctic_dataset.py: images range(trim, n - trim), row = image - offset."""
    out = []
    for image in range(trim, n_frames - trim):
        row = image - offset
        if 0 <= row < n_frames:
            out.append(row)
    return out


def naive_bounds_valid(joints, world2cam, K, w, h):
    """src/arctic/processing.py::forward_valid with the box [1, w] x [1, h]: root and >= 3 joints inside."""
    out = np.zeros(joints.shape[:2], bool)
    for t in range(joints.shape[0]):
        for hand in range(2):
            inside = []
            for j in range(21):
                x = world2cam[:3, :3] @ joints[t, hand, j] + world2cam[:3, 3]
                if x[2] <= 0:
                    inside.append(False)
                    continue
                u = (K[0, 0] * x[0] + K[0, 1] * x[1] + K[0, 2] * x[2]) / x[2]
                v = (K[1, 1] * x[1] + K[1, 2] * x[2]) / x[2]
                inside.append(1 <= u <= w and 1 <= v <= h)
            out[t, hand] = inside[0] and sum(inside) >= 3
    return out


def naive_masks(root, seq, written, gt_world):
    """(T, 2) per MANO frame: a hand counts if left/right_valid * is_valid in any of VIEWS."""
    proc = written[seq]["processed"]
    misc = written["misc"][SUBJECT]
    out = np.zeros((T, 2), bool)
    if proc is not None:
        ref = np.load(root / "processed_seqs" / SUBJECT / f"{seq}.npy", allow_pickle=True).item()["cam_coord"]
        for t in range(T):
            for hand, key in enumerate(("left_valid", "right_valid")):
                out[t, hand] = any(ref[key][t, v] * ref["is_valid"][t, v] == 1 for v in VIEWS)
        return out
    for v in VIEWS:
        out |= naive_bounds_valid(
            gt_world, np.array(misc["world2cam"][v - 1]), np.array(misc["intris_mat"][v - 1]), W, H
        )
    return out


def file_joints(root, seq, hands):
    """(T, 2, 21, 3) GT world joints straight from the file: a hands-mean layer fed the file's θ."""
    raw = np.load(root / "raw_seqs" / SUBJECT / f"{seq}.mano.npy", allow_pickle=True).item()
    out = np.zeros((T, 2, 21, 3))
    for h, side in enumerate(SIDES):
        d = raw[side]
        shape = np.asarray(d["shape"], np.float64)
        shape = np.broadcast_to(shape, (T, 10)) if shape.shape == (10,) else shape
        layer = HandLayer(hands[side], flat_hand_mean=False, dtype=torch.float64)
        with torch.no_grad():
            out[:, h] = layer(
                torch.as_tensor(np.asarray(d["rot"], np.float64)),
                torch.as_tensor(np.asarray(d["pose"], np.float64)),
                torch.as_tensor(np.ascontiguousarray(shape[:, : layer.num_betas])),
                torch.as_tensor(np.asarray(d["trans"], np.float64)),
            ).joints.numpy()
    return out


def naive_mpjpe_ra(root, written, preds, hands):
    """ARCTIC's protocol as plain loops: per sequence, the images range(10, T - 10) (row = image -
    ioi_offset); per row, each valid hand's mean joint distance after subtracting the wrist from
    prediction and truth; per row the mean over its valid hands; the nanmean over all rows; mm."""
    per_row, all_rows = {}, []
    for seq in SEQS:
        gt = file_joints(root, seq, hands)
        valid = naive_masks(root, seq, written, gt)
        O, theta, beta = preds[seq]
        for i, row in enumerate(naive_protocol_frames(T, IOI_OFFSET)):
            errs = []
            for h, side in enumerate(SIDES):
                if not valid[row, h]:
                    continue
                layer = HandLayer(hands[side], flat_hand_mean=True, dtype=torch.float64)
                with torch.no_grad():
                    p = (
                        layer(
                            matrix_to_axis_angle(torch.as_tensor(O[i, h]))[None],
                            torch.as_tensor(theta[i, h])[None],
                            torch.as_tensor(beta[i, h, : layer.num_betas])[None],
                        )
                        .joints[0]
                        .numpy()
                    )
                g = gt[row, h]
                errs.append(np.mean([np.linalg.norm((p[j] - p[0]) - (g[j] - g[0])) for j in range(21)]))
            value = 1000 * sum(errs) / len(errs) if errs else float("nan")
            per_row[(seq, row)] = value
            if errs:
                all_rows.append(value)
    return per_row, sum(all_rows) / len(all_rows), len(all_rows)
