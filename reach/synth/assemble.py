"""Turn the twin's renderer-agnostic state (rooms, hands, bodies, props) into render scenes,
and choose the cameras' intrinsics.

Materials are named in :mod:`reach.synth.rooms`; :func:`material_texture` maps each name to a
deterministic procedural texture (fixed to the surface, so SfM sees consistent features).
"""

from __future__ import annotations

import functools
import zlib

import numpy as np

from reach.body.hand import HandModelData
from reach.body.joints import BONES
from reach.geometry.cameras import FisheyeCamera, PinholeCamera, fisheye_theta_d
from reach.render.scene import Boxes, Capsules, Ellipsoids, Label, PointLight, Quads, Scene, Triangles, mesh_triangles
from reach.render.textures import Checker, Tiles, ValueNoise, Wood, aruco_marker_texture, poster_texture
from reach.synth.rooms import MATERIAL_COLOURS, Room

MARKER_DICTIONARY = "DICT_4X4_50"


def _seed(name: str) -> int:
    return zlib.crc32(name.encode()) & 0x7FFFFFFF


@functools.cache
def material_texture(name: str):
    """Procedural texture of a material name (``None`` for plain colours), deterministic."""
    base = MATERIAL_COLOURS.get(name, (0.6, 0.6, 0.6))
    dark = tuple(0.55 * c for c in base)
    light = tuple(min(1.0, 1.25 * c + 0.05) for c in base)
    seed = _seed(name)
    if name.startswith(("floor_oak", "floor_walnut", "wood_")) and "laminate" not in name:
        return Wood(
            seed=seed, color_light=light, color_dark=dark, plank_width=0.14 if name.startswith("floor") else 0.4
        )
    if name.startswith("floor_tiles") or name.startswith("rug_wool_geometric"):
        return Tiles(seed=seed, size=(0.4, 0.4), color=base)
    if name.startswith("wall_wallpaper"):
        return Tiles(seed=seed, size=(0.12, 0.5), grout=0.01, color=base, grout_color=dark, jitter=0.4)
    if name.startswith("rug_"):
        return Checker(cell=0.18, color_a=dark, color_b=light)
    if name.startswith(("wall_", "ceiling_")):
        return ValueNoise(seed=seed, cell=0.35, octaves=5, contrast=2.4, color_a=dark, color_b=light)
    if name.startswith(("fabric", "book", "garment", "cloth", "plush", "wood_white")):
        return ValueNoise(seed=seed, cell=0.05, octaves=3, contrast=1.6, color_a=dark, color_b=light)
    return None


def _colour(name: str) -> tuple[float, float, float]:
    """Albedo multiplier: 1 where a texture carries the colour, else the material colour."""
    return (1.0, 1.0, 1.0) if material_texture(name) is not None else MATERIAL_COLOURS.get(name, (0.6, 0.6, 0.6))


def _quad_batch(corners: np.ndarray, label: int, colours, textures, group: str) -> Quads:
    """Quads from (N, 4, 3) corners ordered counter-clockwise seen from the lit side."""
    c = np.asarray(corners, float)
    return Quads(
        c.mean(axis=1),
        (c[:, 1] - c[:, 0]) / 2,
        (c[:, 3] - c[:, 0]) / 2,
        label=label,
        color=colours,
        texture=textures,
        group=group,
    )


def room_scene(room: Room, *, marker_texels: int = 48, posters_per_wall: int = 2) -> Scene:
    """The static room: surfaces, furniture, decorations, resting props, ceiling markers, lamps.

    Props that activities move are included at their rest pose only by :func:`prop_primitives`
    with the per-frame pose, so pass ``room_scene`` + per-frame dynamic primitives to the
    renderer.
    """
    prims = []
    surf = room.surfaces
    prims.append(
        _quad_batch(
            np.stack([q.corners for q in surf]),
            Label.ROOM,
            [_colour(q.material) for q in surf],
            [material_texture(q.material) for q in surf],
            "room",
        )
    )
    boxes = room.boxes
    prims.append(
        Boxes(
            np.stack([b.centre for b in boxes]),
            np.stack([b.size for b in boxes]) / 2,
            np.stack([b.R for b in boxes]),
            label=Label.FURNITURE,
            color=[_colour(b.material) for b in boxes],
            texture=[material_texture(b.material) for b in boxes],
            group="furniture",
        )
    )
    fquads = [q for f in room.furniture for q in f.quads]
    if fquads:
        prims.append(
            _quad_batch(
                np.stack([q.corners for q in fquads]),
                Label.FURNITURE,
                [_colour(q.material) for q in fquads],
                [material_texture(q.material) for q in fquads],
                "furniture",
            )
        )
    if room.decorations:
        dec = room.decorations
        prims.append(
            Ellipsoids(
                np.stack([d.centre for d in dec]),
                np.stack([d.radii for d in dec]),
                np.stack([d.axes for d in dec]),
                label=Label.FURNITURE,
                color=[_colour(d.material) for d in dec],
                texture=[material_texture(d.material) for d in dec],
                group="decorations",
            )
        )
    prims.append(_posters(room, posters_per_wall))
    prims.append(marker_quads(room, marker_texels))
    lights = [PointLight(tuple(l.position), tuple(l.colour), float(l.intensity)) for l in room.lights]
    return Scene(prims, lights=lights, ambient=0.35, background=(0.0, 0.0, 0.0))


