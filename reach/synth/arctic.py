"""``reach synth-arctic``: a small twin in ARCTIC's on-disk layout, for the ARCTIC reader and the
zero-shot protocol (a user with the real data points a param at it instead).

Layout written (as the ARCTIC release; see FACTS.md)::

    raw_seqs/sNN/<seq>.mano.npy        dict right/left: rot (T,3), pose (T,45), trans (T,3),
                                       shape (10,), fitting_err (T,)
    meta/misc.json                     per subject: world2cam (8 4x4), intris_mat (8 3x3),
                                       ioi_offset (image index = frame + offset), image_size
                                       (9 [w, h]: view 0 egocentric, 1-8 allocentric)
    images/sNN/<seq>/<view>/<image:05d>.jpg   views 1-8 (the egocentric view 0 is not rendered)

No ``processed_seqs/`` (ARCTIC derives it with object models the twin lacks) and no
``cropped_images/``: the evaluation reads ``images/`` and takes the masks' fallback
(:mod:`reach.arctic.protocol`). ARCTIC's protocol drops 10 images at each end of a sequence
(``arctic.trim_frames``), so there ``n_frames`` must exceed 20 for a sequence to be evaluated.

Conventions as ARCTIC's: ``pose`` is MANO θ relative to the hands mean (ARCTIC builds its
layers with ``flat_hand_mean=False``), ``rot`` the global orientation, ``trans`` MANO's
translation, metres; joints are MANO's 16 + 5 tips in the canonical order. The hands are the
built-in reach-hand of ``hand_length_m`` (default 0.18 m), so with no MANO files a reader
reproduces them exactly with :func:`reach.body.hand_mesh.build_reach_hand`.

Each sequence: both hands manipulating a box on a table in front of 8 close-range cameras on a
ring (0.7–1.0 m), grasps changing with the phase (reach, grasp, lift and turn, put down).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.body.joints import to_hands_mean
from reach.io.atomic import atomic_dir
from reach.render.post import to_uint8_bgr
from reach.render.raycast import render_dynamic, render_static
from reach.render.scene import Boxes, Label, PointLight, Quads, Scene
from reach.synth import grasps as G
from reach.synth.assemble import hand_primitives, material_texture
from reach.synth.rooms import look_at

N_VIEWS = 8
SIDES = ("left", "right")
HAND_LENGTH_M = 0.18
HAND_WIDTH_M = 0.085
SKIN = (0.85, 0.66, 0.52)


def _cameras(rng: np.random.Generator, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """8 allocentric cameras on a ring around the table: world2cam (8, 4, 4), K (8, 3, 3)."""
    w2c, K = [], []
    target = np.array([0.0, 0.0, 0.85])
    for v in range(N_VIEWS):
        az = 2 * np.pi * v / N_VIEWS + rng.uniform(-0.15, 0.15)
        r, z = rng.uniform(0.7, 1.0), rng.uniform(1.05, 1.45)
        R, t = look_at(np.array([r * np.cos(az), r * np.sin(az), z]), target + rng.uniform(-0.03, 0.03, 3))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        w2c.append(T)
        f = width / (2 * np.tan(np.radians(rng.uniform(50, 60)) / 2))
        K.append(np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]]))
    return np.stack(w2c), np.stack(K)


def _static_scene() -> Scene:
    table = Boxes(
        [[0.0, 0.0, 0.72]],
        [[0.6, 0.45, 0.02]],
        label=Label.FURNITURE,
        color=(1, 1, 1),
        texture=[material_texture("wood_walnut")],
        group="table",
    )
    floor = Quads(
        [[0.0, 0.0, 0.0]],
        [[3.0, 0.0, 0.0]],
        [[0.0, 3.0, 0.0]],
        color=(1, 1, 1),
        texture=[material_texture("floor_tiles_grey")],
        group="floor",
    )
    return Scene(
        [table, floor],
        lights=[PointLight((0.3, -0.4, 2.2), intensity=1.6), PointLight((-0.6, 0.5, 2.0), intensity=1.0)],
        ambient=0.3,
    )


def _sequence(rng: np.random.Generator, n_frames: int) -> dict:
    """Both hands reach for a box, grasp it, lift and turn it, put it down: MANO params (flat)
    per side, and the box's pose per frame."""
    s = np.linspace(0.0, 1.0, n_frames)
    phase = np.clip((s - 0.15) / 0.25, 0, 1)  # 0 → 1: approach, then hold
    lift = np.sin(np.pi * np.clip((s - 0.4) / 0.5, 0, 1))  # up and down while holding
    box_c = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.80])
    half = np.array([0.09, 0.06, 0.06]) * rng.uniform(0.85, 1.15)
    yaw = 0.6 * lift * rng.choice([-1, 1])
    out = {"box_half": half, "box_pose": np.zeros((n_frames, 4, 4))}
    for k in range(n_frames):
        c, sn = np.cos(yaw[k]), np.sin(yaw[k])
        T = np.eye(4)
        T[:3, :3] = [[c, -sn, 0], [sn, c, 0], [0, 0, 1]]
        T[:3, 3] = box_c + [0, 0, 0.15 * lift[k]]
        out["box_pose"][k] = T
    for side, sgn in (("left", 1.0), ("right", -1.0)):
        rest = np.array([0.12 * sgn, -0.35, 0.80])
        grasp = G.grasp_anatomical("flat")
        relaxed = G.grasp_anatomical("relaxed")
        poses, orient, wrist = [], [], []
        for k in range(n_frames):
            R_box, c_box = out["box_pose"][k, :3, :3], out["box_pose"][k, :3, 3]
            side_dir = R_box @ np.array([sgn, 0.0, 0.0])  # the box face this hand holds
            distal = (1 - phase[k]) * np.array([0.0, 1.0, 0.0]) + phase[k] * (R_box @ np.array([0.0, 0.3, 1.0]))
            volar = (1 - phase[k]) * np.array([0.0, 0.0, -1.0]) + phase[k] * (-side_dir)
            R = G.hand_rotation(side, distal, volar)
            # the palm's grip point on the box face when holding; at rest beside the body
            grip = G.hand_to_world(R, side, G.grip_offset("flat", HAND_LENGTH_M))
            hold = c_box + side_dir * half[0] - grip
            wrist.append((1 - phase[k]) * rest + phase[k] * hold)
            orient.append(R)
            ang = G.clip_to_limits((1 - phase[k]) * relaxed + phase[k] * grasp + rng.normal(0, 0.02, grasp.shape))
            poses.append(G.anatomical_to_hand_pose(ang, side))
        out[side] = {
            "rot": Rotation.from_matrix(np.stack(orient)).as_rotvec(),
            "pose": np.stack(poses),
            "trans": np.stack(wrist),
            "shape": rng.normal(0, 0.5, 10) * np.r_[0.0, np.ones(9)],
        }
    return out


