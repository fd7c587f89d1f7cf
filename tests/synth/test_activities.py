"""Tests of the scripted activities, the take simulator and the grasp library."""

import numpy as np
import pytest

from reach.geometry.rotations import axis_angle_to_matrix
from reach.synth import grasps as G
from reach.synth.activities import ACTIVITIES, PathPlanner, simulate_take
from reach.synth.activities.gestures import FREE_HAND_LABELS
from reach.synth.people import make_subjects
from reach.synth.rooms import box_contains, make_room
from reach.synth.skeleton import JOINT_INDEX, PARENTS, make_skeleton

SIDES = ("left", "right")


@pytest.fixture(scope="module")
def takes():
    """One pass through all activities in each room, a right- and a left-handed subject."""
    subs = make_subjects(10, seed=1)
    right = next(s for s in subs if s.handedness == "right")
    left = next(s for s in subs if s.handedness == "left")
    out = []
    for layout, sub, seed in ((0, right, 11), (1, left, 12)):
        room = make_room(layout, seed=2)
        m = simulate_take(room, sub, list(ACTIVITIES), fps=30, rng=np.random.default_rng(seed))
        out.append((room, sub, m))
    return out


def _all(takes):
    return [pytest.param(t, id=t[2].room_name) for t in takes]


def test_simulation_is_deterministic_and_seed_dependent():
    room, sub = make_room(0, 0), make_subjects(3, 0)[1]
    a = simulate_take(room, sub, ["wipe_table", "walk"], fps=30, n_frames=300, rng=np.random.default_rng(5))
    b = simulate_take(room, sub, ["wipe_table", "walk"], fps=30, n_frames=300, rng=np.random.default_rng(5))
    c = simulate_take(room, sub, ["wipe_table", "walk"], fps=30, n_frames=300, rng=np.random.default_rng(6))
    np.testing.assert_array_equal(a.body_joints, b.body_joints)
    for s in SIDES:
        for k in ("global_orient", "hand_pose", "wrist"):
            np.testing.assert_array_equal(getattr(a.hands[s], k), getattr(b.hands[s], k))
        np.testing.assert_array_equal(a.hands[s].grasp_label, b.hands[s].grasp_label)
    np.testing.assert_array_equal(a.cam_from_world_left, b.cam_from_world_left)
    for oa, ob in zip(a.objects, b.objects):
        np.testing.assert_array_equal(oa.pose, ob.pose)
    assert a.n_frames == 300
    assert not np.allclose(a.body_joints, c.body_joints)


def test_output_shapes(takes):
    for room, _sub, m in takes:
        T, K = m.n_frames, len(m.joint_names)
        assert m.time.shape == (T,) and np.allclose(np.diff(m.time), 1 / 30)
        assert m.body_joints.shape == (T, K, 3) and m.joint_names[:2] == ("nose", "l_eye")
        assert m.geometry.capsules_a.shape[:2] == (T, len(m.geometry.capsule_names))
        assert m.geometry.ellipsoid_axes.shape[:2] == (T, len(m.geometry.ellipsoid_names))
        assert m.activity.shape == (T,) and m.phase.shape == (T,)
        assert set(m.activity) == set(ACTIVITIES)
        assert m.cam_from_world_left.shape == (T, 4, 4) and m.right_from_left.shape == (4, 4)
        for s in SIDES:
            h = m.hands[s]
            assert h.global_orient.shape == (T, 3) and h.hand_pose.shape == (T, 45) and h.wrist.shape == (T, 3)
            assert h.betas.shape == (10,) and h.grasp_label.shape == (T,) and h.contact.dtype == bool
            np.testing.assert_allclose(h.wrist, m.body_joints[:, JOINT_INDEX[f"{s[0]}_wrist"]])
            assert set(h.grasp_label) <= set(G.GRASP_NAMES)
            assert h.grasp_id.max() < len(G.GRASP_NAMES)
        names = {o.name for o in m.objects}
        assert {p.name for p in room.props} == names
        for o in m.objects:
            assert o.pose.shape == (T, 4, 4) and o.holder.shape == (T,)


