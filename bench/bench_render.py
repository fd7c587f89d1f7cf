"""Benchmark of reach.render: full render and dynamic-ROI render, pinhole 640x480 and fisheye 512x512.

Usage: python bench/bench_render.py [out.json]   (default bench/results/render.json)

The room has ~60 static primitives (textured walls/floor/ceiling, furniture boxes, posters,
ArUco markers); the dynamic part ~100 primitives (body ellipsoids/capsules, 2 x 20 finger
capsules, a held box). Prints and writes frames/s and peak memory (ru_maxrss).
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time

import numpy as np
import torch

from reach.render import (
    Boxes,
    Capsules,
    Checker,
    Ellipsoids,
    Label,
    PointLight,
    Quads,
    Scene,
    Spheres,
    Tiles,
    ValueNoise,
    Wood,
    aruco_marker_texture,
    poster_texture,
    render,
    render_dynamic,
    render_static,
)


def room_scene(seed: int = 0) -> Scene:
    rng = np.random.default_rng(seed)
    L, W, H = 5.0, 4.0, 2.6
    q = lambda c, u, v: (np.array(c, float), np.array(u, float), np.array(v, float))
    walls = [
        q((L / 2, W / 2, 0), (L / 2, 0, 0), (0, W / 2, 0)),
        q((L / 2, W / 2, H), (L / 2, 0, 0), (0, -W / 2, 0)),
        q((L / 2, 0, H / 2), (L / 2, 0, 0), (0, 0, H / 2)),
        q((L / 2, W, H / 2), (-L / 2, 0, 0), (0, 0, H / 2)),
        q((0, W / 2, H / 2), (0, -W / 2, 0), (0, 0, H / 2)),
        q((L, W / 2, H / 2), (0, W / 2, 0), (0, 0, H / 2)),
    ]
    tex = [
        Wood(seed=1),
        ValueNoise(seed=2, cell=0.3),
        Tiles(seed=3),
        ValueNoise(seed=4, cell=0.15),
        ValueNoise(seed=5),
        Checker(cell=0.25, color_a=(0.5, 0.5, 0.55), color_b=(0.8, 0.8, 0.75)),
    ]
    room = Quads(*map(np.array, zip(*walls)), label=Label.ROOM, color=(0.9, 0.9, 0.9), texture=tex, group="room")
    posters, ptex = [], []
    for i in range(6):
        x = 0.6 + 0.75 * i
        posters.append(q((x, 0.01, 1.5), (0.25, 0, 0), (0, 0, 0.35)))
        ptex.append(poster_texture(rng, (0.5, 0.7)))
    pq = Quads(*map(np.array, zip(*posters)), label=Label.ROOM, color=(1, 1, 1), texture=ptex, group="posters")
    markers, mtex = [], []
    for i in range(8):
        t = aruco_marker_texture("DICT_4X4_50", i, 60, marker_size=0.2)
        s = t.size[0] / 2
        markers.append(q((0.8 + 0.5 * (i % 4) * 2.2, 0.8 + 2.4 * (i // 4), H - 0.005), (s, 0, 0), (0, -s, 0)))
        mtex.append(t)
    mq = Quads(*map(np.array, zip(*markers)), label=Label.MARKER, color=(1, 1, 1), texture=mtex, group="markers")
    boxes = []  # (center, half)
    boxes += [((4.6, 3.7, 1.0), (0.35, 0.02, 1.0))] + [((4.6, 3.7 - 0.28 * k, 1.0), (0.35, 0.01, 1.0)) for k in (1,)]
    boxes += [((4.6, 3.5, 0.05 + 0.45 * k), (0.35, 0.25, 0.015)) for k in range(5)]
    boxes += [((4.25, 3.5, 1.0), (0.015, 0.25, 1.0)), ((4.95, 3.5, 1.0), (0.015, 0.25, 1.0))]
    boxes += [((2.5, 2.0, 0.74), (0.7, 0.45, 0.02))] + [
        ((2.5 + sx * 0.65, 2.0 + sy * 0.4, 0.36), (0.03, 0.03, 0.36)) for sx in (-1, 1) for sy in (-1, 1)
    ]
    boxes += [
        ((1.0, 3.5, 0.22), (0.9, 0.4, 0.2)),
        ((1.0, 3.85, 0.55), (0.9, 0.1, 0.35)),
        ((0.15, 3.5, 0.4), (0.1, 0.4, 0.2)),
        ((1.85, 3.5, 0.4), (0.1, 0.4, 0.2)),
    ]
    boxes += [
        ((4.7, 0.5, 1.0), (0.3, 0.5, 1.0)),
        ((4.39, 0.25, 1.0), (0.005, 0.24, 0.98)),
        ((4.39, 0.75, 1.0), (0.005, 0.24, 0.98)),
    ]
    boxes += [((0.35, 0.35, 0.9), (0.33, 0.33, 0.9))]
    boxes += [((0.05, 2.0, 1.3), (0.03, 0.6, 0.35)), ((0.3, 2.0, 0.3), (0.25, 0.6, 0.3))]
    for cx in (1.7, 3.3):
        boxes += [((cx, 1.3, 0.45), (0.2, 0.2, 0.02)), ((cx, 1.1, 0.7), (0.2, 0.02, 0.25))]
        boxes += [((cx + sx * 0.17, 1.3 + sy * 0.17, 0.22), (0.02, 0.02, 0.22)) for sx in (-1, 1) for sy in (-1, 1)]
    bc, bh = map(np.array, zip(*boxes))
    btex = [
        Wood(seed=10 + i % 3, plank_width=0.3) if i % 2 else ValueNoise(seed=20 + i, cell=0.05)
        for i in range(len(boxes))
    ]
    furniture = Boxes(
        bc, bh, label=Label.FURNITURE, color=rng.uniform(0.4, 0.9, (len(boxes), 3)), texture=btex, group="furniture"
    )
    lamp = Spheres(np.array([[2.5, 2.0, 2.3]]), 0.15, label=Label.FURNITURE, color=(1, 1, 0.9), group="lamp")
    lights = [PointLight((2.5, 2.0, 2.3), intensity=4.0), PointLight((1.0, 1.0, 2.4), intensity=2.0)]
    return Scene([room, pq, mq, furniture, lamp], lights=lights, ambient=0.25)


def person_scene(rng: np.random.Generator, center=(2.0, 1.6, 0.0), id_offset: int = 1000) -> Scene:
    c = np.asarray(center, float)
    ell_c = c + np.array([[0, 0, 1.3], [0, 0, 1.7], [0, 0, 0.95], [0.1, 0.05, 1.2], [-0.1, 0.05, 1.2]])
    ell_r = np.array([[0.17, 0.11, 0.25], [0.09, 0.1, 0.12], [0.16, 0.11, 0.12], [0.06, 0.06, 0.1], [0.06, 0.06, 0.1]])
    body = Ellipsoids(ell_c, ell_r, label=Label.BODY, color=(0.3, 0.4, 0.7), group="body")
    segs = [
        ((0.2, 0, 1.45), (0.3, 0.1, 1.15)),
        ((0.3, 0.1, 1.15), (0.35, 0.3, 1.0)),
        ((-0.2, 0, 1.45), (-0.3, 0.1, 1.15)),
        ((-0.3, 0.1, 1.15), (-0.35, 0.3, 1.0)),
        ((0.1, 0, 0.9), (0.12, 0, 0.5)),
        ((0.12, 0, 0.5), (0.12, 0, 0.08)),
        ((-0.1, 0, 0.9), (-0.12, 0, 0.5)),
        ((-0.12, 0, 0.5), (-0.12, 0, 0.08)),
        ((0, 0, 1.5), (0, 0, 1.62)),
    ]
    a, b = (c + np.array(x) for x in zip(*segs))
    extra_a = c + rng.uniform([-0.2, -0.1, 0.2], [0.2, 0.1, 1.5], (45, 3))  # clothing folds, etc.
    extra_b = extra_a + rng.normal(0, 0.08, (45, 3))
    limbs = Capsules(
        np.vstack([a, extra_a]),
        np.vstack([b, extra_b]),
        0.05,
        0.04,
        label=Label.BODY,
        color=(0.8, 0.6, 0.5),
        group="body",
    )
    hands = []
    for side, lab in ((1, Label.RIGHT_HAND), (-1, Label.LEFT_HAND)):
        wrist = c + np.array([0.35 * side, 0.3, 1.0])
        fa = wrist + rng.normal(0, 0.03, (20, 3))
        fb = fa + rng.normal(0, 0.02, (20, 3)) + np.array([0, 0.03, -0.02])
        hands.append(Capsules(fa, fb, 0.009, 0.007, label=lab, color=(0.85, 0.65, 0.55), group=lab.name.lower()))
    held = Boxes(
        c + np.array([[0.38, 0.36, 0.98]]),
        np.array([[0.08, 0.03, 0.01]]),
        label=Label.HELD_OBJECT,
        color=(0.1, 0.1, 0.1),
        group="remote",
    )
    return Scene([body, limbs, *hands, held], id_offset=id_offset)


def pinhole_rays(w: int, h: int, f: float, eye, target):
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    dc = np.stack([(u - (w - 1) / 2) / f, (v - (h - 1) / 2) / f, np.ones_like(u, float)], -1)
    dc /= np.linalg.norm(dc, axis=-1, keepdims=True)
    return eye, (dc @ np.stack([x, y, z])).astype(np.float32)


def fisheye_rays(size: int, fov_deg: float, eye, target):
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 1.0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    f = (size / 2) / np.radians(fov_deg / 2)
    u, v = np.meshgrid(np.arange(size) - (size - 1) / 2, np.arange(size) - (size - 1) / 2)
    r = np.hypot(u, v)
    th = r / f
    phi = np.arctan2(v, u)
    dc = np.stack([np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)], -1)
    dc[th > np.radians(fov_deg / 2)] = np.nan
    return eye, (dc @ np.stack([x, y, z])).astype(np.float32)


def _time(fn, reps: int) -> float:
    """Best of ``reps`` timed calls after one warm-up (robust to other load on the machine)."""
    fn()
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(out_path: str) -> dict:
    rng = np.random.default_rng(0)
    room = room_scene()
    person = person_scene(rng, id_offset=sum(p.n for p in room.primitives))
    union = Scene(list(room.primitives) + list(person.primitives), lights=room.lights, ambient=room.ambient)
    cams = {
        "pinhole_640x480": pinhole_rays(640, 480, 520.0, (0.2, 0.2, 2.5), (2.5, 2.0, 0.8)),
        "fisheye_512x512": fisheye_rays(512, 175.0, (2.0, 1.8, 1.35), (2.0, 3.0, 0.8)),
    }
    res = {
        "static_primitives": sum(p.n for p in room.primitives),
        "dynamic_primitives": sum(p.n for p in person.primitives),
        "timing": "best of N after a warm-up (the machine is shared)",
    }
    for threads in sorted({1, min(2, os.cpu_count() or 1)}):
        torch.set_num_threads(threads)
        for name, (o, d) in cams.items():
            r = {}
            r["full_union_s"] = _time(lambda: render(union, o, d), 3)
            r["static_layer_s"] = _time(lambda: render_static(room, o, d), 2)
            layer = render_static(room, o, d)
            r["dynamic_auto_s"] = _time(lambda: render_dynamic(layer, person), 8)
            full = render(union, o, d)
            ys, xs = np.nonzero(full.instance >= person.id_offset)
            roi = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
            r["roi"] = roi
            r["roi_px"] = (roi[2] - roi[0]) * (roi[3] - roi[1])
            r["dynamic_roi_s"] = _time(lambda: render_dynamic(layer, person, roi), 8)
            r["dynamic_roi_fps"] = 1.0 / r["dynamic_roi_s"]
            r["full_fps"] = 1.0 / r["full_union_s"]
            res[f"{name}_threads{threads}"] = r
    res["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(res, indent=1))
    os.makedirs(os.path.dirname(out_path) or ".", exist_ok=True)
    with open(out_path, "w") as f:
        json.dump(res, f, indent=1)
    return res


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "bench/results/render.json")