def write_arctic_twin(
    out: Path,
    *,
    n_subjects: int = 2,
    seqs_per_subject: int = 2,
    n_frames: int = 24,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
) -> None:
    """Write the ARCTIC-layout twin under ``out`` (fully rewritten, atomically)."""
    rng = np.random.default_rng([seed, 41])
    layers = {
        s: HandLayer(build_reach_hand(s, HAND_LENGTH_M, HAND_WIDTH_M), flat_hand_mean=True, dtype=torch.float64)
        for s in SIDES
    }
    hands_mean = {s: build_reach_hand(s, HAND_LENGTH_M, HAND_WIDTH_M).hands_mean for s in SIDES}
    static = _static_scene()
    misc = {}
    with atomic_dir(out) as root:
        for si in range(n_subjects):
            sid = f"s{si + 1:02d}"
            w2c, K = _cameras(rng, width, height)
            offset = int(rng.integers(0, 4))
            misc[sid] = {
                "world2cam": w2c.tolist(),
                "intris_mat": K.tolist(),
                "ioi_offset": offset,
                "image_size": [[width, height]] * (N_VIEWS + 1),
            }
            (root / "raw_seqs" / sid).mkdir(parents=True)
            for q in range(seqs_per_subject):
                seq = f"box_grab_{q + 1:02d}"
                motion = _sequence(rng, n_frames)
                mano = {}
                joints = {}
                for side in SIDES:
                    m = motion[side]
                    with torch.no_grad():
                        res = layers[side](
                            torch.as_tensor(m["rot"]),
                            torch.as_tensor(m["pose"]),
                            torch.as_tensor(np.broadcast_to(m["shape"], (n_frames, 10)).copy()),
                            torch.as_tensor(m["trans"]),
                        )
                    joints[side] = res.joints.numpy()
                    mano[side] = {
                        "rot": m["rot"].astype(np.float32),
                        "pose": to_hands_mean(m["pose"], hands_mean[side]).astype(np.float32),
                        "trans": m["trans"].astype(np.float32),
                        "shape": m["shape"].astype(np.float32),
                        "fitting_err": np.zeros(n_frames, np.float32),
                    }
                np.save(root / "raw_seqs" / sid / f"{seq}.mano.npy", mano, allow_pickle=True)
                _render_views(root / "images" / sid / seq, static, motion, joints, w2c, K, width, height, offset, rng)
        (root / "meta").mkdir()
        (root / "meta" / "misc.json").write_text(json.dumps(misc, indent=1))


def _render_views(out: Path, static: Scene, motion: dict, joints: dict, w2c, K, width, height, offset, rng) -> None:
    from reach.geometry.cameras import PinholeCamera

    n_frames = motion["box_pose"].shape[0]
    for v in range(N_VIEWS):
        cam = PinholeCamera(width, height, K[v], np.zeros(5), w2c[v, :3, :3], w2c[v, :3, 3])
        origin, dirs = cam.pixel_grid_rays_world()
        layer = render_static(static, origin, dirs)
        view_dir = out / str(v + 1)
        view_dir.mkdir(parents=True)
        for k in range(n_frames):
            T = motion["box_pose"][k]
            prims = [
                Boxes(
                    T[None, :3, 3],
                    motion["box_half"][None],
                    T[None, :3, :3],
                    label=Label.HELD_OBJECT,
                    color=(0.2, 0.45, 0.75),
                    group="box",
                )
            ]
            prims += [hand_primitives(joints[s][k], s, HAND_WIDTH_M, SKIN) for s in SIDES]
            res = render_dynamic(layer, Scene(prims, lights=static.lights, ambient=static.ambient, id_offset=1000))
            img = to_uint8_bgr(res.color + rng.normal(0, 0.01, res.color.shape).astype(np.float32))
            if not cv2.imwrite(str(view_dir / f"{k + offset:05d}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 90]):
                raise OSError(f"{view_dir / f'{k + offset:05d}.jpg'}: could not write JPEG")