@pytest.mark.parametrize("i", [0, 1])
def test_bone_lengths_constant_and_wrists_within_reach(takes, i):
    room, sub, m = takes[i]
    sk = sub.skeleton()
    for j, p in enumerate(PARENTS):
        if p >= 0:
            d = np.linalg.norm(m.body_joints[:, j] - m.body_joints[:, p], axis=-1)
            np.testing.assert_allclose(d, np.linalg.norm(sk.offsets[j]), atol=1e-9)
    for s in SIDES:
        d = np.linalg.norm(m.hands[s].wrist - m.body_joints[:, JOINT_INDEX[f"{s[0]}_shoulder"]], axis=-1)
        assert d.max() <= sk.arm_length + 1e-6


@pytest.mark.parametrize("i", [0, 1])
def test_feet_above_floor_and_body_outside_furniture(takes, i):
    room, sub, m = takes[i]
    g = m.geometry
    for n in ("l_foot", "r_foot"):
        k = g.capsule_names.index(n)
        low = np.minimum(g.capsules_a[:, k, 2], g.capsules_b[:, k, 2]) - g.radii[k]
        assert low.min() > -2e-3
    for n in ("l_toe", "r_toe", "l_ankle", "r_ankle", "l_knee", "r_knee"):
        assert m.body_joints[:, JOINT_INDEX[n], 2].min() > 0.0
    pelvis = m.body_joints[:, JOINT_INDEX["pelvis"]]
    for b in room.boxes:
        assert not box_contains(b, pelvis).any(), b.name
    inside = (pelvis[:, 0] > 0.1) & (pelvis[:, 0] < room.size[0] - 0.1) & (pelvis[:, 1] > 0.1)
    assert inside.all() and (pelvis[:, 1] < room.size[1] - 0.1).all()
    # the swinging fridge door never sweeps through the body
    door = m.object("fridge_door")
    for t in range(0, m.n_frames, 3):
        loc = (pelvis[t] - door.pose[t, :3, 3]) @ door.pose[t, :3, :3]
        assert not np.all(np.abs(loc) <= door.size / 2 + 0.05)


@pytest.mark.parametrize("i", [0, 1])
def test_walking_follows_planned_paths_around_furniture(takes, i):
    room, sub, m = takes[i]
    planner = PathPlanner(room, clearance=0.25)
    k = np.flatnonzero(m.phase == "walk")
    assert len(k) > 100
    runs = np.split(k, np.flatnonzero(np.diff(k) > 1) + 1)
    mid = np.concatenate([r[25:-25] for r in runs if len(r) > 50])  # away from the stand spots
    assert np.mean([planner.is_free(p) for p in m.root_xy[mid]]) > 0.99
    speed = np.linalg.norm(np.diff(m.root_xy, axis=0), axis=1) * 30
    assert speed.max() < 2.0
    assert np.abs(np.diff(np.unwrap(m.heading))).max() * 30 < 6.0  # no instant turns


@pytest.mark.parametrize("i", [0, 1])
def test_hand_poses_within_joint_limits(takes, i):
    room, sub, m = takes[i]
    for s in SIDES:
        a = G.hand_pose_to_anatomical(m.hands[s].hand_pose, s)
        assert np.all(a >= G.JOINT_LIMITS[..., 0] - 1e-9) and np.all(a <= G.JOINT_LIMITS[..., 1] + 1e-9)
        # smooth articulation without jumps; on average a few degrees per frame (the paper's
        # annotations change by ~4 deg per 60 fps frame)
        v = np.degrees(np.abs(np.diff(m.hands[s].hand_pose, axis=0)))
        assert v.max() < 25.0 and v.mean() < 2.0