def _posters(room: Room, per_wall: int) -> Quads:
    """A few framed pictures on the walls: high-contrast features for SfM and for people."""
    rng = np.random.default_rng(room.seed + 7919)
    corners, textures = [], []
    walls = [q for q in room.surfaces if abs(q.normal[2]) < 0.5]
    for wall in walls:
        c = wall.corners
        edges = [c[1] - c[0], c[3] - c[0]]
        along = min(edges, key=lambda e: abs(e[2]))  # the horizontal edge
        length = np.linalg.norm(along)
        along = along / length
        for k in range(per_wall):
            w, h = rng.uniform(0.5, 0.9), rng.uniform(0.4, 0.8)
            s = (k + 0.5) / per_wall * length + rng.uniform(-0.15, 0.15) * length / per_wall
            z = rng.uniform(1.3, 1.7)
            base = c[0] + along * s + wall.normal * 0.005
            base[2] = z
            up = np.array([0.0, 0.0, 1.0])
            corners.append(
                [
                    base - along * w / 2 - up * h / 2,
                    base + along * w / 2 - up * h / 2,
                    base + along * w / 2 + up * h / 2,
                    base - along * w / 2 + up * h / 2,
                ]
            )
            textures.append(poster_texture(rng, size=(w, h), pixels=128))
    return _quad_batch(np.asarray(corners), Label.ROOM, (1.0, 1.0, 1.0), textures, "posters")


def marker_quads(room: Room, texels: int = 48) -> Quads:
    """Ceiling ArUco markers (with their white quiet zone) as textured quads facing down."""
    corners, textures = [], []
    for m in room.markers:
        # nearest texels: bilinear blur rounds the black square's corners, and ArUco then reads
        # every corner ~0.5 px inside (a marker 1 % too small is a chest camera 1 % too far)
        tex = aruco_marker_texture(MARKER_DICTIONARY, m.marker_id, texels, marker_size=m.size, filter="nearest")
        half = tex.size[0] / 2
        x = (m.corners[1] - m.corners[0]) / np.linalg.norm(m.corners[1] - m.corners[0])
        y = (m.corners[0] - m.corners[3]) / np.linalg.norm(m.corners[0] - m.corners[3])
        c = m.centre  # the calibrated corners sit a millimetre below the ceiling plane
        # counter-clockwise seen from below (the normal side): BL, BR, TR, TL of the padded square
        corners.append(
            [c - x * half - y * half, c + x * half - y * half, c + x * half + y * half, c - x * half + y * half]
        )
        textures.append(tex)
    return _quad_batch(np.asarray(corners), Label.MARKER, (1.0, 1.0, 1.0), textures, "markers")


# --------------------------------------------------------------------------------------------
# Hands
# --------------------------------------------------------------------------------------------

#: Bone radius at the proximal end as a fraction of hand width, per bone (parent, child).
_PALM_BONES = {(0, 1), (0, 4), (0, 7), (0, 10)}


