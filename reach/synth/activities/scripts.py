"""The six scripted activities (:data:`ACTIVITIES`): each ``_act_*`` appends its phases to a
:class:`~reach.synth.activities.builder._Builder` and returns False where the room or the
props left to use do not allow it (:data:`_ACTS` maps the names to the scripts).

Activities and their phases (each starts with 'turn'/'walk' to its place):

* ``take_book_read_sofa``: reach_book, grasp_book (precision pinch), pull_book, walk, sit_down,
  open_book, read (both hands 'book'), close_book, place_book, release_book, stand_up
* ``wipe_table``: reach_cloth, grasp_cloth, wipe (flat hand circling, other hand resting flat),
  release_cloth, settle
* ``change_channel``: reach_remote (bend), grasp_remote, lift_remote, turn_to_tv, point_remote,
  press (thumb presses), lower_remote, turn_back, put_remote, release_remote, settle
* ``fold_clothes``: kneel_down, reach_garment, pinch_edge, fold (bimanual pinch), release_edge,
  smooth (flat hands), grasp_garment, hold_garment, stand_up, walk, place_garment (wardrobe),
  release_garment, settle
* ``fridge_cup``: reach_handle, grasp_handle (power), open_door, release_handle (the door swings
  on), step_in, reach_cup, take_cup (power), retract_cup, step_to_door, reach_door, close_door
  (pulling the door edge while stepping aside), release_door (it swings shut), walk, place_cup,
  release_cup, settle
* ``walk``: walk, look_around (relaxed hands, arm swing)
"""

from __future__ import annotations

import numpy as np

from reach.synth import grasps as G
from reach.synth.activities.builder import SIDES, _Builder, _HandSpec, _ObjSpec
from reach.synth.activities.transforms import _T, _inv, _rot_axis, _unit, _wrap, min_jerk
from reach.synth.rooms import yaw_matrix
from reach.synth.skeleton import POSTURE_FIELDS, posture_sit, posture_stand, rot_z

#: Activity names accepted by :func:`~reach.synth.activities.simulate_take`.
ACTIVITIES: tuple[str, ...] = (
    "take_book_read_sofa", "wipe_table", "change_channel", "fold_clothes", "fridge_cup", "walk",
)  # fmt: skip