EXPECTED = {  # phase -> (hand role, grasp)
    "press": ("dom", "remote"),
    "grasp_remote": ("dom", "remote"),
    "wipe": ("dom", "flat"),
    "read": ("both", "book"),
    "fold": ("both", "pinch"),
    "take_cup": ("left", "power"),
    "open_door": ("right", "power"),
    "grasp_book": ("dom", "precision"),
    "look_around": ("both", "relaxed"),
}


def _ways(grasp):
    """A task grasp and its per-person variants."""
    return G.GRASP_VARIANTS.get(grasp, (grasp,))


def _sides(role, sub):
    return {"dom": [sub.dominant], "both": list(SIDES), "left": ["left"], "right": ["right"]}[role]


@pytest.mark.parametrize("i", [0, 1])
def test_grasp_changes_coincide_with_activity_phases(takes, i):
    room, sub, m = takes[i]
    for ph, (role, grasp) in EXPECTED.items():
        k = m.phase == ph
        assert k.any(), ph
        for s in _sides(role, sub):
            lab = m.hands[s].grasp_label[k]
            if grasp == "relaxed":  # a free hand: its gesture stream
                assert np.isin(lab, FREE_HAND_LABELS).all(), (ph, s)
                continue
            # the person's own way of forming the grasp, the same every time
            frac = max(np.mean(lab == v) for v in _ways(grasp))
            # contact phases close the grasp during their first part; hold phases keep it
            assert frac > (0.6 if ph.startswith(("grasp", "take")) else 0.97), (ph, s, frac)
    # while walking with nothing in hand, hands are free: they move through several gestures
    for s in SIDES:
        k = (m.phase == "walk") & ~np.isin(m.activity, ["take_book_read_sofa", "fold_clothes", "fridge_cup"])
        assert np.isin(m.hands[s].grasp_label[k], FREE_HAND_LABELS).all()
        assert len(set(m.hands[s].grasp_label[k])) >= 3
    # the approach pre-shapes the hand (opens it) before the contact grasp
    k = np.flatnonzero(m.phase == "reach_remote")
    assert m.hands[sub.dominant].grasp_label[k[-1]] == "open"


@pytest.mark.parametrize("i", [0, 1])
def test_hand_articulation_is_nearest_to_the_phase_grasp(takes, i):
    """The articulation itself (not only the label) carries the grasp: the nearest template
    of the output hand_pose is the expected grasp in contact/hold phases."""
    room, sub, m = takes[i]
    L = sub.hand_length_m
    templates = [(n, G.grasp_anatomical(n, None, L)) for n in G.GRASP_NAMES if n != "power"]
    templates += [("power", G.grasp_anatomical("power", D, L)) for D in (0.024, 0.08)]
    templates += [("remote", G.grasp_anatomical("remote", p, L)) for p in (0.5, 1.0)]  # thumb pressing
    names = np.array([n for n, _ in templates])
    for ph, (role, grasp) in EXPECTED.items():
        if ph.startswith(("grasp", "take")) or grasp == "relaxed":
            continue
        k = m.phase == ph
        for s in _sides(role, sub):
            a = G.hand_pose_to_anatomical(m.hands[s].hand_pose[k], s)
            d = np.stack([np.linalg.norm((a - g).reshape(len(a), -1), axis=1) for _, g in templates])
            nearest = names[np.argmin(d, axis=0)]
            assert np.mean(nearest == m.hands[s].grasp_label[k]) > 0.9, (ph, s)
            assert np.isin(nearest, _ways(grasp)).mean() > 0.9, (ph, s)


def test_thumb_presses_while_changing_channel(takes):
    for _room, sub, m in takes:
        k = m.phase == "press"
        a = G.hand_pose_to_anatomical(m.hands[sub.dominant].hand_pose[k], sub.dominant)
        ip = a[:, 14, 0]  # thumb IP flexion
        assert np.ptp(ip) > 0.3
        peaks = np.sum((ip[1:-1] > ip[:-2]) & (ip[1:-1] >= ip[2:]) & (ip[1:-1] > ip.min() + 0.25))
        assert 2 <= peaks <= 6


