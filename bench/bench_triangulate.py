"""Benchmark of reach.geometry.robust_triangulation: speed and accuracy on a synthetic room.

Usage: python bench/bench_triangulate.py [--write] [--points N]
       (--write: also write bench/results/triangulate.json)

Room 6 x 5 x 2.6 m; C pinhole cameras (640x480, f = 350 px, no distortion) at 1.8-2.5 m on the
walls looking at the room centre; points uniform in the room (0.3-2.0 m high). A view is present
when the point projects into the image; 2D noise N(0, 2 px) per axis; 20 % of the present views
are outliers: half aim at a point on another (inlier) camera's ray 0.4-1.5 m off the true depth
(the pair meets exactly: epipolar outlier), half at a point 0.3-1.5 m away in a random direction.
Speed: points/s of both robust methods and of plain weighted DLT on the same rays, best of N
timed calls after a warm-up (the machine is shared), one and two torch threads.
Accuracy (consensus and paper): median / p90 3D error [mm] over accepted points, acceptance rate,
and inlier-flag precision/recall against the truth, at the module's default thresholds.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import torch

from reach.geometry.cameras import PinholeCamera
from reach.geometry.robust_triangulation import DEFAULT_ACCEPT_M, DEFAULT_TAU_M, triangulate_robust
from reach.geometry.triangulate import triangulate_rays_dlt

ROOM = np.array([6.0, 5.0, 2.6])


def look_at(center, target) -> tuple[np.ndarray, np.ndarray]:
    """cam_from_world (R, t) of a camera at ``center`` looking at ``target`` (world z up)."""
    z = (target - center) / np.linalg.norm(target - center)
    x = np.cross(z, [0.0, 0, 1])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ center


def wall_rig(rng: np.random.Generator, n_cams: int, f: float = 350.0) -> list[PinholeCamera]:
    """``n_cams`` 640x480 cameras on the four walls (cycled), 1.8-2.5 m high, looking into the room."""
    K = np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]])
    cams = []
    for i in range(n_cams):
        s, z = rng.uniform(0.1, 0.9), rng.uniform(1.8, 2.5)
        c = [
            np.array([s * ROOM[0], 0.05, z]),
            np.array([ROOM[0] - 0.05, s * ROOM[1], z]),
            np.array([s * ROOM[0], ROOM[1] - 0.05, z]),
            np.array([0.05, s * ROOM[1], z]),
        ][i % 4]
        target = np.array([ROOM[0] / 2, ROOM[1] / 2, 0.9]) + rng.normal(0, 0.4, 3)
        cams.append(PinholeCamera(640, 480, K, np.zeros(5), *look_at(c, target)))
    return cams


def synthetic_rays(
    rng: np.random.Generator, cams: list[PinholeCamera], n_points: int, noise_px: float = 2.0, outlier_frac: float = 0.2
) -> dict:
    """Rays of random room points: origins/dirs (P, C, 3), weights (P, C) (0 = not in the image),
    truth X (P, 3) and outlier (P, C) bool (``epipolar`` (P, C) marks the epipolar kind)."""
    X = rng.uniform([0.5, 0.5, 0.3], ROOM - [0.5, 0.5, 0.6], (n_points, 3))
    P, C = n_points, len(cams)
    O = np.broadcast_to(np.stack([c.center for c in cams]), (P, C, 3)).copy()
    D = np.full((P, C, 3), np.nan)
    present = np.zeros((P, C), bool)
    for j, cam in enumerate(cams):
        uv, v = cam.project(X, return_valid=True)
        present[:, j] = v & cam.in_image(uv)
        uv = uv + rng.normal(0, noise_px, uv.shape)
        D[:, j] = cam.pixel_rays_world(uv)[1]
    outlier = present & (rng.random((P, C)) < outlier_frac)
    epipolar = np.zeros((P, C), bool)
    for p, j in zip(*np.nonzero(outlier)):
        others = np.flatnonzero(present[p] & ~outlier[p])
        if len(others) and rng.random() < 0.5:  # on another camera's (noisy) ray, off the true depth
            a = rng.choice(others)
            depth = np.dot(X[p] - O[p, a], D[p, a]) + rng.choice([-1, 1]) * rng.uniform(0.4, 1.5)
            Y = O[p, a] + max(depth, 0.3) * D[p, a]
            epipolar[p, j] = True
        else:
            u = rng.normal(size=3)
            Y = X[p] + rng.uniform(0.3, 1.5) * u / np.linalg.norm(u)
        D[p, j] = (Y - O[p, j]) / np.linalg.norm(Y - O[p, j])
    W = np.where(present, rng.uniform(0.5, 1.0, (P, C)), 0.0)
    return {"origins": O, "dirs": D, "weights": W, "X": X, "outlier": outlier, "epipolar": epipolar}


def accuracy(res, data) -> dict:
    """Median/p90 error [mm] and gross (> 20 cm) rate over accepted points, acceptance rate,
    inlier-flag precision/recall against the truth (over accepted points)."""
    err = np.linalg.norm(res.points - data["X"], axis=-1)[res.ok] * 1e3
    good = (data["weights"] > 0) & ~data["outlier"]
    inl = res.inliers[res.ok]
    return {
        "accept_rate": float(res.ok.mean()),
        "median_err_mm": float(np.median(err)) if len(err) else float("nan"),
        "p90_err_mm": float(np.percentile(err, 90)) if len(err) else float("nan"),
        "gross_20cm_frac_of_accepted": float((err > 200).mean()) if len(err) else float("nan"),
        "within_5cm_of_all": float((np.linalg.norm(res.points - data["X"], axis=-1) < 0.05).mean()),
        "inlier_precision": float((inl & good[res.ok]).sum() / max(1, inl.sum())),
        "inlier_recall": float((inl & good[res.ok]).sum() / max(1, good[res.ok].sum())),
    }


def _time(fn, reps: int) -> float:
    """Best of ``reps`` timed calls after one warm-up (robust to other load on the machine)."""
    fn()
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(n_points: int = 2000, write: bool = False) -> dict:
    res: dict = {
        "n_points": n_points,
        "tau_m": DEFAULT_TAU_M,
        "accept_m": DEFAULT_ACCEPT_M,
        "noise_px": 2.0,
        "outlier_frac": 0.2,
        "timing": "best of 3 after a warm-up (the machine is shared)",
    }
    for n_cams in (4, 16):
        rng = np.random.default_rng(n_cams)
        data = synthetic_rays(rng, wall_rig(rng, n_cams), n_points)
        O, D, W = (torch.from_numpy(data[k]) for k in ("origins", "dirs", "weights"))
        r = {"mean_views_present": float((data["weights"] > 0).sum(1).mean())}
        for method in ("consensus", "paper"):
            out = triangulate_robust(data["origins"], data["dirs"], data["weights"], method=method)
            r[method] = accuracy(out, data)
        # the triangulate stage's default: a joint needs 3 agreeing cameras (triangulate.min_views)
        out = triangulate_robust(data["origins"], data["dirs"], data["weights"], method="consensus", min_views=3)
        r["consensus_min_views3"] = accuracy(out, data)
        dlt = triangulate_rays_dlt(data["origins"], data["dirs"], data["weights"])
        r["plain_dlt_median_err_mm"] = float(np.nanmedian(np.linalg.norm(dlt - data["X"], axis=-1)) * 1e3)
        for threads in sorted({1, min(2, os.cpu_count() or 1)}):
            torch.set_num_threads(threads)
            for method in ("consensus", "paper"):
                s = _time(lambda: triangulate_robust(O, D, W, method=method), 3)
                r[f"{method}_points_per_s_threads{threads}"] = n_points / s
            r[f"plain_dlt_points_per_s_threads{threads}"] = n_points / _time(lambda: triangulate_rays_dlt(O, D, W), 3)
        res[f"cams{n_cams}"] = r
    print(json.dumps(res, indent=1))
    if write:
        os.makedirs("bench/results", exist_ok=True)
        with open("bench/results/triangulate.json", "w") as f:
            json.dump(res, f, indent=1)
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write bench/results/triangulate.json")
    ap.add_argument("--points", type=int, default=2000)
    a = ap.parse_args()
    main(a.points, a.write)