def _act_take_book(b: _Builder) -> bool:
    A = "take_book_read_sofa"
    books = b.free_prop("book")
    if not books:
        return False
    name = books[int(b.rng.integers(len(books)))]
    b.used.add(name)
    dom, non = b.dom, b.non
    T = b.prop_pose[name]
    size = b.props[name].size
    Rb, cb = T[:3, :3], T[:3, 3]
    front = Rb[:, 1]
    grip = cb + Rb @ np.array([0.0, size[1] / 2 - 0.035, 0.03])
    # pinch across the thickness near the spine: fingers into the shelf beside the book,
    # palm facing the book's side, thumb up
    cands = [G.hand_rotation(dom, -front, sg * Rb[:, 0]) for sg in (1.0, -1.0)]
    Rh = max(cands, key=lambda R: G.hand_to_world(R, dom, np.array([0, 0, 1.0]))[2])
    spec = b.world(dom, grip, Rh, "precision", swivel=0.25)
    yaw = b.heading_to(cb + front, cb)
    sgn = 1.0 if dom == "right" else -1.0
    base = cb[:2] + front[:2] * 0.62
    for _ in range(2):  # reach, then turn the hand about the palm normal to suit the forearm
        xy, post, _ = b.solve_reach(
            base, yaw, [(dom, spec.wrist)], kind="bend", shifts=np.linspace(0, 0.3, 7), lateral=sgn * 0.14
        )
        spec = b.comfort_spec(spec, dom, Rb[:, 0], 0.9, xy, yaw, post)
    post = b.look(post, xy, yaw, grip)
    b.walk_to(A, xy, yaw)
    b.phase(
        A,
        "reach_book",
        b.dur(1.1),
        root=lambda n: b._root_blend(n, posture=post, f=(0.0, 0.8)),
        hands={dom: spec},
        grasps={dom: ("open", None)},
        grasp_blend={dom: (0.3, 0.9)},
        contact={dom: False},
    )
    b.phase(
        A,
        "grasp_book",
        b.dur(0.5),
        hands={dom: spec},
        hand_blend={dom: (0, 0)},
        grasps={dom: ("precision", None)},
        grasp_blend={dom: (0.0, 0.6)},
        contact={dom: True},
    )
    b.attach(name, dom, spec)
    carry = b.carry(dom, height=0.11, fwd=0.17, lat=0.10)
    b.phase(
        A,
        "pull_book",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=posture_stand(b.skel), f=(0.2, 1.0)),
        hands={dom: carry},
    )
    # walk to the sofa
    sofa = b.room.of_kind("sofa")[0]
    seats = [t for t in sofa.targets.values() if t.kind == "seat"]
    seat = seats[int(b.rng.integers(len(seats)))]
    fwd = np.array([np.cos(seat.yaw), np.sin(seat.yaw)])
    root = seat.position[:2] + fwd * (0.96 * b.skel.thigh + 0.02 * b.H)
    b.walk_to(A, root, seat.yaw)
    sit = posture_sit(b.skel, seat.position[2] + 0.055 * b.H, lean=-0.08)
    b.phase(A, "sit_down", b.dur(1.5), root=lambda n: b._root_blend(n, posture=sit))
    # open and read
    s_d = 1.0 if dom == "left" else -1.0
    H = b.H
    sit_read = sit.copy()
    sit_read[POSTURE_FIELDS["trunk_pitch"]] = 0.12
    sit_read[POSTURE_FIELDS["head_pitch"]] = 0.45
    # the book in front of the chest, covers facing the eyes, spine on the dominant side
    beta = np.deg2rad(55.0)
    xb = np.array([-np.cos(beta), 0.0, np.sin(beta)])
    yb = np.array([0.0, s_d, 0.0])
    Rb_read = np.stack([xb, yb, np.cross(xb, yb)], axis=1)
    Tb_read = _T(Rb_read, np.array([0.17 * H, 0.0, -0.09 * H]))  # chest-anchored heading frame
    Tw_read = Tb_read @ _inv(b.obj[name].T_wrist_obj)
    read_pose = _HandSpec("anchor", wrist=Tw_read[:3, 3], R=Tw_read[:3, :3], anchor="chest", swivel=0.1)
    # turn the book in its plane (about the cover normal) to suit the holding wrist
    st_r = b.trunk_at(b.xy, b.yaw, sit_read)
    Rh_r = rot_z(np.array(b.yaw))
    o_r = st_r.joint("chest")[0]
    cb_w = o_r + Rh_r @ Tb_read[:3, 3]
    Rw_, ww_ = b.comfort(
        dom, Rh_r @ read_pose.R, o_r + Rh_r @ read_pose.wrist, cb_w, Rh_r @ xb, 1.0, b.xy, b.yaw, sit_read, 0.1
    )
    read_pose = _HandSpec("anchor", wrist=Rh_r.T @ (ww_ - o_r), R=Rh_r.T @ Rw_, anchor="chest", swivel=0.1)
    bd = size[1]
    grip_o = np.array([0.0, -bd / 2 + 0.025, 0.0])  # the fore-edge, gripped by the other hand
    other = b.on_object(non, name, grip_o, (0, 0, 1.0), (0, 1.0, 0), "book", swivel=0.1)
    T_dom = _T(Rh_r @ read_pose.R, st_r.joint("chest")[0] + Rh_r @ read_pose.wrist)
    T_book = T_dom @ b.obj[name].T_wrist_obj
    Tw = T_book @ other.T_obj_wrist
    Rn_, wn_ = b.comfort(
        non,
        Tw[:3, :3],
        Tw[:3, 3],
        T_book[:3, :3] @ grip_o + T_book[:3, 3],
        T_book[:3, 1],
        1.3,
        b.xy,
        b.yaw,
        sit_read,
        0.1,
    )
    other = _HandSpec("object", obj=name, T_obj_wrist=_inv(T_book) @ _T(Rn_, wn_), swivel=0.1)
    b.phase(
        A,
        "open_book",
        b.dur(1.2),
        root=lambda n: b._root_blend(n, posture=sit_read),
        hands={dom: read_pose, non: other},
        hand_blend={non: (0.15, 1.0)},
        grasps={dom: ("book", None), non: ("book", None)},
        grasp_blend={non: (0.4, 1.0), dom: (0.2, 0.8)},
        contact={non: False},
    )
    amp = np.array([0.012, 0.01, 0.015]) * H / 1.7
    freq = b.rng.uniform(0.15, 0.3, 3)
    ph0 = b.rng.uniform(0, 2 * np.pi, 3)
    base_local = read_pose.wrist.copy()

    def sway(tau):
        return base_local + amp * np.sin(2 * np.pi * freq * tau[:, None] + ph0)

    read_sway = _HandSpec("anchor", wrist=base_local, R=read_pose.R, anchor="chest", swivel=0.1, fn=sway)
    b.phase(
        A,
        "read",
        b.dur(float(b.rng.uniform(5.0, 9.0)), 0.05),
        hands={dom: read_sway},
        hand_blend={dom: (0, 0)},
        contact={non: True},
    )
    s_n = 1.0 if non == "left" else -1.0
    lap = b.anchor(non, (0.15 * H, s_n * 0.075 * H, 0.035 * H), (1.0, 0, -0.2), (0, 0, -1.0), swivel=0.1)
    lap = b.comfort_spec(lap, non, (0, 0, -1.0), 1.0, b.xy, b.yaw, sit)
    b.phase(
        A,
        "close_book",
        b.dur(0.9),
        hands={non: lap},
        grasps={non: ("relaxed", None)},
        grasp_blend={non: (0.0, 0.5)},
        contact={non: False},
    )
    # put the book on the seat beside, lying flat (cover down), turned to suit the wrist
    side_dir = np.array([-np.sin(seat.yaw), np.cos(seat.yaw)]) * s_d
    lean = sit.copy()
    lean[POSTURE_FIELDS["trunk_yaw"]] = s_d * 0.4
    lean[POSTURE_FIELDS["trunk_pitch"]] = 0.35
    best = None
    spots = [np.r_[seat.position[:2] + side_dir * lat, seat.position[2]] for lat in (0.3, 0.38, 0.46)]
    for bx in sofa.boxes:  # the armrest on the dominant side, if there is one
        if (
            "_arm_" in bx.name
            and np.dot(bx.centre[:2] - seat.position[:2], side_dir) > 0
            and np.linalg.norm(bx.centre[:2] - seat.position[:2]) < 0.7
        ):
            spots.append(np.r_[bx.centre[:2] + 0.05 * fwd, bx.centre[2] + bx.size[2] / 2])
    for p0 in spots:
        for flip in (1.0, -1.0):  # book x (cover normal) up or down
            Rp = yaw_matrix(seat.yaw) @ np.array([[0, 0, flip], [0, 1.0, 0], [-flip, 0, 0]]).T
            p = p0 + np.array([0, 0, size[0] / 2 + 0.002])
            sp, Tp = b.comfort_place(name, dom, _T(Rp, p), b.xy, b.yaw, lean)
            ang, reach = b.wrist_angle(dom, sp.R, sp.wrist, b.xy, b.yaw, lean, sp.swivel)
            cost = ang + 5 * max(reach - 0.9, 0)
            if best is None or cost < best[0]:
                best = (cost, sp, Tp)
    _, place, Tp = best
    b.phase(
        A,
        "place_book",
        b.dur(1.1),
        root=lambda n: b._root_blend(n, posture=lean),
        hands={dom: place},
        contact={dom: True},
    )
    b.detach(name, Tp)
    b.phase(
        A,
        "release_book",
        b.dur(0.5),
        hands={dom: b.relaxed()},
        grasps={dom: ("relaxed", None)},
        contact={dom: False},
        root=lambda n: b._root_blend(n, posture=sit),
    )
    b.phase(
        A,
        "stand_up",
        b.dur(1.5),
        root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)),
        hands={non: b.relaxed()},
    )
    return True