@pytest.mark.parametrize("i", [0, 1])
def test_hands_reach_the_furniture_targets_in_contact_phases(takes, i):
    room, sub, m = takes[i]
    n_checked = 0
    for s in SIDES:
        h = m.hands[s]
        ok = ~np.isnan(h.target_wrist[:, 0])
        assert np.all(h.contact[ok])
        err = np.linalg.norm(h.wrist[ok] - h.target_wrist[ok], axis=1)
        assert err.max() < 0.025, (s, err.max())
        d = np.linalg.norm(h.contact_point[ok] - h.wrist[ok], axis=1)
        assert d.max() < h.hand_length
        n_checked += ok.sum()
    assert n_checked > 200
    # wiping: the palm goes round on the table top, palm down
    d = sub.dominant
    k = m.phase == "wipe"
    table = room.of_kind("dining_table")[0]
    top = table.targets["wipe_area"].position[2]
    cp = m.hands[d].contact_point[k]
    np.testing.assert_allclose(cp[:, 2], top + 0.016, atol=1e-9)
    R = axis_angle_to_matrix(m.hands[d].global_orient[k])
    dorsal = G.hand_to_world(R, d, np.array([0, 1.0, 0]))
    assert np.mean(dorsal[:, 2] > 0.85) > 0.95
    assert np.ptp(cp[:, 0]) > 0.1 and np.ptp(cp[:, 1]) > 0.1  # circles
    # pointing the remote at the TV
    k = np.flatnonzero(m.phase == "press")
    screen = room.of_kind("tv")[0].targets["screen"].position
    R = axis_angle_to_matrix(m.hands[d].global_orient[k])
    distal = G.hand_to_world(R, d, np.array([1.0, 0, 0]))
    to_tv = screen - m.hands[d].wrist[k]
    to_tv /= np.linalg.norm(to_tv, axis=1, keepdims=True)
    assert np.mean(np.sum(distal * to_tv, 1) > 0.8) > 0.9


@pytest.mark.parametrize("i", [0, 1])
def test_wrists_stay_in_a_natural_range(takes, i):
    room, sub, m = takes[i]
    for s in SIDES:
        R = axis_angle_to_matrix(m.hands[s].global_orient)
        distal = G.hand_to_world(R, s, np.array([1.0, 0, 0]))
        fa = m.body_joints[:, JOINT_INDEX[f"{s[0]}_wrist"]] - m.body_joints[:, JOINT_INDEX[f"{s[0]}_elbow"]]
        fa /= np.linalg.norm(fa, axis=1, keepdims=True)
        ang = np.degrees(np.arccos(np.clip(np.sum(distal * fa, 1), -1, 1)))
        assert ang.max() <= 75.0 + 1e-6
        assert np.median(ang) < 35.0


@pytest.mark.parametrize("i", [0, 1])
def test_objects_follow_the_holding_hand_and_rest_otherwise(takes, i):
    room, sub, m = takes[i]
    Tw = {}
    for s in SIDES:
        h = m.hands[s]
        T = np.zeros((m.n_frames, 4, 4))
        T[:, :3, :3] = axis_angle_to_matrix(h.global_orient)
        T[:, :3, 3] = h.wrist
        T[:, 3, 3] = 1
        Tw[s] = T
    held_any = 0
    for o in m.objects:
        for s in SIDES:
            k = np.flatnonzero(o.holder == s)
            if len(k) == 0:
                continue
            held_any += 1
            for run in np.split(k, np.flatnonzero(np.diff(k) > 1) + 1):
                rel = np.linalg.inv(Tw[s][run]) @ o.pose[run]
                np.testing.assert_allclose(rel, np.broadcast_to(rel[0], rel.shape), atol=1e-6)
                assert m.hands[s].contact[run].all()
        if o.kind in ("door", "handle", "garment_flap"):
            continue
        free = np.flatnonzero(o.holder[1:] == "") + 1
        free = free[o.holder[free - 1] == ""]
        np.testing.assert_allclose(o.pose[free], o.pose[free - 1], atol=1e-12)
    assert held_any >= 5
    # objects moved by the activities come to rest where they were put
    cup = [o for o in m.objects if o.kind == "cup" and (o.holder != "").any()][0]
    table = room.of_kind("dining_table")[0]
    assert cup.pose[-1, 2, 3] == pytest.approx(table.targets["cup_place"].position[2] + 0.05, abs=0.01)
    door = m.object("fridge_door")
    np.testing.assert_allclose(door.pose[-1], door.pose[0], atol=1e-9)
    assert np.ptp(door.pose[:, 0, 3]) > 0.2  # it did swing