def hand_primitives(joints: np.ndarray, side: str, hand_width: float, skin: tuple[float, float, float]) -> Capsules:
    """Capsule model of one hand from its 21 canonical joints (metres, world).

    Metacarpals (wrist → finger MCPs) are thick capsules that together form the palm; the
    phalanges taper towards the tips. The label is LEFT_HAND or RIGHT_HAND.
    """
    j = np.asarray(joints, float)
    if j.shape != (21, 3):
        raise ValueError(f"joints: expected shape (21, 3), got {j.shape}")
    a, b, ra, rb = [], [], [], []
    finger_r = 0.105 * hand_width
    for parent, child in BONES:
        p, c = j[parent], j[child]
        if (parent, child) in _PALM_BONES:
            # start the metacarpal a little towards the palm centre so the palm closes at the wrist
            a.append(p + 0.15 * (c - p)), b.append(c), ra.append(0.2 * hand_width), rb.append(finger_r * 1.3)
        else:
            taper = 0.8 if child >= 16 else 0.9
            (
                a.append(p),
                b.append(c),
                ra.append(finger_r if parent != 0 else 0.14 * hand_width),
                rb.append(finger_r * taper),
            )
    label = Label.LEFT_HAND if side == "left" else Label.RIGHT_HAND
    return Capsules(
        np.asarray(a), np.asarray(b), np.asarray(ra), np.asarray(rb), label=label, color=skin, group=f"{side}_hand"
    )


#: :func:`hand_face_parts`' classes of a hand mesh's faces
HAND_PARTS = ("skin", "palm", "nail")
#: the distal joint of each finger (canonical / MANO index) -> its tip in ``tip_vertex_ids`` order
_DISTAL_TIP = {3: 1, 6: 2, 9: 4, 12: 3, 15: 0}  # index, middle, pinky, ring, thumb
_PALM_RGB = np.array([0.80, 0.50, 0.45])  # what a palm's skin tends to (little melanin)
_NAIL_RGB = np.array([0.85, 0.68, 0.66])


def hand_face_parts(model: HandModelData) -> np.ndarray:
    """``(F,)`` int8 index into :data:`HAND_PARTS` for each face of a hand model's mesh, from its
    rest pose (the canonical frame of :mod:`reach.body.hand_mesh`: back of the hand +y, thumb side
    +z, the left hand the x-mirror of the right): ``palm`` where the face looks palmar (rest
    normal's y < -0.45: the palm and the fingers' palmar sides), ``nail`` on the back of each
    distal phalanx between 30 % and 97 % of the way from its joint to the tip (the thumb's nail
    faces 50 degrees towards the thumb side), ``skin`` elsewhere."""
    v, f = np.asarray(model.v_template, float), np.asarray(model.faces, np.int64)
    normal = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    centre = v[f].mean(1)
    owner = np.asarray(model.weights)[f].sum(1).argmax(1)  # the joint that moves the face most
    joints = model.joint_template if model.joint_template is not None else model.joint_regressor @ v
    parts = np.zeros(len(f), np.int8)
    parts[normal[:, 1] < -0.45] = HAND_PARTS.index("palm")
    for distal, tip in _DISTAL_TIP.items():
        seg = v[model.tip_vertex_ids[tip]] - joints[distal]
        along = (centre - joints[distal]) @ seg / (seg @ seg)
        up = np.array([0.0, np.cos(np.radians(50)), np.sin(np.radians(50))]) if distal == 15 else np.array([0.0, 1, 0])
        nail = (owner == distal) & (normal @ up > 0.55) & (along > 0.3) & (along < 0.97)
        parts[nail] = HAND_PARTS.index("nail")
    return parts


def hand_mesh_primitives(
    vertices: np.ndarray, faces: np.ndarray, parts: np.ndarray, side: str, skin: tuple[float, float, float]
) -> Triangles:
    """The posed hand mesh (``vertices (V, 3)`` world metres, ``faces (F, 3)``, ``parts (F,)``
    from :func:`hand_face_parts`) as smooth-shaded triangles labelled LEFT_HAND or RIGHT_HAND:
    ``skin`` on the back, the palm 40 % and the nails 55 % of the way to a palm's and a nail's
    colour."""
    base = np.asarray(skin, float)
    colours = np.stack([base, base + 0.4 * (_PALM_RGB - base), base + 0.55 * (_NAIL_RGB - base)])
    label = Label.LEFT_HAND if side == "left" else Label.RIGHT_HAND
    return mesh_triangles(
        vertices, faces, label=label, color=np.clip(colours[np.asarray(parts)], 0, 1), group=f"{side}_hand"
    )


# --------------------------------------------------------------------------------------------
# Cameras
# --------------------------------------------------------------------------------------------


def room_intrinsics(width: int, height: int, hfov_deg: float = 84.0, rng: np.random.Generator | None = None):
    """``K (3, 3)`` and OpenCV ``dist (5,)`` of a room camera: a wide pinhole with mild
    barrel distortion (per-camera variation when ``rng`` is given)."""
    f = (width / 2) / np.tan(np.radians(hfov_deg) / 2)
    jitter = rng.uniform(-1, 1, 5) if rng is not None else np.zeros(5)
    K = np.array(
        [
            [f * (1 + 0.01 * jitter[0]), 0, (width - 1) / 2 + 2 * jitter[1]],
            [0, f * (1 + 0.01 * jitter[0]), (height - 1) / 2 + 2 * jitter[2]],
            [0, 0, 1],
        ]
    )
    dist = np.array([-0.06 + 0.01 * jitter[3], 0.012, 0.0004 * jitter[4], -0.0003 * jitter[4], 0.0])
    return K, dist


