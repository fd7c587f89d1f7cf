"""Tests of the body skeleton: proportions, FK, limb IK, postures, geometry, chest cameras."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from reach.synth import skeleton as S

SK = S.make_skeleton(1.72, "average", "male")


def _naive_fk(skel, root_R, root_t, local_R):
    """Recursive reference FK for one frame (dicts, no vectorisation)."""
    out_p, out_R = {}, {}

    def visit(j, Rp, pp):
        if S.PARENTS[j] < 0:
            R, p = root_R, root_t
        else:
            p = pp + Rp @ skel.offsets[j]
            R = Rp @ local_R[j]
        out_p[j], out_R[j] = p, R
        for c in np.flatnonzero(j == S.PARENTS):
            visit(int(c), R, p)

    visit(int(np.flatnonzero(S.PARENTS < 0)[0]), None, None)
    return np.stack([out_p[j] for j in range(S.NUM_JOINTS)]), np.stack([out_R[j] for j in range(S.NUM_JOINTS)])


def _rest(skel, T=1):
    return S.forward_kinematics(
        skel,
        np.broadcast_to(np.eye(3), (T, 3, 3)),
        np.tile([0, 0, skel.standing_pelvis_z], (T, 1)),
        np.broadcast_to(np.eye(3), (T, S.NUM_JOINTS, 3, 3)),
    )


def test_joint_order_is_coco17_then_extras():
    assert S.JOINT_NAMES[:17] == (
        "nose",
        "l_eye",
        "r_eye",
        "l_ear",
        "r_ear",
        "l_shoulder",
        "r_shoulder",
        "l_elbow",
        "r_elbow",
        "l_wrist",
        "r_wrist",
        "l_hip",
        "r_hip",
        "l_knee",
        "r_knee",
        "l_ankle",
        "r_ankle",
    )
    for extra in ("pelvis", "spine", "chest", "neck", "head", "l_collar", "r_collar"):
        assert extra in S.JOINT_NAMES
    assert (S.PARENTS < 0).sum() == 1 and S.PARENTS[S.JOINT_INDEX["pelvis"]] == -1


@pytest.mark.parametrize("h", [1.5, 1.7, 1.9])
def test_rest_pose_matches_anthropometric_heights(h):
    sk = S.make_skeleton(h, "average", "female")
    P, _ = _rest(sk)
    P = P[0]
    z = lambda n: P[S.JOINT_INDEX[n], 2]  # noqa: E731
    # Drillis & Contini fractions of the body height (standing)
    assert z("l_shoulder") / h == pytest.approx(0.818, abs=0.01)
    assert z("l_elbow") / h == pytest.approx(0.630, abs=0.01)
    assert z("l_wrist") / h == pytest.approx(0.485, abs=0.01)
    assert z("l_knee") / h == pytest.approx(0.285, abs=0.01)
    assert z("l_ankle") / h == pytest.approx(0.039, abs=0.005)
    width = P[S.JOINT_INDEX["l_shoulder"], 1] - P[S.JOINT_INDEX["r_shoulder"], 1]
    assert 0.23 * h < width < 0.27 * h
    assert sk.arm_length == pytest.approx((0.186 + 0.146) * h)
    assert sk.leg_length == pytest.approx((0.245 + 0.246) * h)
    assert P[S.JOINT_INDEX["l_shoulder"], 1] > 0 > P[S.JOINT_INDEX["r_shoulder"], 1]  # +y is the left


def test_build_scales_radii_not_lengths():
    slim, broad = S.make_skeleton(1.7, "slim"), S.make_skeleton(1.7, "broad")
    assert np.all(broad.capsule_radii > slim.capsule_radii)
    assert broad.upper_arm == slim.upper_arm
    with pytest.raises(ValueError, match="build"):
        S.make_skeleton(1.7, "huge")
    with pytest.raises(ValueError, match="height_m"):
        S.make_skeleton(3.0)


def test_fk_matches_naive_recursion():
    rng = np.random.default_rng(0)
    T = 4
    local = Rotation.random(T * S.NUM_JOINTS, random_state=1).as_matrix().reshape(T, S.NUM_JOINTS, 3, 3)
    root_R = Rotation.random(T, random_state=2).as_matrix()
    root_t = rng.normal(size=(T, 3))
    P, R = S.forward_kinematics(SK, root_R, root_t, local)
    for t in range(T):
        Pn, Rn = _naive_fk(SK, root_R[t], root_t[t], local[t])
        np.testing.assert_allclose(P[t], Pn, atol=1e-12)
        np.testing.assert_allclose(R[t], Rn, atol=1e-12)
    with pytest.raises(ValueError, match="local_R"):
        S.forward_kinematics(SK, root_R, root_t, local[:, :3])


@settings(max_examples=60, deadline=None)
@given(st.floats(0.05, 0.99), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_two_bone_ik_reaches_reachable_targets(frac, a, b, c):
    l1, l2 = 0.31, 0.25
    d_min = np.sqrt(l1**2 + l2**2 - 2 * l1 * l2 * np.cos(np.pi - 2.5))
    d = d_min + frac * (l1 + l2 - d_min)
    v = np.array([a, b, c + 1e-3])
    v = v / np.linalg.norm(v)
    root = np.array([[0.1, 0.2, 1.4]])
    tgt = root + d * v
    pole = np.array([[0.0, 0.0, -1.0]]) if abs(v[2]) < 0.95 else np.array([[1.0, 0.0, 0.0]])
    out = S.two_bone_ik(root, tgt, l1, l2, pole, max_flex=2.5)
    assert out["reached"][0]
    assert np.linalg.norm(out["end"] - tgt) < 1e-3
    assert np.linalg.norm(out["mid"] - root) == pytest.approx(l1, abs=1e-9)
    assert np.linalg.norm(out["end"] - out["mid"]) == pytest.approx(l2, abs=1e-9)
    assert 0.0 <= out["flex"][0] <= 2.5 + 1e-9
    # the middle joint bends towards the pole side of the root->target line
    e = pole[0] - (pole[0] @ v) * v
    assert (out["mid"][0] - root[0]) @ e >= -1e-9
    # frames are rotations whose -z runs along the bones
    for R, seg in ((out["upper_R"][0], out["mid"][0] - root[0]), (out["lower_R"][0], out["end"][0] - out["mid"][0])):
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(-R[:, 2], seg / np.linalg.norm(seg), atol=1e-9)


def test_two_bone_ik_clamps_unreachable_targets_along_the_ray():
    root = np.zeros((2, 3))
    tgt = np.array([[2.0, 0, 0], [0.01, 0, 0]])
    out = S.two_bone_ik(root, tgt, 0.3, 0.25, np.array([[0, 0, -1.0]] * 2), max_flex=2.5)
    assert not out["reached"].any()
    np.testing.assert_allclose(out["end"][0], [0.55, 0, 0], atol=1e-9)  # fully stretched
    assert out["flex"][1] == pytest.approx(2.5, abs=1e-6)  # flexion limit
    with pytest.raises(ValueError, match="target"):
        S.two_bone_ik(root, tgt[:1], 0.3, 0.25, np.zeros((2, 3)))


def _trunk(skel, posture, T=1, yaw=0.3, xy=(1.0, 2.0)):
    return S.pose_trunk(skel, np.tile(xy, (T, 1)), np.full(T, yaw), np.tile(posture, (T, 1)))


@settings(max_examples=40, deadline=None)
@given(st.floats(0.42, 0.95), st.floats(-0.7, 0.7), st.floats(-0.5, 0.4), st.floats(-0.3, 1.0))
def test_arm_ik_reaches_targets_in_front_within_1mm_and_respects_limits(r, az, el, swivel):
    st_ = _trunk(SK, S.posture_stand(SK))
    for side in ("left", "right"):
        sh = st_.joint(f"{side[0]}_shoulder")
        Rh = S.rot_z(np.array([0.3]))[0]
        lat = 0.3 if side == "left" else -0.3
        d = Rh @ np.array([np.cos(el) * np.cos(az + lat * 0.5), np.cos(el) * np.sin(az + lat * 0.5), np.sin(el)])
        tgt = sh + r * SK.arm_length * d
        new = S.solve_arms(
            st_,
            {side: tgt, ("left" if side == "right" else "right"): tgt * 0 + sh + [0, 0, -0.4]},
            {"left": np.array([swivel]), "right": np.array([swivel])},
        )
        info = new.arm_info[side]
        assert np.linalg.norm(new.joint(f"{side[0]}_wrist") - tgt) < 1e-3
        assert S.ARM_LIMITS["elbow_flex_min"] - 1e-9 <= info["flex"][0] <= S.ARM_LIMITS["elbow_flex_max"] + 1e-9
        assert S.ARM_LIMITS["swivel_min"] <= info["swivel"][0] <= S.ARM_LIMITS["swivel_max"]
        assert info["violation"][0] == 0.0
        # bone lengths preserved by FK
        assert np.linalg.norm(new.joint(f"{side[0]}_elbow") - sh) == pytest.approx(SK.upper_arm, abs=1e-9)


def test_arm_ik_swivel_moves_the_elbow_outwards():
    st_ = _trunk(SK, S.posture_stand(SK), T=2, yaw=0.0)
    tgt = st_.joint("r_shoulder") + np.array([0.4, 0.0, -0.1])
    new = S.solve_arms(
        st_,
        {"right": tgt, "left": st_.joint("l_shoulder") + [0, 0, -0.5]},
        {"right": np.array([0.0, 0.9]), "left": np.zeros(2)},
    )
    e = new.joint("r_elbow")
    assert e[1, 1] < e[0, 1] - 0.05  # right arm: outwards is -y
    np.testing.assert_allclose(new.joint("r_wrist"), tgt, atol=1e-6)


def _foot_min_z(state):
    g = S.body_geometry(state)
    idx = [g.capsule_names.index(n) for n in ("l_foot", "r_foot")]
    low = np.minimum(g.capsules_a[:, idx, 2], g.capsules_b[:, idx, 2]) - g.radii[idx]
    return low.min()


@pytest.mark.parametrize("name", ["stand", "bend", "sit", "kneel", "crouch"])
def test_postures_keep_feet_on_or_above_the_floor(name):
    posture = {
        "stand": S.posture_stand(SK),
        "bend": S.posture_bend(SK, 1.0),
        "sit": S.posture_sit(SK, 0.42 + 0.055 * SK.height),
        "kneel": S.posture_kneel(SK, 1.3, 0.6),
        "crouch": S.posture_crouch(SK, 0.8),
    }[name]
    st_ = _trunk(SK, posture)
    assert _foot_min_z(st_) > -1e-3
    # blending from standing stays above the floor too
    w = np.linspace(0, 1, 11)[:, None]
    P = (1 - w) * S.posture_stand(SK) + w * posture
    st2 = S.pose_trunk(SK, np.tile([0.0, 0.0], (11, 1)), np.zeros(11), P)
    assert _foot_min_z(st2) > -1e-3
    if name == "stand":
        assert abs(_foot_min_z(st_)) < 5e-3  # standing on the floor
    if name == "kneel":
        assert st_.joint("l_knee")[0, 2] < 0.1 and st_.joint("r_knee")[0, 2] < 0.1
    if name == "sit":
        assert st_.joint("pelvis")[0, 2] == pytest.approx(0.42 + 0.055 * SK.height)
    if name == "bend":
        stand = _trunk(SK, S.posture_stand(SK))
        assert st_.joint("l_shoulder")[0, 2] < stand.joint("l_shoulder")[0, 2] - 0.3


def test_walking_gait_moves_feet_and_keeps_bone_lengths():
    T = 60
    phase = np.linspace(0, 4 * np.pi, T)
    st_ = S.pose_trunk(SK, np.zeros((T, 2)), np.zeros(T), np.tile(S.posture_stand(SK), (T, 1)), phase, np.ones(T))
    la, ra = st_.joint("l_ankle"), st_.joint("r_ankle")
    assert np.ptp(la[:, 0]) > 0.25 * SK.height and np.ptp(la[:, 2]) > 0.03
    assert np.corrcoef(la[:, 0], ra[:, 0])[0, 1] < -0.5  # legs alternate
    assert _foot_min_z(st_) > -1e-3
    for j, p in enumerate(S.PARENTS):
        if p >= 0:
            d = np.linalg.norm(st_.joints[:, j] - st_.joints[:, p], axis=-1)
            np.testing.assert_allclose(d, np.linalg.norm(SK.offsets[j]), atol=1e-9)


def test_body_geometry_shapes_and_forearm_ends_at_wrist():
    st_ = _trunk(SK, S.posture_bend(SK, 0.4), T=3)
    g = S.body_geometry(st_)
    N, M = len(g.capsule_names), len(g.ellipsoid_names)
    assert g.capsules_a.shape == (3, N, 3) and g.capsules_b.shape == (3, N, 3) and g.radii.shape == (N,)
    assert g.ellipsoid_centres.shape == (3, M, 3) and g.ellipsoid_axes.shape == (3, M, 3, 3)
    assert set(g.ellipsoid_names) == {"head", "chest", "abdomen", "pelvis", "hair", "l_eye", "r_eye", "nose"}
    for s in ("l", "r"):
        k = g.capsule_names.index(f"{s}_forearm")
        np.testing.assert_allclose(g.capsules_b[:, k], st_.joint(f"{s}_wrist"), atol=1e-12)
    assert not any("hand" in n for n in g.capsule_names)
    A = g.ellipsoid_axes
    np.testing.assert_allclose(A @ np.swapaxes(A, -1, -2), np.broadcast_to(np.eye(3), A.shape), atol=1e-9)
    assert np.all(g.radii > 0) and np.all(g.ellipsoid_radii > 0)


def test_chest_cameras_look_forward_down_and_form_a_rigid_rig():
    rng = np.random.default_rng(3)
    T = 8
    P = np.stack([S.posture_bend(SK, f) for f in rng.uniform(0, 1, T)])
    P[:, S.POSTURE_FIELDS["trunk_yaw"]] = rng.uniform(-0.5, 0.5, (T, 1))
    st_ = S.pose_trunk(SK, rng.uniform(0, 5, (T, 2)), rng.uniform(-3, 3, T), P)
    L, R = S.chest_camera_poses(st_)
    rig = S.chest_rig(SK)
    for t in range(T):
        for M in (L[t], R[t]):
            np.testing.assert_allclose(M[:3, :3] @ M[:3, :3].T, np.eye(3), atol=1e-9)
            assert np.linalg.det(M[:3, :3]) == pytest.approx(1.0)
        np.testing.assert_allclose(R[t] @ np.linalg.inv(L[t]), rig, atol=1e-9)
    # baseline ~ 2 x 9 cm; in the chest frame the optical axes point forward and ~15 deg down (the default pitch: the ceiling markers ahead stay in view)
    assert np.linalg.norm(rig[:3, 3]) == pytest.approx(0.18, abs=0.03)
    chest = _trunk(SK, S.posture_stand(SK), yaw=0.0)
    L0, R0 = S.chest_camera_poses(chest)
    for M, sgn in ((L0[0], 1), (R0[0], -1)):
        z = M[2, :3]  # optical axis in world
        assert z[0] > 0.8 and np.degrees(np.arcsin(-z[2])) == pytest.approx(15.0, abs=1.0)
        assert M[1, 2] < -0.8  # the image's y axis (down) points mostly down in the world
        c = -M[:3, :3].T @ M[:3, 3]
        assert sgn * (c - chest.joint("chest")[0])[1] == pytest.approx(0.09, abs=1e-9)
        # the camera centre lies outside the chest ellipsoid (it peeks through the jacket)
        g = S.body_geometry(chest)
        k = g.ellipsoid_names.index("chest")
        loc = g.ellipsoid_axes[0, k].T @ (c - g.ellipsoid_centres[0, k])
        assert np.sum((loc / g.ellipsoid_radii[k]) ** 2) > 1.0
        assert 0.72 * SK.height < c[2] < 0.80 * SK.height  # sternum height


def test_the_head_has_a_face_in_front_and_hair_behind():
    """A person seen from behind must not look like the mirror image of one seen from the
    front: the hair covers the back and top of the head, not the face; eyes and nose stand out of
    the face on the forward side, the left eye on the left."""
    st_ = _trunk(SK, S.posture_stand(SK), yaw=0.0)
    g = S.body_geometry(st_)

    def inside(name, p):
        k = g.ellipsoid_names.index(name)
        loc = g.ellipsoid_axes[0, k].T @ (p - g.ellipsoid_centres[0, k])
        return float(np.sum((loc / g.ellipsoid_radii[k]) ** 2)) < 1.0

    k = g.ellipsoid_names.index("head")
    c, axes, r = g.ellipsoid_centres[0, k], g.ellipsoid_axes[0, k], g.ellipsoid_radii[k]
    forward, left, up = axes[:, 0], axes[:, 1], axes[:, 2]
    assert forward[0] > 0.9 and left[1] > 0.9  # standing at yaw 0: x forward, y left
    face, back, top = c + 0.99 * r[0] * forward, c - 0.99 * r[0] * forward, c + 0.99 * r[2] * up
    assert not inside("hair", face) and inside("hair", back) and inside("hair", top)
    for name, side in (("l_eye", 1), ("r_eye", -1), ("nose", 0)):
        e = g.ellipsoid_centres[0, g.ellipsoid_names.index(name)]
        tip = e + g.ellipsoid_radii[g.ellipsoid_names.index(name)][0] * forward
        assert (e - c) @ forward > 0.8 * r[0] and not inside("head", tip) and not inside("hair", tip), name
        assert np.sign(round(float((e - c) @ left), 6)) == side, name