def _visible_markers(room, cam_from_world, half_fov=np.deg2rad(87.5)):
    X = np.stack([mk.centre for mk in room.markers])
    Xc = np.einsum("tij,nj->tni", cam_from_world[:, :3, :3], X) + cam_from_world[:, None, :3, 3]
    ang = np.arccos(np.clip(Xc[..., 2] / np.linalg.norm(Xc, axis=-1), -1, 1))
    return (ang < half_fov).sum(axis=1)


@pytest.mark.parametrize("i", [0, 1])
def test_chest_cameras_see_ceiling_markers_except_when_bending(takes, i):
    room, sub, m = takes[i]
    rig = m.right_from_left
    np.testing.assert_allclose(
        m.cam_from_world_right @ np.linalg.inv(m.cam_from_world_left),
        np.broadcast_to(rig, (m.n_frames, 4, 4)),
        atol=1e-9,
    )
    vis = _visible_markers(room, m.cam_from_world_left)
    walk, fold = m.phase == "walk", m.phase == "fold"
    assert vis[walk].mean() > 5
    assert vis[fold].mean() < 0.5 * vis[walk].mean()
    assert (vis[fold] <= 2).mean() > 0.5  # markers disappear for a stretch
    # the hands in front of the chest are in the chest cameras' view while working
    for ph in ("wipe", "press", "read"):
        k = m.phase == ph
        w = m.hands[sub.dominant].wrist[k]
        Xc = np.einsum("tij,tj->ti", m.cam_from_world_left[k, :3, :3], w) + m.cam_from_world_left[k, :3, 3]
        ang = np.degrees(np.arccos(Xc[:, 2] / np.linalg.norm(Xc, axis=1)))
        assert np.median(ang) < 80.0, ph


def test_a_sixty_second_take_of_every_activity_simulates():
    """Its speed (target < 2 s) is measured by bench/bench_synth.py, not here: a timed unit test
    failed under load (2.7 s with two pipelines running beside it)."""
    room, sub = make_room(1, 0), make_subjects(2, 9)[0]
    m = simulate_take(room, sub, list(ACTIVITIES), fps=30, duration_s=60.0, rng=np.random.default_rng(0))
    assert m.n_frames == 1800
    assert np.isfinite(m.hands[sub.dominant].wrist).all()


def test_simulate_take_validates_arguments():
    room, sub = make_room(0, 0), make_subjects(1, 0)[0]
    with pytest.raises(ValueError, match="activity_names"):
        simulate_take(room, sub, ["dance"])
    with pytest.raises(ValueError, match="activity_names"):
        simulate_take(room, sub, [])
    with pytest.raises(ValueError, match="fps"):
        simulate_take(room, sub, ["walk"], fps=0)
    with pytest.raises(ValueError, match="not both"):
        simulate_take(room, sub, ["walk"], duration_s=3, n_frames=10)
    m = simulate_take(room, sub, "walk", fps=10, duration_s=5.0, rng=np.random.default_rng(1))
    assert m.n_frames == 50 and set(m.activity) == {"walk"}


# --------------------------------------------------------------------------------------------
# grasp library and hand-frame convention
# --------------------------------------------------------------------------------------------