def _act_wipe(b: _Builder) -> bool:
    A = "wipe_table"
    table = b.room.of_kind("dining_table")[0]
    if "cloth" not in b.props:
        return False
    dom, non = b.dom, b.non
    area = table.targets["wipe_area"]
    Tc = b.prop_pose["cloth"]
    cloth_c = Tc[:3, 3]
    top_z = area.position[2]
    yaw = table.targets["stand"].yaw
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    left = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    palm_z = top_z + 0.012 + 0.004
    r = float(b.rng.uniform(0.07, 0.12))
    period = float(b.rng.uniform(1.0, 1.4)) * b.subject.tempo
    direction = 1.0 if b.rng.random() < 0.5 else -1.0
    drift = float(b.rng.uniform(-0.04, 0.04))
    duration = b.dur(float(b.rng.uniform(4.0, 7.0)), 0.05)
    # keep the wiping inside the area: centre one radius from the cloth, towards the area centre
    to_c = area.position[:2] - cloth_c[:2]
    u = to_c / max(np.linalg.norm(to_c), 1e-6)
    centre0 = np.r_[cloth_c[:2] + u * r, palm_z]
    ext = area.extent
    loc = (centre0 - area.position) @ np.c_[left, fwd, [0, 0, 1.0]]
    loc[0] = np.clip(loc[0], -ext[0] + r, ext[0] - r)
    loc[1] = np.clip(loc[1], -ext[1] + r * 0.5, ext[1] - r * 0.5)
    centre0 = area.position + loc[0] * left + loc[1] * fwd
    centre0[2] = palm_z
    phi0 = float(np.arctan2(*(cloth_c[:2] - centre0[:2])[::-1]))
    start = centre0 + r * np.array([np.cos(phi0), np.sin(phi0), 0.0])
    Rflat = G.hand_rotation(dom, fwd + 0.0 * left, [0, 0, -1.0])

    def wipe_pts(tau):
        ph = phi0 + direction * 2 * np.pi * tau / period
        c = centre0 + drift * tau[:, None] * left
        ramp = min_jerk(tau / 0.5)[:, None]
        p = c + r * np.stack([np.cos(ph), np.sin(ph), np.zeros_like(ph)], -1)
        return start + ramp * (p - start)

    def wipe_fn(tau):
        p = wipe_pts(tau)
        wig = 0.15 * np.sin(2 * np.pi * tau / period)
        R = rot_z(wig) @ Rflat
        off = G.hand_to_world(R, dom, G.grip_offset("flat", b.L))
        return p - off, R, p

    grasp_spec = b.world(dom, start, Rflat, "flat", swivel=0.5)
    s_n = 1.0 if non == "left" else -1.0
    s_d = -s_n
    edge = table.targets["stand"].position + 0.4 * fwd  # middle of the near table edge
    lat_c = float(np.dot(centre0 - edge, left))
    person_lat = lat_c - s_d * 0.09 * b.H  # dominant shoulder in line with the circle
    base = edge[:2] + person_lat * left[:2] - 0.30 * fwd[:2]
    rest_p = edge + (person_lat + s_n * 0.24) * left + 0.14 * fwd
    rest_p[2] = top_z + 0.002
    Rn = G.hand_rotation(non, fwd - 0.3 * s_n * left, [0, 0, -1.0])
    rest = b.world(non, rest_p, Rn, "flat", swivel=0.4)
    samples = np.linspace(0, duration, 24)
    up = np.array([0, 0, 1.0])
    for it in range(2):
        wr, _, _ = wipe_fn(samples)
        reqs = [(dom, w) for w in wr] + [(non, rest.wrist), (dom, grasp_spec.wrist)]
        xy, post, _ = b.solve_reach(
            base, yaw, reqs, kind="bend", shifts=np.linspace(0, 0.12, 4), pitch_range=(0.0, 0.7)
        )
        if it == 0:  # turn both flat hands about the vertical to suit the forearms
            grasp_spec = b.comfort_spec(grasp_spec, dom, up, 0.8, xy, yaw, post)
            Rflat = grasp_spec.R
            rest = b.comfort_spec(rest, non, up, 0.8, xy, yaw, post)
    post = b.look(post, xy, yaw, centre0)
    b.walk_to(A, xy, yaw)
    b.phase(
        A,
        "reach_cloth",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=post, f=(0, 0.8)),
        hands={dom: grasp_spec, non: rest},
        hand_blend={non: (0.2, 1.0)},
        grasps={dom: ("open", None), non: ("flat", None)},
        grasp_blend={dom: (0.3, 0.9), non: (0.4, 1.0)},
        contact={dom: False, non: False},
    )
    b.phase(
        A,
        "grasp_cloth",
        b.dur(0.4),
        hand_blend={dom: (0, 0), non: (0, 0)},
        grasps={dom: ("flat", None)},
        grasp_blend={dom: (0.0, 0.7)},
        contact={dom: True, non: True},
    )
    b.attach("cloth", dom, grasp_spec)
    wipe = _HandSpec("path", fn=wipe_fn, swivel=0.5)
    b.phase(A, "wipe", duration, hands={dom: wipe}, hand_blend={dom: (0, 0)})
    w_end, R_end, _ = wipe_fn(np.array([b.phases[-1].n / b.fps]))
    end_spec = _HandSpec("world", wrist=w_end[0], R=R_end[0])
    b.detach("cloth", b.held_pose("cloth", end_spec))
    lift = _HandSpec("world", wrist=w_end[0] + np.array([0, 0, 0.08]), R=R_end[0], swivel=0.4)
    b.phase(A, "release_cloth", b.dur(0.6), hands={dom: lift}, grasps={dom: ("relaxed", None)}, contact={dom: False})
    b.settle(A, 1.0)
    return True


