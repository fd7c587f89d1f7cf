"""The ARCTIC-layout twin: ARCTIC's files, fields and conventions, hands where the params say."""

import json

import numpy as np
import pytest
import torch

from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.synth.arctic import HAND_LENGTH_M, HAND_WIDTH_M, N_VIEWS, write_arctic_twin


@pytest.fixture(scope="module")
def arctic(tmp_path_factory):
    root = tmp_path_factory.mktemp("arctic") / "arctic"
    write_arctic_twin(root, n_subjects=1, seqs_per_subject=1, n_frames=5, width=128, height=96, seed=3)
    return root


def test_layout_and_fields(arctic):
    misc = json.loads((arctic / "meta" / "misc.json").read_text())
    assert list(misc) == ["s01"]
    m = misc["s01"]
    assert np.asarray(m["world2cam"]).shape == (8, 4, 4) and np.asarray(m["intris_mat"]).shape == (8, 3, 3)
    assert len(m["image_size"]) == N_VIEWS + 1
    seqs = sorted((arctic / "raw_seqs" / "s01").glob("*.mano.npy"))
    assert len(seqs) == 1
    mano = np.load(seqs[0], allow_pickle=True).item()
    for side in ("left", "right"):
        h = mano[side]
        assert h["rot"].shape == (5, 3) and h["pose"].shape == (5, 45) and h["trans"].shape == (5, 3)
        assert h["shape"].shape == (10,) and h["fitting_err"].shape == (5,)
    seq = seqs[0].name.removesuffix(".mano.npy")
    for view in range(1, N_VIEWS + 1):
        names = sorted(p.name for p in (arctic / "images" / "s01" / seq / str(view)).glob("*.jpg"))
        assert names == [f"{k + m['ioi_offset']:05d}.jpg" for k in range(5)]


def test_hands_mean_pose_reproduces_the_rendered_hands(arctic):
    """ARCTIC's convention (flat_hand_mean=False) on the stored pose, seen through the stored
    cameras, covers pixels where the images show something on the empty table."""
    import cv2

    from reach.geometry.cameras import PinholeCamera
    from reach.render.post import to_uint8_bgr
    from reach.render.raycast import render
    from reach.render.scene import Label, Scene
    from reach.synth.arctic import SKIN, _static_scene
    from reach.synth.assemble import hand_primitives

    misc = json.loads((arctic / "meta" / "misc.json").read_text())["s01"]
    path = next((arctic / "raw_seqs" / "s01").glob("*.mano.npy"))
    mano = np.load(path, allow_pickle=True).item()
    seq = path.name.removesuffix(".mano.npy")
    joints = {}
    for side in ("left", "right"):
        h = mano[side]
        layer = HandLayer(
            build_reach_hand(side, HAND_LENGTH_M, HAND_WIDTH_M), flat_hand_mean=False, dtype=torch.float64
        )
        joints[side] = layer(
            torch.as_tensor(h["rot"], dtype=torch.float64),
            torch.as_tensor(h["pose"], dtype=torch.float64),
            torch.as_tensor(np.broadcast_to(h["shape"], (5, 10)).copy(), dtype=torch.float64),
            torch.as_tensor(h["trans"], dtype=torch.float64),
        ).joints.numpy()
    covered = []
    for v in range(N_VIEWS):
        T, K = np.asarray(misc["world2cam"][v]), np.asarray(misc["intris_mat"][v])
        cam = PinholeCamera(128, 96, K, np.zeros(5), T[:3, :3], T[:3, 3])
        rays = cam.pixel_grid_rays_world()
        empty = to_uint8_bgr(render(_static_scene(), *rays).color).astype(int)
        for k in range(5):
            img = cv2.imread(str(arctic / "images" / "s01" / seq / str(v + 1) / f"{k + misc['ioi_offset']:05d}.jpg"))
            hands = Scene([hand_primitives(joints[s][k], s, HAND_WIDTH_M, SKIN) for s in ("left", "right")])
            mask = np.isin(render(hands, *rays).label, [Label.LEFT_HAND, Label.RIGHT_HAND])
            changed = np.abs(img.astype(int) - empty).max(axis=2) > 20
            covered.append(changed[mask].mean())
    assert np.mean(covered) > 0.85, f"hand pixels that show something: {np.mean(covered):.2f}"