def test_mano_axes_match_the_mano_rest_hand():
    J = G._REST_RIGHT
    distal = J[4] - J[0]
    distal /= np.linalg.norm(distal)
    assert distal @ G.MANO_AXES["right"][:, 0] > 0.99  # wrist -> middle MCP along -x
    assert (J[13] - J[7]) @ G.MANO_AXES["right"][:, 2] > 0.05  # thumb on +z, pinky on -z
    # flexing the index MCP about its flex axis moves the fingertip to the palm side (-y)
    f = G.anatomical_bases("right")[0, 0]
    tip = J[3] - J[1]
    moved = axis_angle_to_matrix(0.8 * f) @ tip
    assert moved @ G.MANO_AXES["right"][:, 1] < tip @ G.MANO_AXES["right"][:, 1] - 0.01
    # MANO_LEFT is the x-mirror of MANO_RIGHT
    np.testing.assert_allclose(G.MANO_AXES["left"], np.diag([-1.0, 1, 1]) @ G.MANO_AXES["right"])


def test_anatomical_round_trip_and_left_mirror():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.4, (5, 15, 3))
    for s in SIDES:
        B = G.anatomical_bases(s)
        np.testing.assert_allclose(np.einsum("jkc,jlc->jkl", B, B), np.broadcast_to(np.eye(3), (15, 3, 3)), atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(B), 1.0)
        np.testing.assert_allclose(G.hand_pose_to_anatomical(G.anatomical_to_hand_pose(a, s), s), a, atol=1e-12)
    right = G.anatomical_to_hand_pose(a, "right").reshape(5, 15, 3)
    left = G.anatomical_to_hand_pose(a, "left").reshape(5, 15, 3)
    np.testing.assert_allclose(left, right * [1, -1, -1], atol=1e-12)  # M R M, M = diag(-1, 1, 1)
    with pytest.raises(ValueError, match="side"):
        G.anatomical_bases("middle")
    with pytest.raises(ValueError, match="hand_pose"):
        G.hand_pose_to_anatomical(np.zeros(44), "left")


def test_grasp_templates_within_limits_and_ordered():
    for n in G.GRASP_NAMES:
        g = G.grasp_anatomical(n)
        assert g.shape == (15, 3)
        assert np.all(g >= G.JOINT_LIMITS[..., 0]) and np.all(g <= G.JOINT_LIMITS[..., 1])
    thin, thick = G.grasp_anatomical("power", 0.025), G.grasp_anatomical("power", 0.09)
    assert thin[:12, 0].sum() > thick[:12, 0].sum() + 2.0  # thinner handles curl the fingers more
    fl = G.grasp_anatomical("flat")
    assert np.abs(fl[:12, 0]).max() < 0.1
    pt = G.grasp_anatomical("point")
    assert pt[0:3, 0].max() < 0.1 and pt[3:12, 0].min() > 0.8  # index out, others curled
    assert G.grasp_anatomical("remote", 1.0)[14, 0] > G.grasp_anatomical("remote", 0.0)[14, 0] + 0.3
    with pytest.raises(ValueError, match="name"):
        G.grasp_anatomical("jazz_hands")


def test_hand_rotation_puts_fingers_and_palm_where_asked():
    rng = np.random.default_rng(2)
    for s in SIDES:
        d = rng.normal(size=(20, 3))
        v = rng.normal(size=(20, 3))
        R = G.hand_rotation(s, d, v)
        np.testing.assert_allclose(np.linalg.det(R), 1.0)
        dw = G.hand_to_world(R, s, np.array([1.0, 0, 0]))
        np.testing.assert_allclose(dw, d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-12)
        dorsal = G.hand_to_world(R, s, np.array([0, 1.0, 0]))
        assert np.all(np.sum(dorsal * v, 1) < 0)  # palm faces v
        # anatomical handedness: right hand distal x radial = dorsal, left = volar
        radial = G.hand_to_world(R, s, np.array([0, 0, 1.0]))
        c = np.cross(dw, radial)
        np.testing.assert_allclose(c, dorsal if s == "right" else -dorsal, atol=1e-12)


