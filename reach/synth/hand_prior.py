"""The broad hand-pose prior of the perception corpus (``SynthParams.hand_poses: broad``).

A twin take's fingers follow its scripts: one activity's grasp, a few free-hand gestures, so a
1.5 s corpus take shows one or two articulations per hand, and a hand regressor trained on
a hundred such takes sees a few hundred articulations in all: it memorises them instead of
learning to read fingers (``docs/findings.md``, pretrained perception). HaMeR's training data
spans the whole space of hand poses; this prior does the same for our corpus, keeping the body,
the wrist and the held objects of the take and redrawing only the articulation:

- a *keypose* every 0.15–0.4 s (``hold_s``), each one of the twin's templates
  (:data:`reach.synth.grasps.GRASP_NAMES`, task grasps with a random object size / press)
  under a random person style (flexion gain, per-joint offset) and per-angle jitter, and, one
  time in three, blended towards a uniform draw from the joint-limit box;
- minimum-jerk transitions between them, so consecutive frames move like fingers do (motion
  blur and interpolation stay plausible) while every frame is a new articulation.

Angles are anatomical ``(..., 15, 3)`` (flex, abd, twist; rad) within
:data:`reach.synth.grasps.JOINT_LIMITS`; the result is MANO ``hand_pose`` (flat-hand mean).
"""

from __future__ import annotations

import numpy as np

from reach.synth import grasps as G
from reach.synth.activities.transforms import min_jerk

__all__ = ["broad_hand_poses", "broad_keypose"]

_JITTER_RAD = 0.18  # per-angle jitter of a template keypose
_UNIFORM_SHARE = 1.0 / 3.0  # keyposes blended towards a uniform draw from the joint-limit box


def broad_keypose(rng: np.random.Generator, hand_length: float) -> tuple[str, np.ndarray]:
    """One keypose of the broad prior: its template's name and anatomical angles ``(15, 3)``."""
    name = str(rng.choice(G.GRASP_NAMES))
    param = None
    if name == "power":
        param = float(rng.uniform(0.02, 0.09))  # object diameter (m)
    elif name == "remote":
        param = float(rng.uniform(0.0, 1.0))
    g = G.grasp_anatomical(name, param, hand_length)
    gain = rng.uniform(0.6, 1.3)
    g = g * np.array([gain, 1.0, 1.0]) + rng.normal(0.0, _JITTER_RAD, g.shape)
    if rng.random() < _UNIFORM_SHARE:
        lo, hi = G.JOINT_LIMITS[..., 0], G.JOINT_LIMITS[..., 1]
        w = rng.uniform(0.3, 1.0)
        g = (1 - w) * g + w * rng.uniform(lo, hi)
    return name, G.clip_to_limits(g)


def broad_hand_poses(
    rng: np.random.Generator,
    n: int,
    fps: float,
    side: str,
    hand_length: float,
    hold_s: tuple[float, float] = (0.15, 0.4),
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` frames at ``fps`` (Hz) of one ``side``'s hand under the broad prior.

    Returns ``hand_pose (n, 45)`` (MANO axis-angle, flat-hand mean, of ``side``) and
    ``labels (n,)`` (the template of the keypose each frame is nearer to in time).
    Deterministic in ``rng``.
    """
    if n < 1 or not fps > 0:
        raise ValueError(f"expected n >= 1 and fps > 0, got n={n}, fps={fps}")
    name, prev = broad_keypose(rng, hand_length)
    angles = np.empty((n, 15, 3))
    labels = np.empty(n, dtype=object)
    t = 0
    while t < n:
        step = max(1, int(round(rng.uniform(*hold_s) * fps)))
        nxt_name, nxt = broad_keypose(rng, hand_length)
        s = min_jerk(np.arange(1, step + 1) / step)[:, None, None]
        k = min(step, n - t)
        angles[t : t + k] = ((1 - s) * prev + s * nxt)[:k]
        labels[t : t + k] = np.where(np.arange(1, k + 1) < step / 2, name, nxt_name)
        name, prev, t = nxt_name, nxt, t + k
    return G.anatomical_to_hand_pose(angles, side), labels.astype(str)
