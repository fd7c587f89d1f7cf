"""The mesh hands of ``synth.hands: mesh``: a paler palm on the palmar side, nails on the back
of the finger tips, for both hands, seen through the renderer."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.body.hand import HandLayer
from reach.body.hand_mesh import build_reach_hand
from reach.render.raycast import render
from reach.render.scene import DirectionalLight, Label, Scene
from reach.synth.assemble import HAND_PARTS, hand_face_parts, hand_mesh_primitives

SKIN = (0.45, 0.30, 0.22)


def _flat_hand(side):
    model = build_reach_hand(side, 0.18, 0.085)
    out = HandLayer(model, flat_hand_mean=True, dtype=torch.float64)(
        torch.zeros(1, 3, dtype=torch.float64),
        torch.zeros(1, 45, dtype=torch.float64),
        torch.zeros(1, 10, dtype=torch.float64),
        torch.zeros(1, 3, dtype=torch.float64),
    )
    return model, out.vertices[0].numpy(), out.joints[0].numpy()


def _view(prims, eye, target, n=160, f=300.0):
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [1.0, 0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    u, v = np.meshgrid(np.arange(n) - (n - 1) / 2, np.arange(n) - (n - 1) / 2)
    d = np.stack([u / f, v / f, np.ones_like(u)], -1).reshape(-1, 3) @ np.stack([x, y, z])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    light = DirectionalLight(tuple(z), (1.0, 1.0, 1.0), 1.0)  # from the camera: albedo x (ambient + cos)
    return render(Scene(prims, lights=[light], ambient=0.5), eye, d.astype(np.float32)), z


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_palm_shows_from_the_front_and_the_nails_from_the_back(side):
    model, verts, joints = _flat_hand(side)
    parts = hand_face_parts(model)
    prim = hand_mesh_primitives(verts, model.faces, parts, side, SKIN)
    colours = {name: prim.color[parts == k][0] for k, name in enumerate(HAND_PARTS)}
    centre = joints.mean(0)
    seen = {}
    for view, offset in (("back", [0, 0.5, 0]), ("front", [0, -0.5, 0])):  # +y: the back of the hand
        res, z = _view([prim], centre + np.array(offset), centre)
        hit = res.label == (Label.LEFT_HAND if side == "left" else Label.RIGHT_HAND)
        assert hit.sum() > 2000
        albedo = res.color[hit] / (0.5 + np.clip(res.normal[hit] @ -z, 0, None))[:, None]  # ambient + Lambert
        seen[view] = {name: float(np.mean(np.all(np.abs(albedo - c) < 2e-3, axis=1))) for name, c in colours.items()}
    assert seen["front"]["palm"] > 0.8 and seen["front"]["nail"] < 0.005  # a tip's silhouette at most
    assert seen["back"]["palm"] < 0.05 and 0.01 < seen["back"]["nail"] < 0.15 and seen["back"]["skin"] > 0.8


def test_both_hands_share_the_parts_and_each_finger_has_a_nail():
    left, right = (hand_face_parts(build_reach_hand(s, 0.18, 0.085)) for s in ("left", "right"))
    np.testing.assert_array_equal(left, right)
    model = build_reach_hand("right", 0.18, 0.085)
    owner = np.asarray(model.weights)[model.faces].sum(1).argmax(1)
    nails = owner[left == HAND_PARTS.index("nail")]
    assert set(nails.tolist()) == {3, 6, 9, 12, 15}  # the five distal joints
    assert all((nails == j).sum() >= 4 for j in (3, 6, 9, 12, 15))