def test_convert_to_frame_keeps_world_directions():
    """A layer whose canonical right hand points its fingers along +x with the back of the hand
    +y (thumb -z): converting must give the same world finger/palm directions and the same
    world joint rotations."""
    rng = np.random.default_rng(4)
    target = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]]).T  # columns distal, dorsal, radial
    for s in SIDES:
        tgt = target if s == "right" else np.diag([-1.0, 1, 1]) @ target  # the layer's left mirrors x
        go = rng.normal(size=(6, 3))
        hp = rng.normal(0, 0.3, (6, 45))
        go_b, hp_b = G.convert_to_frame(go, hp, s, tgt)
        Rm, Rb = axis_angle_to_matrix(go), axis_angle_to_matrix(go_b)
        np.testing.assert_allclose(Rm @ G.MANO_AXES[s], Rb @ tgt, atol=1e-9)
        C = G.MANO_AXES[s] @ tgt.T
        loc_m = axis_angle_to_matrix(hp.reshape(6, 15, 3))
        loc_b = axis_angle_to_matrix(hp_b.reshape(6, 15, 3))
        np.testing.assert_allclose(C @ loc_b @ C.T, loc_m, atol=1e-9)
    with pytest.raises(ValueError, match="target_axes"):
        G.convert_to_frame(go, hp, "right", np.diag([1.0, 1, 1]) * [1, 1, -1] @ np.eye(3) * 2)


def test_skeleton_hand_length_scale_is_consistent():
    sub = make_subjects(5, 0)[2]
    sk = make_skeleton(sub.height_m)
    assert abs(sub.hand_length_m - 0.108 * sk.height) < 0.015


def test_active_window_records_the_stretch_with_the_most_finger_motion():
    """A short take of a long activity: ``window="start"`` records its beginning (the walk to the
    wardrobe), ``"active"`` the stretch of the same simulation where the fingers move most."""
    room, sub = make_room(0, 0), make_subjects(2, 0)[1]
    fps, T = 30, 150
    whole = simulate_take(room, sub, ["fold_clothes"], fps=fps, rng=np.random.default_rng(3))
    start = simulate_take(room, sub, ["fold_clothes"], fps=fps, n_frames=T, rng=np.random.default_rng(3))
    active = simulate_take(
        room, sub, ["fold_clothes"], fps=fps, n_frames=T, rng=np.random.default_rng(3), window="active"
    )
    assert len(whole.time) > 2 * T and len(active.time) == len(start.time) == T
    assert np.array_equal(start.body_joints, whole.body_joints[:T])
    # the active take is one contiguous stretch of the whole simulation
    err = [np.abs(whole.body_joints[s : s + T] - active.body_joints).max() for s in range(len(whole.time) - T + 1)]
    s0 = int(np.argmin(err))
    assert err[s0] < 1e-9 and s0 > 0
    assert np.array_equal(active.hands["right"].wrist, whole.hands["right"].wrist[s0 : s0 + T])
    assert np.allclose(active.time, np.arange(T) / fps)

    def motion(m):
        return sum(np.abs(np.diff(m.hands[s].hand_pose, axis=0)).sum() for s in ("left", "right"))

    best = max(
        sum(np.abs(np.diff(whole.hands[s].hand_pose[a : a + T], axis=0)).sum() for s in ("left", "right"))
        for a in range(0, len(whole.time) - T + 1, 5)
    )
    # the window is chosen on the noise-free articulation: within the finger noise of the best
    assert motion(active) > max(motion(start), 0.85 * best), (motion(active), motion(start), best)
    with pytest.raises(ValueError, match="window"):
        simulate_take(room, sub, ["walk"], fps=fps, n_frames=10, window="middle")