def _act_channel(b: _Builder) -> bool:
    A = "change_channel"
    if "remote" not in b.props:
        return False
    dom = b.dom
    table = b.room.of_kind("low_table")[0]
    tv = b.room.of_kind("tv")[0].targets["screen"]
    Tr = b.prop_pose["remote"]
    Rr, cr = Tr[:3, :3], Tr[:3, 3]
    # stand at one of the table's four sides, the free one nearest to the person
    Rt = yaw_matrix(table.yaw)
    cands = []
    for lx, ly, d in (
        (1, 0, table.size[0] / 2),
        (-1, 0, table.size[0] / 2),
        (0, 1, table.size[1] / 2),
        (0, -1, table.size[1] / 2),
    ):
        n = Rt @ np.array([lx, ly, 0.0])
        p = table.centre[:2] + n[:2] * (d + 0.45)
        if b.planner.is_free(p) or b.planner.is_free(p + n[:2] * 0.15):
            inset = d - float(np.dot(cr[:2] - table.centre[:2], n[:2]))  # remote to this edge
            cands.append((inset + 0.1 * np.linalg.norm(p - b.xy), p, n))
    if not cands:
        return False
    cands.sort(key=lambda c: c[0])
    _, p0, n = cands[0]
    yaw = b.heading_to(p0, cr)
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    axis = Rr[:, 1] if np.dot(Rr[:, 1], fwd) >= 0 else -Rr[:, 1]
    Rh = G.hand_rotation(dom, axis - 0.35 * np.array([0, 0, 1.0]), [0, 0, -1.0])
    grip = cr + np.array([0, 0, 0.011])
    spec = b.world(dom, grip, Rh, "remote", swivel=0.35)
    for it in range(2):
        xy, post, _ = b.solve_reach(
            p0,
            yaw,
            [(dom, spec.wrist)],
            kind="bend",
            shifts=np.linspace(0, 0.4, 9),
            lateral=(0.12 if dom == "right" else -0.12),
        )
        if it == 0:
            spec = b.comfort_spec(spec, dom, np.array([0, 0, 1.0]), 0.6, xy, yaw, post)
    post = b.look(post, xy, yaw, grip)
    b.walk_to(A, xy, yaw)
    b.phase(
        A,
        "reach_remote",
        b.dur(1.2),
        root=lambda n: b._root_blend(n, posture=post, f=(0, 0.85)),
        hands={dom: spec},
        grasps={dom: ("open", None)},
        grasp_blend={dom: (0.3, 0.9)},
        contact={dom: False},
    )
    b.phase(
        A,
        "grasp_remote",
        b.dur(0.45),
        hand_blend={dom: (0, 0)},
        grasps={dom: ("remote", 0.0)},
        grasp_blend={dom: (0.0, 0.6)},
        contact={dom: True},
    )
    b.attach("remote", dom, spec)
    hold = b.carry(dom, height=0.14, fwd=0.16, lat=0.09)
    b.phase(
        A, "lift_remote", b.dur(1.0), root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)), hands={dom: hold}
    )
    tv_yaw = b.heading_to(b.xy, tv.position)
    b.phase(
        A,
        "turn_to_tv",
        b.dur(0.35 + abs(_wrap(tv_yaw - b.yaw)) / 1.8),
        root=lambda n: b._root_blend(n, yaw=tv_yaw, step=0.25),
    )
    st = b.trunk_at(b.xy, b.yaw, b.posture)
    sh = st.joint(f"{dom[0]}_shoulder")[0]
    aim = _unit(tv.position - sh)
    aim = _unit(aim + np.array([0, 0, -0.25]))
    wrist = sh + aim * 0.8 * b.skel.arm_length
    left = np.array([-np.sin(b.yaw), np.cos(b.yaw), 0.0])
    s_d = 1.0 if dom == "left" else -1.0
    Rp = G.hand_rotation(dom, tv.position - wrist, np.array([0, 0, -1.0]) - 0.5 * s_d * left)
    point = _HandSpec("world", wrist=wrist, R=Rp, swivel=0.2)
    look = b.look(b.posture, b.xy, b.yaw, tv.position)
    b.phase(A, "point_remote", b.dur(0.8), root=lambda n: b._root_blend(n, posture=look), hands={dom: point})
    n_press = int(b.rng.integers(2, 6))
    per = float(b.rng.uniform(0.45, 0.7))
    delta = G.grasp_anatomical("remote", 1.0) - G.grasp_anatomical("remote", 0.0)

    def press(tau):
        k = np.clip(tau / per, 0, n_press)
        frac = k - np.floor(k)
        bump = np.where(k < n_press, np.sin(np.pi * np.clip(frac / 0.6, 0, 1)) ** 2, 0.0)
        return bump[:, None, None] * delta

    b.phase(A, "press", per * n_press + b.dur(0.4), hand_blend={dom: (0, 0)}, grasp_mod={dom: press})
    b.phase(
        A, "lower_remote", b.dur(0.8), hands={dom: hold}, root=lambda n: b._root_blend(n, posture=posture_stand(b.skel))
    )
    back_yaw = b.heading_to(b.xy, cr)
    b.phase(
        A,
        "turn_back",
        b.dur(0.35 + abs(_wrap(back_yaw - b.yaw)) / 1.8),
        root=lambda n: b._root_blend(n, yaw=back_yaw, step=0.25),
    )
    put = b.place_spec("remote", dom, Tr, swivel=0.35)
    _, post2, _ = b.solve_reach(b.xy, b.yaw, [(dom, put.wrist)], kind="bend")
    put, Tr = b.comfort_place("remote", dom, Tr, b.xy, b.yaw, post2, swivel=0.35, limit=0.6)
    _, post2, _ = b.solve_reach(b.xy, b.yaw, [(dom, put.wrist)], kind="bend")
    post2 = b.look(post2, b.xy, b.yaw, cr)
    b.phase(
        A,
        "put_remote",
        b.dur(1.2),
        root=lambda n: b._root_blend(n, posture=post2, f=(0, 0.85)),
        hands={dom: put},
        contact={dom: True},
    )
    b.detach("remote", Tr)
    b.phase(
        A,
        "release_remote",
        b.dur(0.4),
        grasps={dom: ("open", None)},
        grasp_blend={dom: (0, 0.8)},
        contact={dom: False},
        hands={dom: _HandSpec("world", wrist=put.wrist + [0, 0, 0.05], R=put.R, swivel=0.35)},
    )
    b.settle(A, 1.0)
    return True


