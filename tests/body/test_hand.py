"""HandLayer on the built-in reach-hand: LBS vs a naive loop, frames, mirror, shape basis, mesh."""

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from reach.body.hand import (
    HandLayer,
    anatomical_frames,
    clamp_pose,
    joint_limits,
    mirror_points,
    mirror_pose,
    pose_from_anatomical,
    pose_to_anatomical,
    to_trimesh,
)
from reach.body.hand_mesh import build_reach_hand
from reach.body.joints import BONES, FINGERS, to_flat

F64 = torch.float64
M = np.diag([-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def right():
    return build_reach_hand("right")


@pytest.fixture(scope="module")
def left():
    return build_reach_hand("left")


def _inputs(rng, b=3, scale=0.4):
    t = lambda *s: torch.as_tensor(rng.normal(size=s), dtype=F64)  # noqa: E731
    return t(b, 3), scale * t(b, 45), t(b, 10), 0.1 * t(b, 3)


def _zero(layer, b=1, **kw):
    z = torch.zeros(b, 3, dtype=F64)
    return layer(z, torch.zeros(b, 45, dtype=F64), **kw)


def _bones(j):
    return np.array([np.linalg.norm(j[c] - j[p]) for p, c in BONES])


def test_zero_pose_and_betas_give_the_template_with_the_wrist_at_transl(right, left):
    for data in (right, left):
        layer = HandLayer(data, flat_hand_mean=True, dtype=F64)
        t = torch.tensor([[0.3, -0.2, 1.1]], dtype=F64)
        out = _zero(layer, transl=t)
        np.testing.assert_allclose(out.vertices[0].numpy(), data.v_template + t.numpy(), atol=1e-15)
        np.testing.assert_allclose(out.joints[0, :16].numpy(), data.joint_template + t.numpy(), atol=1e-15)
        np.testing.assert_allclose(out.joints[0, 0].numpy(), t[0].numpy(), atol=1e-15)
        np.testing.assert_allclose(out.global_rotations[0].numpy(), np.broadcast_to(np.eye(3), (16, 3, 3)))


@pytest.mark.parametrize("flat", [True, False])
def test_lbs_matches_a_naive_per_vertex_loop(right, lbs_reference, flat):
    rng = np.random.default_rng(11)
    go, hp, betas, t = _inputs(rng, b=2)
    out = HandLayer(right, flat_hand_mean=flat, dtype=F64)(go, hp, betas, t)
    for i in range(2):
        j, v, g = lbs_reference(right, go[i].numpy(), hp[i].numpy(), betas[i].numpy(), t[i].numpy(), flat)
        np.testing.assert_allclose(out.joints[i].numpy(), j, atol=1e-12)
        np.testing.assert_allclose(out.vertices[i].numpy(), v, atol=1e-12)
        np.testing.assert_allclose(out.global_rotations[i].numpy(), g, atol=1e-12)


def test_gradients_flow_to_every_input(right):
    rng = np.random.default_rng(3)
    inputs = [x.requires_grad_() for x in _inputs(rng, b=2)]
    layer = HandLayer(right, flat_hand_mean=False, dtype=F64)
    out = layer(*inputs)
    w = torch.as_tensor(rng.normal(size=out.vertices.shape), dtype=F64)
    ((out.vertices * w).sum() + (out.joints**2).sum()).backward()
    for name, x in zip(("global_orient", "hand_pose", "betas", "transl"), inputs):
        assert x.grad is not None and torch.isfinite(x.grad).all(), name
        assert (x.grad.abs().sum(dim=1) > 0).all(), name

    small = [x.detach()[:1].clone().requires_grad_() for x in inputs]
    wj = torch.as_tensor(rng.normal(size=(1, 21, 3)), dtype=F64)
    assert torch.autograd.gradcheck(lambda *a: (layer(*a).joints * wj).sum(), small, eps=1e-6, atol=1e-6)


def test_global_orient_rotates_everything_about_the_wrist(right):
    rng = np.random.default_rng(4)
    _, hp, betas, t = _inputs(rng, b=1)
    layer = HandLayer(right, flat_hand_mean=True, dtype=F64)
    base = layer(torch.zeros(1, 3, dtype=F64), hp, betas, t)
    rv = np.array([0.4, -1.2, 0.7])
    rot = layer(torch.as_tensor(rv[None]), hp, betas, t)
    R = Rotation.from_rotvec(rv).as_matrix()
    tt = t[0].numpy()
    np.testing.assert_allclose(rot.joints[0].numpy() - tt, (base.joints[0].numpy() - tt) @ R.T, atol=1e-12)
    np.testing.assert_allclose(rot.vertices[0].numpy() - tt, (base.vertices[0].numpy() - tt) @ R.T, atol=1e-12)
    np.testing.assert_allclose(rot.joints[0, 0].numpy(), tt, atol=1e-15)


def test_batch_elements_are_independent(right):
    rng = np.random.default_rng(5)
    go, hp, betas, t = _inputs(rng, b=4)
    layer = HandLayer(right, flat_hand_mean=False, dtype=F64)
    full = layer(go, hp, betas, t)
    for i in range(4):
        one = layer(go[i : i + 1], hp[i : i + 1], betas[i : i + 1], t[i : i + 1])
        torch.testing.assert_close(full.vertices[i : i + 1], one.vertices, rtol=0, atol=1e-14)
        torch.testing.assert_close(full.joints[i : i + 1], one.joints, rtol=0, atol=1e-14)


def test_float32_layer_agrees_with_float64(right):
    rng = np.random.default_rng(6)
    go, hp, betas, t = _inputs(rng, b=2)
    o64 = HandLayer(right, flat_hand_mean=True, dtype=F64)(go, hp, betas, t)
    o32 = HandLayer(right, flat_hand_mean=True)(go.float(), hp.float(), betas.float(), t.float())
    assert o32.vertices.dtype == torch.float32
    np.testing.assert_allclose(o32.vertices.numpy(), o64.vertices.numpy(), atol=2e-6)


@pytest.mark.parametrize("side", ["right", "left"])
def test_mesh_is_watertight_outward_and_not_degenerate(side, right, left):
    data = right if side == "right" else left
    mesh = trimesh.Trimesh(data.v_template, data.faces, process=False)
    assert 1000 <= len(mesh.vertices) <= 3000
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    parts = mesh.split(only_watertight=False)
    assert len(parts) == 6 and all(p.is_watertight and p.volume > 0 for p in parts)
    assert mesh.area_faces.min() > 1e-8  # m^2
    assert mesh.edges_unique_length.min() > 5e-5  # m
    assert len(np.unique(np.sort(data.faces, axis=1), axis=0)) == len(data.faces)
    # no two vertices coincide
    d = np.linalg.norm(data.v_template[:, None] - data.v_template[None], axis=-1)
    assert (d + np.eye(len(d))).min() > 1e-5
    # a posed mesh stays closed and oriented (same topology) with positive volume
    out = HandLayer(data, flat_hand_mean=False, dtype=F64)(torch.zeros(1, 3, dtype=F64), torch.zeros(1, 45, dtype=F64))
    posed = to_trimesh(out, 0)
    assert posed.is_watertight and posed.volume > 0


@pytest.mark.parametrize("length,width", [(0.18, 0.085), (0.16, 0.075), (0.205, 0.095)])
def test_default_hand_has_the_requested_length_and_breadth(length, width):
    data = build_reach_hand("right", hand_length_m=length, hand_width_m=width)
    out = _zero(HandLayer(data, flat_hand_mean=True, dtype=F64))
    j = out.joints[0].numpy()
    assert abs(np.linalg.norm(j[18] - j[0]) - length) < 0.02 * length
    palm = to_trimesh(out).split(only_watertight=False)
    palm = max(palm, key=lambda p: p.volume)  # the palm is the largest component
    breadth = np.ptp(palm.vertices[:, 2])
    assert abs(breadth - width) < 0.03 * width
    # the fingers point along -x, the thumb is on +z, the back of the hand is +y
    assert j[18, 0] < -0.9 * length and j[16, 2] > 0.3 * width and j[20, 2] < 0
    assert data.v_template[:, 1].max() > 0 > data.v_template[:, 1].min()


def _bone_lengths(data, k, value=1.0):
    layer = HandLayer(data, flat_hand_mean=True, dtype=F64)
    b = torch.zeros(1, 10, dtype=F64)
    b0 = _zero(layer, betas=b).joints[0].numpy()
    b[0, k] = value
    out = _zero(layer, betas=b)
    return _bones(b0), _bones(out.joints[0].numpy()), b0, out


def test_betas_change_bone_lengths_as_documented(right):
    bone_idx = {(p, c): i for i, (p, c) in enumerate(BONES)}
    finger_bones = lambda f: [bone_idx[(a, b)] for a, b in zip(FINGERS[f], FINGERS[f][1:])]  # noqa: E731
    long_phal = sum((finger_bones(f) for f in ("index", "middle", "ring", "pinky")), [])
    thumb = finger_bones("thumb")
    hl = lambda j: np.linalg.norm(j[18] - j[0])  # noqa: E731

    base, new, j0, out = _bone_lengths(right, 0)  # b0: overall size
    np.testing.assert_allclose(new / base, 1.05, rtol=1e-12)
    base, new, j0, out = _bone_lengths(right, 1)  # b1: breadth
    j1 = out.joints[0].numpy()
    np.testing.assert_allclose((j1[1] - j1[7])[2] / (j0[1] - j0[7])[2], 1.05, rtol=1e-12)
    np.testing.assert_allclose(new[long_phal + thumb], base[long_phal + thumb], rtol=1e-12)
    assert abs(hl(j1) - hl(j0)) < 1e-12
    base, new, j0, out = _bone_lengths(right, 2)  # b2: fingers vs palm
    j1 = out.joints[0].numpy()
    np.testing.assert_allclose(new[long_phal] / base[long_phal], 1.05, rtol=1e-12)
    np.testing.assert_allclose(new[thumb], base[thumb], rtol=1e-12)
    assert abs(hl(j1) - hl(j0)) < 1e-12 and np.linalg.norm(j1[4]) < np.linalg.norm(j0[4])
    base, new, *_ = _bone_lengths(right, 3)  # b3: thumb
    np.testing.assert_allclose(new[thumb] / base[thumb], 1.06, rtol=1e-12)
    others = [i for i in range(20) if i not in thumb]
    np.testing.assert_allclose(new[others], base[others], rtol=1e-12)
    for k in (4, 5):  # girth, palm thickness: the skeleton stays, the surface moves
        base, new, j0, out = _bone_lengths(right, k)
        np.testing.assert_allclose(out.joints[0].numpy(), j0, atol=1e-15)
        assert np.abs(out.vertices[0].numpy() - right.v_template).max() > 1e-4
    for k, finger, ratio in ((6, "index", 1.04), (7, "ring", 1.04), (8, "pinky", 1.05)):
        base, new, *_ = _bone_lengths(right, k)
        sel = finger_bones(finger)
        np.testing.assert_allclose(new[sel] / base[sel], ratio, rtol=1e-12)
        rest = [i for i in range(20) if i not in sel]
        np.testing.assert_allclose(new[rest], base[rest], rtol=1e-12)
    base, new, j0, out = _bone_lengths(right, 9)  # b9: thumb base
    j1 = out.joints[0].numpy()
    np.testing.assert_allclose(j1[13, 0] / j0[13, 0], 1.08, rtol=1e-12)
    # the basis is linear: beta = -2 moves joints and vertices twice as far the other way
    _, _, j0, plus = _bone_lengths(right, 2, 1.0)
    _, _, _, minus = _bone_lengths(right, 2, -2.0)
    np.testing.assert_allclose(minus.joints[0].numpy() - j0, -2 * (plus.joints[0].numpy() - j0), atol=1e-14)


@pytest.mark.parametrize("flat", [True, False])
def test_left_hand_is_the_mirror_of_the_right(right, left, flat):
    rng = np.random.default_rng(8)
    go, hp, betas, t = _inputs(rng, b=3, scale=0.6)
    r = HandLayer(right, flat_hand_mean=flat, dtype=F64)(go, hp, betas, t)
    lo = HandLayer(left, flat_hand_mean=flat, dtype=F64)(mirror_pose(go), mirror_pose(hp), betas, mirror_points(t))
    np.testing.assert_allclose(lo.joints.numpy(), r.joints.numpy() * [-1, 1, 1], atol=1e-12)
    np.testing.assert_allclose(lo.vertices.numpy(), r.vertices.numpy() * [-1, 1, 1], atol=1e-12)
    np.testing.assert_allclose(lo.global_rotations.numpy(), M @ r.global_rotations.numpy() @ M, atol=1e-12)


def test_flat_and_hands_mean_layers_agree(right):
    rng = np.random.default_rng(9)
    go, hp, betas, t = _inputs(rng)
    hm = HandLayer(right, flat_hand_mean=False, dtype=F64)(go, hp, betas, t)
    fl = HandLayer(right, flat_hand_mean=True, dtype=F64)(go, to_flat(hp, right.hands_mean), betas, t)
    torch.testing.assert_close(hm.vertices, fl.vertices, rtol=0, atol=1e-14)
    assert np.abs(right.hands_mean).max() > 0.05  # a relaxed, not flat, mean


def test_anatomical_frames_are_mirror_consistent_rotations(right, left):
    for data in (right, left):
        f = data.joint_frames
        np.testing.assert_allclose(f @ np.swapaxes(f, 1, 2), np.broadcast_to(np.eye(3), f.shape), atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-12)
    np.testing.assert_allclose(left.joint_frames, -(M @ right.joint_frames), atol=1e-12)
    rest_left = np.concatenate([left.joint_template, left.v_template[left.tip_vertex_ids]])
    np.testing.assert_allclose(anatomical_frames(rest_left, "left"), left.joint_frames, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_positive_flexion_curls_towards_the_palm_and_abduction_is_radial(side, right, left):
    data = right if side == "right" else left
    layer = HandLayer(data, flat_hand_mean=True, dtype=F64)
    rest = _zero(layer).joints[0].numpy()

    def tip_after(joint, axis, deg):
        ang = np.zeros((1, 15, 3))
        ang[0, joint - 1, axis] = np.radians(deg)
        pose = torch.as_tensor(pose_from_anatomical(ang, data.joint_frames))
        return layer(torch.zeros(1, 3, dtype=F64), pose).joints[0].numpy()

    for f in ("index", "middle", "ring", "pinky"):
        mcp, tip = FINGERS[f][0], FINGERS[f][3]
        assert tip_after(mcp, 0, 60)[tip, 1] < rest[tip, 1] - 0.02  # palm faces -y on both sides
        assert tip_after(mcp, 1, 15)[tip, 2] > rest[tip, 2] + 0.01  # radial is +z on both sides
    thumb_tip = tip_after(13, 0, 40)  # thumb flexion sweeps it across the palm (ulnar, palmar)
    assert thumb_tip[16, 2] < rest[16, 2] - 0.01 and thumb_tip[16, 1] < rest[16, 1]


def test_anatomical_angles_round_trip(right):
    rng = np.random.default_rng(10)
    lim = joint_limits()
    ang = rng.uniform(lim.lower, lim.upper, size=(5, 15, 3))
    pose = pose_from_anatomical(ang, right.joint_frames)
    np.testing.assert_allclose(pose_to_anatomical(pose, right.joint_frames), ang, atol=1e-10)
    pt = pose_from_anatomical(torch.as_tensor(ang), torch.as_tensor(right.joint_frames.copy()))
    np.testing.assert_allclose(pt.numpy(), pose, atol=1e-12)


def test_clamp_pose_keeps_plausible_poses_and_clips_the_rest(right):
    rng = np.random.default_rng(12)
    lim = joint_limits()
    inside = rng.uniform(lim.lower + 0.01, lim.upper - 0.01, size=(4, 15, 3))
    pose_in = pose_from_anatomical(inside, right.joint_frames)
    np.testing.assert_allclose(clamp_pose(pose_in, right.joint_frames), pose_in, atol=1e-10)
    wild = inside.copy()
    wild[:, 1, 0] = np.radians(150)  # index PIP hyper-flexed
    wild[:, 0, 1] = np.radians(-60)  # index MCP over-adducted
    got = pose_to_anatomical(
        clamp_pose(pose_from_anatomical(wild, right.joint_frames), right.joint_frames), right.joint_frames
    )
    np.testing.assert_allclose(got[:, 1, 0], lim.upper[1, 0], atol=1e-10)
    np.testing.assert_allclose(got[:, 0, 1], lim.lower[0, 1], atol=1e-10)
    np.testing.assert_allclose(got[:, 2:], inside[:, 2:], atol=1e-10)
    # the layer method works in the layer's own convention (hands-mean-relative here)
    layer = HandLayer(right, flat_hand_mean=False, dtype=F64)
    rel = torch.as_tensor(pose_from_anatomical(wild, right.joint_frames) - right.hands_mean)
    flat = to_flat(layer.clamp_pose(rel), right.hands_mean)
    a = pose_to_anatomical(flat, right.joint_frames).numpy()
    assert (a <= lim.upper + 1e-9).all() and (a >= lim.lower - 1e-9).all()


def test_limits_table_is_anatomically_ordered():
    lim = joint_limits()
    assert lim.lower.shape == lim.upper.shape == (15, 3)
    assert (lim.lower < lim.upper).all()
    assert (lim.upper[:, 0] >= np.radians(50)).all()  # every joint can flex substantially
    assert (np.abs(lim.lower[:12:3, 1]) > np.abs(lim.lower[1:12:3, 1])).all()  # MCPs abduct, PIPs do not


def test_inputs_are_validated(right):
    layer = HandLayer(right, flat_hand_mean=True)
    z3, z45 = torch.zeros(2, 3), torch.zeros(2, 45)
    with pytest.raises(ValueError, match=r"global_orient: expected shape \(B, 3\), got \(2, 4\)"):
        layer(torch.zeros(2, 4), z45)
    with pytest.raises(ValueError, match=r"hand_pose: expected shape \(2, 45\), got \(2, 48\)"):
        layer(z3, torch.zeros(2, 48))
    with pytest.raises(ValueError, match="betas"):
        layer(z3, z45, torch.zeros(2, 11))
    with pytest.raises(ValueError, match="transl"):
        layer(z3, z45, None, torch.zeros(1, 3))
    with pytest.raises(ValueError, match="flat_hand_mean"):
        HandLayer(right, flat_hand_mean=1)
    with pytest.raises(ValueError, match="side"):
        build_reach_hand("both")
    with pytest.raises(ValueError, match="hand_length_m"):
        build_reach_hand("right", hand_length_m=18.0)
    # fewer betas than the model has are zero-padded
    out5 = layer(z3, z45, torch.ones(2, 5))
    out10 = layer(z3, z45, torch.cat([torch.ones(2, 5), torch.zeros(2, 5)], dim=1))
    torch.testing.assert_close(out5.vertices, out10.vertices)


def test_to_trimesh_exports(right):
    out = _zero(HandLayer(right, flat_hand_mean=False), b=2)
    mesh = to_trimesh(out, 1)
    assert isinstance(mesh, trimesh.Trimesh) and mesh.vertices.shape == right.v_template.shape
    obj = mesh.export(file_type="obj")
    assert sum(line.startswith("v ") for line in obj.splitlines()) == len(right.v_template)
    with pytest.raises(ValueError, match="batch index"):
        to_trimesh(out, 2)