def fisheye_intrinsics(size: int, fov_deg: float = 175.0, D=(0.03, -0.006, 0.0015, -0.0002)):
    """``K (3, 3)`` and Kannala–Brandt ``D (4,)`` of a square chest fisheye whose image circle
    at half of ``fov_deg`` just fits inside the frame (98 % of the half size)."""
    D = np.asarray(D, float)
    theta_max = np.radians(fov_deg / 2)
    f = 0.98 * (size / 2) / float(fisheye_theta_d(np.array(theta_max), D))
    c = (size - 1) / 2
    return np.array([[f, 0, c], [0, f, c], [0, 0, 1]]), D


def room_camera(mount, width: int, height: int, rng: np.random.Generator | None = None) -> PinholeCamera:
    K, dist = room_intrinsics(width, height, rng=rng)
    return PinholeCamera(width=width, height=height, K=K, dist=dist, R=mount.R, t=mount.t)


def chest_camera(size: int, fov_deg: float, R=np.eye(3), t=np.zeros(3)) -> FisheyeCamera:
    K, D = fisheye_intrinsics(size, fov_deg)
    return FisheyeCamera(width=size, height=size, K=K, D=D, R=R, t=t, max_theta=float(np.radians(fov_deg / 2)))


# --------------------------------------------------------------------------------------------
# Bodies and props
# --------------------------------------------------------------------------------------------

_LEG_PARTS = ("thigh", "shank", "pelvis")
_SKIN_PARTS = ("neck", "head", "nose")
_EYE_RGB = (0.05, 0.04, 0.04)


def body_primitives(
    capsules_a: np.ndarray,
    capsules_b: np.ndarray,
    radii: np.ndarray,
    capsule_names,
    ell_centres: np.ndarray,
    ell_axes: np.ndarray,
    ell_radii: np.ndarray,
    ell_names,
    subject,
) -> list:
    """The body of one frame (:class:`reach.synth.skeleton.BodyGeometry` arrays of that frame)
    as capsules and ellipsoids, coloured by part: top, trousers, shoes, skin (head, neck,
    nose), hair and eyes."""

    def colour(name: str):
        if name == "hair":
            return subject.hair_rgb
        if name.endswith("_eye"):
            return _EYE_RGB
        if name.endswith("_foot"):
            return subject.shoe_rgb
        if any(p in name for p in _SKIN_PARTS):
            return subject.skin_rgb
        if any(p in name for p in _LEG_PARTS):
            return subject.trousers_rgb
        return subject.top_rgb

    caps = Capsules(
        capsules_a, capsules_b, radii, label=Label.BODY, color=[colour(n) for n in capsule_names], group="body"
    )
    ells = Ellipsoids(
        ell_centres, ell_radii, ell_axes, label=Label.BODY, color=[colour(n) for n in ell_names], group="body"
    )
    return [caps, ells]


def object_primitives(shapes, sizes: np.ndarray, poses: np.ndarray, materials) -> list:
    """Props at one instant: ``shapes`` 'box' | 'capsule' (axis local z, radius size[0]/2,
    length size[2] caps included), ``sizes (N, 3)``, ``poses (N, 4, 4)`` world-from-object."""
    out = []
    box = [i for i, s in enumerate(shapes) if s == "box"]
    cap = [i for i, s in enumerate(shapes) if s == "capsule"]
    if box:
        out.append(
            Boxes(
                poses[box, :3, 3],
                sizes[box] / 2,
                poses[box, :3, :3],
                label=Label.HELD_OBJECT,
                color=[_colour(materials[i]) for i in box],
                texture=[material_texture(materials[i]) for i in box],
                group="props",
            )
        )
    if cap:
        r = sizes[cap, 0] / 2
        half = np.maximum(sizes[cap, 2] / 2 - r, 1e-4)[:, None] * poses[cap, :3, 2]
        c = poses[cap, :3, 3]
        out.append(
            Capsules(
                c - half,
                c + half,
                r,
                label=Label.HELD_OBJECT,
                color=[_colour(materials[i]) for i in cap],
                group="props",
            )
        )
    return out