def _act_fold(b: _Builder) -> bool:
    A = "fold_clothes"
    bases = list(b.free_prop("garment"))
    if not bases:
        return False
    name = bases[int(b.rng.integers(len(bases)))]
    flap = name + "_flap"
    b.used.update({name, flap})
    dom, non = b.dom, b.non
    Tb, Tf = b.prop_pose[name], b.prop_pose[flap]
    Rg = Tb[:3, :3]
    W, Dh, th = b.props[name].size  # half-garment size (W, D/2, th)
    fold_c = (Tb[:3, 3] + Tf[:3, 3]) / 2  # the fold line centre (on the floor)
    yaw = float(np.arctan2(Rg[1, 1], Rg[0, 1]))  # the person faces +y of the garment
    fwd = Rg[:, 1]
    xg = Rg[:, 0]
    pivot = fold_c + np.array([0, 0, th / 2])
    # flap edge corners in the flap frame (near edge, top face)
    s_d = 1.0 if dom == "left" else -1.0
    ylocal = np.array([-np.sin(yaw), np.cos(yaw), 0.0])  # person's left
    sx_dom = np.sign(np.dot(ylocal, xg)) * s_d  # x_g sign of the dominant hand's corner

    def flap_pose(alpha):
        Ra = _rot_axis(xg, -np.asarray(alpha))
        rel = Tf[:3, 3] - pivot
        P = pivot + np.einsum("nij,j->ni", Ra, rel)
        return _T(Ra @ Tf[:3, :3], P)

    dur_fold = b.dur(1.8)

    def alpha_of(tau):
        return np.pi * min_jerk(tau / dur_fold)

    corner = {}
    for side, sx in ((dom, sx_dom), (non, -sx_dom)):
        corner[side] = np.array([sx * (W / 2 - 0.06), -Dh / 2 + 0.02, th / 2])
    R0 = {s: G.hand_rotation(s, fwd - 0.6 * np.array([0, 0, 1.0]), [0, 0, -1.0]) for s in SIDES}

    def fold_fn(side):
        def fn(tau):
            a = alpha_of(tau)
            Tfl = flap_pose(a)
            p = Tfl[:, :3, :3] @ corner[side] + Tfl[:, :3, 3]
            R = _rot_axis(xg, -0.55 * a) @ R0[side]
            off = G.hand_to_world(R, side, G.grip_offset("pinch", b.L))
            return p - off, R, p

        return fn

    samples = np.linspace(0, dur_fold, 9)
    base = fold_c[:2] - fwd[:2] * 0.55
    up = np.array([0, 0, 1.0])
    raw = {s: fold_fn(s) for s in SIDES}
    fns = dict(raw)
    for _ in range(2):
        reqs = []
        for s in SIDES:
            w, _, _ = fns[s](samples)
            reqs += [(s, x) for x in w]
        xy, post, _ = b.solve_reach(
            base, yaw, reqs, kind="kneel", shifts=np.linspace(-0.1, 0.3, 9), pitch_range=(0.7, 1.55), reach=0.97
        )
        # the pinching hands may turn about the vertical and pitch about the edge line
        fns = {
            s: b.comfort_path(b.comfort_path(raw[s], s, up, 0.7, xy, yaw, post, 0.6), s, xg, 1.2, xy, yaw, post, 0.6)
            for s in SIDES
        }
    start = {s: fns[s](np.array([0.0])) for s in SIDES}
    grab = {
        s: _HandSpec("world", wrist=start[s][0][0], R=start[s][1][0], swivel=0.6, contact_point=start[s][2][0])
        for s in SIDES
    }
    post = b.look(post, xy, yaw, fold_c)
    b.walk_to(A, xy, yaw)
    b.phase(A, "kneel_down", b.dur(1.8), root=lambda n: b._root_blend(n, posture=post))
    b.phase(
        A,
        "reach_garment",
        b.dur(1.0),
        hands=dict(grab),
        grasps={s: ("open", None) for s in SIDES},
        grasp_blend={s: (0.3, 0.9) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.phase(
        A,
        "pinch_edge",
        b.dur(0.4),
        hand_blend={s: (0, 0) for s in SIDES},
        grasps={s: ("pinch", None) for s in SIDES},
        grasp_blend={s: (0, 0.7) for s in SIDES},
        contact={s: True for s in SIDES},
    )
    fold_specs = {s: _HandSpec("path", fn=fns[s], swivel=0.6) for s in SIDES}
    b.obj[flap] = _ObjSpec("path", fn=lambda tau: flap_pose(alpha_of(tau)))
    b.phase(A, "fold", dur_fold, hands=fold_specs, hand_blend={s: (0, 0) for s in SIDES})
    Tflap_end = flap_pose(np.array([np.pi]))[0]
    b.obj[flap] = _ObjSpec("static", pose=Tflap_end)
    b.prop_pose[flap] = Tflap_end
    # smooth the folded garment with flat hands
    top_z = fold_c[2] + 1.5 * th + 0.002
    Rfl = {
        s: b.comfort(
            s,
            G.hand_rotation(s, fwd, [0, 0, -1.0]),
            fold_c + [0, 0, 0.05],
            fold_c,
            np.array([0, 0, 1.0]),
            0.8,
            b.xy,
            b.yaw,
            b.posture,
            0.6,
        )[0]
        for s in SIDES
    }
    cen = fold_c + fwd * (Dh / 2)

    def smooth_fn(side, sx):
        def fn(tau):
            u = 0.5 - 0.5 * np.cos(2 * np.pi * tau / 0.9)
            p = cen[None] + (sx * (0.06 + 0.12 * u))[:, None] * xg
            p[:, 2] = top_z
            R = np.repeat(Rfl[side][None], len(tau), 0)
            off = G.hand_to_world(R, side, G.grip_offset("flat", b.L))
            return p - off, R, p

        return fn

    sm = {s: _HandSpec("path", fn=smooth_fn(s, sx), swivel=0.6) for s, sx in ((dom, sx_dom), (non, -sx_dom))}
    smooth_start = {s: sm[s].fn(np.array([0.0])) for s in SIDES}
    pre = {
        s: _HandSpec("world", wrist=smooth_start[s][0][0] + [0, 0, 0.03], R=smooth_start[s][1][0], swivel=0.6)
        for s in SIDES
    }
    b.obj[flap] = _ObjSpec("hold_last")
    b.phase(
        A,
        "release_edge",
        b.dur(0.6),
        hands=pre,
        grasps={s: ("flat", None) for s in SIDES},
        grasp_blend={s: (0, 0.8) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.phase(
        A,
        "smooth",
        b.dur(1.8, 0.05),
        hands=sm,
        hand_blend={s: (0, 0.15) for s in SIDES},
        contact={s: True for s in SIDES},
    )
    # pick up the folded stack by its near (fold-line) corners
    pick = {}
    for side, sx in ((dom, sx_dom), (non, -sx_dom)):
        p = fold_c + xg * sx * (W / 2 - 0.06) + fwd * 0.03
        p[2] = fold_c[2] + 1.5 * th
        pk = b.world(side, p, R0[side], "pinch", swivel=0.6)
        pk = b.comfort_spec(pk, side, up, 0.7, b.xy, b.yaw, b.posture)
        pick[side] = b.comfort_spec(pk, side, xg, 1.2, b.xy, b.yaw, b.posture)
    b.phase(
        A,
        "grasp_garment",
        b.dur(0.8),
        hands=pick,
        grasps={s: ("pinch", None) for s in SIDES},
        grasp_blend={s: (0.3, 1.0) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.phase(A, "hold_garment", b.dur(0.3), hand_blend={s: (0, 0) for s in SIDES}, contact={s: True for s in SIDES})
    b.attach(name, dom, pick[dom])
    b.attach(flap, dom, pick[dom])
    T_base = b.prop_pose[name]
    non_rel = _inv(T_base) @ _T(pick[non].R, pick[non].wrist)
    follow = _HandSpec("object", obj=name, T_obj_wrist=non_rel, swivel=0.4)
    carry = b.anchor(dom, (0.2 * b.H, s_d * 0.08 * b.H, 0.12 * b.H), (1.0, 0.0, -0.6), (0, 0, -1.0), swivel=0.4)
    b.phase(
        A,
        "stand_up",
        b.dur(1.8),
        root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)),
        hands={dom: carry, non: follow},
        hand_blend={non: (0, 0)},
    )
    # put it into the wardrobe
    ward = b.room.of_kind("wardrobe")[0]
    shelf = ward.targets["shelf"]
    wyaw = shelf.yaw
    Rw = yaw_matrix(wyaw - np.pi / 2)  # garment +y along the person's heading
    half = b.props[name].size
    p_base = shelf.position + Rw @ np.array([0, half[1] / 2 - 0.02, 0]) + np.array([0, 0, half[2] / 2 + 0.003])
    T_place_base = _T(Rw, p_base)
    place = b.place_spec(name, dom, T_place_base, swivel=0.4)
    T_place_flap = T_place_base @ (_inv(T_base) @ b.prop_pose[flap])
    non_target = T_place_base @ non_rel
    base_xy = shelf.position[:2] + shelf.normal[:2] * 0.55
    xy2, post2, _ = b.solve_reach(
        base_xy,
        wyaw,
        [(dom, place.wrist), (non, non_target[:3, 3])],
        kind="bend",
        shifts=np.linspace(0, 0.3, 7),
        pitch_range=(0.0, 0.5),
    )
    # the supporting hand may turn about the vertical through its pinch point
    nspec = _HandSpec("world", wrist=non_target[:3, 3], R=non_target[:3, :3], swivel=0.4)
    n_grip = nspec.wrist + G.hand_to_world(nspec.R, non, G.grip_offset("pinch", b.L))
    nspec = b.comfort_spec(nspec, non, up, 0.9, xy2, wyaw, post2, pivot=n_grip)
    non_target = _T(nspec.R, nspec.wrist)
    follow2 = _HandSpec("object", obj=name, T_obj_wrist=_inv(T_place_base) @ non_target, swivel=0.4)
    post2 = b.look(post2, xy2, wyaw, shelf.position)
    b.walk_to(A, xy2, wyaw)
    b.phase(
        A,
        "place_garment",
        b.dur(1.3),
        root=lambda n: b._root_blend(n, posture=post2, f=(0, 0.8)),
        hands={dom: place, non: follow2},
        contact={dom: True},
    )
    b.detach(name, T_place_base)
    b.detach(flap, T_place_flap)
    up = {
        dom: _HandSpec("world", wrist=place.wrist + [0, 0, 0.06], R=place.R, swivel=0.4),
        non: _HandSpec("world", wrist=non_target[:3, 3] + [0, 0, 0.06], R=non_target[:3, :3], swivel=0.4),
    }
    b.phase(
        A,
        "release_garment",
        b.dur(0.5),
        hands=up,
        hand_blend={s: (0, 1) for s in SIDES},
        grasps={s: ("open", None) for s in SIDES},
        contact={s: False for s in SIDES},
    )
    b.settle(A, 1.0)
    return True


def _act_fridge(b: _Builder) -> bool:
    """Pull the fridge door open by its handle (right hand) and let it swing wide, step in,
    take a cup (left hand), pull the door back by its free edge while stepping aside, let it
    swing shut, and put the cup on the dining table."""
    A = "fridge_cup"
    fridge = b.room.of_kind("fridge")[0]
    cups = b.free_prop("cup")
    door_name, handle_name = f"{fridge.name}_door", f"{fridge.name}_handle"
    if not cups or door_name not in b.props:
        return False
    cup = cups[int(b.rng.integers(len(cups)))]
    b.used.add(cup)
    hand_h, hand_c = "right", "left"  # the door is hinged on the right
    door = b.props[door_name]
    hinge, axis = door.hinge_point, door.hinge_axis
    Td0, Th0 = b.prop_pose[door_name], b.prop_pose[handle_name]
    th_pull = float(np.deg2rad(b.rng.uniform(38, 48)))  # pulled by the handle ...
    th_full = float(np.deg2rad(b.rng.uniform(95, 105)))  # ... then it swings on
    th_let = float(np.deg2rad(b.rng.uniform(55, 62)))  # pulled back by the edge, then it shuts
    yaw = fridge.targets["handle"].yaw
    front = fridge.targets["handle"].normal
    f2 = np.array([np.cos(yaw), np.sin(yaw)])
    left2 = np.array([-np.sin(yaw), np.cos(yaw)])
    up = np.array([0, 0, 1.0])

    def hinge_T(theta):
        R = _rot_axis(axis, np.asarray(theta))
        return _T(R, hinge - np.einsum("nij,j->ni", R, hinge))

    def door_obj(ta, tb, D, T0):
        return lambda tau: hinge_T(ta + (tb - ta) * min_jerk(tau / D)) @ T0

    def set_door(fn_or_theta):
        for nm, T0 in ((door_name, Td0), (handle_name, Th0)):
            if callable(fn_or_theta):
                b.obj[nm] = _ObjSpec("path", fn=fn_or_theta(T0))
            else:
                b.obj[nm] = _ObjSpec("static", pose=hinge_T(np.array([fn_or_theta]))[0] @ T0)

    def grip_path(p0, R0, diameter, ta, tb, D):
        """Hand holding a door point ``p0`` (closed-door world coords) while it turns."""

        def fn(tau):
            th = ta + (tb - ta) * min_jerk(tau / D)
            M = hinge_T(th)
            cp = M[:, :3, :3] @ p0 + M[:, :3, 3]
            R = _rot_axis(axis, th) @ R0
            return cp - G.hand_to_world(R, hand_h, G.grip_offset("power", b.L, diameter)), R, cp

        return fn

    # 1. stand back a little, pull the handle
    grip0 = Th0[:3, 3]
    Rg = G.hand_rotation(hand_h, -front, np.cross(up, -front))  # thumb up, fingers behind the bar
    raw_pull = lambda D: grip_path(grip0, Rg, 0.024, 0.0, th_pull, D)  # noqa: E731
    pull = raw_pull
    base = fridge.centre[:2] + front[:2] * (fridge.size[1] / 2 + 0.55)
    for _ in range(2):
        wr, _, _ = pull(1.0)(np.linspace(0, 1, 7))
        for lat in (0.15, 0.25, 0.05, 0.35):
            xyA, postA, ok = b.solve_reach(
                base,
                yaw,
                [(hand_h, w) for w in wr],
                kind="bend",
                shifts=np.linspace(-0.15, 0.3, 10),
                lateral=lat,
                pitch_range=(0.0, 0.5),
                front=0.05,
            )
            if ok:
                break
        pull = (lambda xy_, p_: lambda D: b.comfort_path(raw_pull(D), hand_h, up, 1.0, xy_, yaw, p_, 0.35))(xyA, postA)
    w0, R0, c0 = pull(1.0)(np.array([0.0]))
    grasp0 = _HandSpec("world", wrist=w0[0], R=R0[0], swivel=0.35, contact_point=c0[0])
    b.walk_to(A, xyA, yaw)
    b.phase(
        A,
        "reach_handle",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=b.look(postA, xyA, yaw, grip0), f=(0, 0.8)),
        hands={hand_h: grasp0},
        grasps={hand_h: ("open", None)},
        grasp_blend={hand_h: (0.3, 0.9)},
        contact={hand_h: False},
    )
    b.phase(
        A,
        "grasp_handle",
        b.dur(0.4),
        hand_blend={hand_h: (0, 0)},
        grasps={hand_h: ("power", 0.024)},
        grasp_blend={hand_h: (0, 0.7)},
        contact={hand_h: True},
    )
    dur = b.dur(0.9)
    set_door(lambda T0: door_obj(0.0, th_pull, dur, T0))
    b.phase(
        A, "open_door", dur, hands={hand_h: _HandSpec("path", fn=pull(dur), swivel=0.35)}, hand_blend={hand_h: (0, 0)}
    )
    dur = b.dur(0.8)
    set_door(lambda T0: door_obj(th_pull, th_full, dur, T0))
    b.phase(
        A,
        "release_handle",
        dur,
        hands={hand_h: b.relaxed()},
        grasps={hand_h: ("relaxed", None)},
        contact={hand_h: False},
    )
    set_door(th_full)
    # 2. step in, take a cup
    Tc = b.prop_pose[cup]
    cc = Tc[:3, 3]
    cup_spec = b.world(
        hand_c, cc, G.hand_rotation(hand_c, -front, np.cross(-front, up)), "power", diameter=0.08, swivel=0.3
    )
    edge0 = Td0 @ np.array([door.size[0] / 2 - 0.015, 0.0, 1.05 - Td0[2, 3], 1.0])  # free edge, closed
    Redge = G.hand_rotation(hand_h, -Td0[:3, 0], -Td0[:3, 1])  # fingers round the edge
    raw_close = lambda D: grip_path(edge0[:3], Redge, 0.05, th_full, th_let, D)  # noqa: E731
    baseB = fridge.centre[:2] + front[:2] * (fridge.size[1] / 2 + 0.4)
    for it in range(2):
        xyB, postB, _ = b.solve_reach(
            baseB,
            yaw,
            [(hand_c, cup_spec.wrist)],
            kind="bend",
            shifts=np.linspace(-0.1, 0.25, 8),
            lateral=0.1,
            pitch_range=(0.0, 0.6),
        )
        if it == 0:
            cup_spec = b.comfort_spec(cup_spec, hand_c, up, 1.2, xyB, yaw, postB)
    b.phase(
        A,
        "step_in",
        b.dur(0.5 + np.linalg.norm(xyB - b.xy) / 0.6),
        root=lambda n: b._root_blend(n, xy=xyB, posture=b.look(postB, xyB, yaw, cc), step=0.3),
    )
    b.phase(
        A,
        "reach_cup",
        b.dur(1.0),
        hands={hand_c: cup_spec},
        grasps={hand_c: ("open", None)},
        grasp_blend={hand_c: (0.3, 0.9)},
        contact={hand_c: False},
    )
    b.phase(
        A,
        "take_cup",
        b.dur(0.45),
        hand_blend={hand_c: (0, 0)},
        grasps={hand_c: ("power", 0.08)},
        grasp_blend={hand_c: (0, 0.7)},
        contact={hand_c: True},
    )
    b.attach(cup, hand_c, cup_spec)
    b.phase(A, "retract_cup", b.dur(0.9), hands={hand_c: b.carry(hand_c, height=0.16, fwd=0.17, lat=0.08)})
    # 3. step to the door's free edge, pull it back while stepping aside, let it swing shut
    stand = posture_stand(b.skel)
    we, _, _ = raw_close(1.0)(np.array([0.0, 1.0]))
    xyD, _, _ = b.solve_reach(
        baseB, yaw, [(hand_h, we[0])], kind="stand", shifts=np.linspace(-0.2, 0.3, 11), lateral=-0.1
    )
    best = None
    for dl in (0.3, 0.45, 0.6):
        for db in (0.2, 0.35, 0.5):
            xyC = xyD + dl * left2 - db * f2
            st = b.trunk_at(xyC, yaw, stand)
            r = np.linalg.norm(we[1] - st.joint("r_shoulder")[0]) / b.skel.arm_length
            if best is None or abs(r - 0.75) < best[0]:
                best = (abs(r - 0.75), xyC)
    xyC = best[1]
    b.phase(
        A,
        "step_to_door",
        b.dur(0.5 + np.linalg.norm(xyD - b.xy) / 0.6),
        root=lambda n: b._root_blend(n, xy=xyD, posture=stand, step=0.3),
    )
    close = b.comfort_path(raw_close(1.0), hand_h, up, np.pi, xyD, yaw, stand, 0.35)
    wc, Rc_, cc_ = close(np.array([0.0]))
    b.phase(
        A,
        "reach_door",
        b.dur(0.9),
        hands={hand_h: _HandSpec("world", wrist=wc[0], R=Rc_[0], swivel=0.35, contact_point=cc_[0])},
        grasps={hand_h: ("power", 0.05)},
        grasp_blend={hand_h: (0.5, 1.0)},
        contact={hand_h: False},
    )
    dur = b.dur(1.1)
    set_door(lambda T0: door_obj(th_full, th_let, dur, T0))
    n_c = b._n(dur)
    root_xy = (lambda D_: lambda tau: xyD + min_jerk(tau / D_)[:, None] * (xyC - xyD))(n_c / b.fps)
    closing = b.comfort_path(raw_close(dur), hand_h, up, np.pi, root_xy, yaw, stand, 0.35)
    b.phase(
        A,
        "close_door",
        dur,
        root=lambda n: b._root_blend(n, xy=xyC, posture=posture_stand(b.skel), step=0.3),
        hands={hand_h: _HandSpec("path", fn=closing, swivel=0.35)},
        hand_blend={hand_h: (0, 0)},
        contact={hand_h: True},
    )
    dur = b.dur(0.7)
    set_door(lambda T0: door_obj(th_let, 0.0, dur, T0))
    b.phase(
        A, "release_door", dur, hands={hand_h: b.relaxed()}, grasps={hand_h: ("relaxed", None)}, contact={hand_h: False}
    )
    set_door(0.0)
    # put the cup on the dining table
    table = b.room.of_kind("dining_table")[0]
    tgt = table.targets["cup_place"]
    tyaw = table.targets["stand"].yaw
    Tplace = _T(Tc[:3, :3], tgt.position + np.array([0, 0, 0.051]))
    place = b.place_spec(cup, hand_c, Tplace, swivel=0.3)
    base = tgt.position[:2] + tgt.normal[:2] * 0.5
    s_c = 1.0 if hand_c == "left" else -1.0
    for it in range(2):
        xy2, post2, _ = b.solve_reach(
            base, tyaw, [(hand_c, place.wrist)], kind="bend", shifts=np.linspace(0, 0.25, 6), lateral=-s_c * 0.12
        )
        if it == 0:
            place, Tplace = b.comfort_place(cup, hand_c, Tplace, xy2, tyaw, post2)
    post2 = b.look(post2, xy2, tyaw, tgt.position)
    b.walk_to(A, xy2, tyaw)
    b.phase(
        A,
        "place_cup",
        b.dur(1.0),
        root=lambda n: b._root_blend(n, posture=post2, f=(0, 0.8)),
        hands={hand_c: place},
        contact={hand_c: True},
    )
    b.detach(cup, Tplace)
    b.phase(
        A,
        "release_cup",
        b.dur(0.4),
        grasps={hand_c: ("open", None)},
        grasp_blend={hand_c: (0, 0.8)},
        contact={hand_c: False},
        hands={hand_c: _HandSpec("world", wrist=place.wrist + [0, 0, 0.04], R=place.R, swivel=0.3)},
    )
    b.settle(A, 0.9)
    return True


def _act_walk(b: _Builder) -> bool:
    A = "walk"
    free = b.planner.centres[b.planner.free]
    for _ in range(int(b.rng.integers(2, 4))):
        d = np.linalg.norm(free - b.xy, axis=1)
        pool = free[d > 1.5] if np.any(d > 1.5) else free
        goal = pool[int(b.rng.integers(len(pool)))]
        gyaw = b.heading_to(b.xy, goal) + float(b.rng.normal(0, 0.5))
        b.walk_to(A, goal, gyaw)
        look = b.posture.copy()
        look[POSTURE_FIELDS["head_yaw"]] = float(b.rng.uniform(-0.8, 0.8))
        look[POSTURE_FIELDS["head_pitch"]] = float(b.rng.uniform(-0.2, 0.3))
        b.phase(
            A,
            "look_around",
            b.dur(float(b.rng.uniform(0.6, 1.5))),
            root=lambda n, look=look: b._root_blend(n, posture=look),
        )
        b.phase(A, "look_around", b.dur(0.5), root=lambda n: b._root_blend(n, posture=posture_stand(b.skel)))
    return True


_ACTS = {
    "take_book_read_sofa": _act_take_book, "wipe_table": _act_wipe, "change_channel": _act_channel,
    "fold_clothes": _act_fold, "fridge_cup": _act_fridge, "walk": _act_walk,
}  # fmt: skip
