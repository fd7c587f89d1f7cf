"""What a free hand does: continuous finger motion between gesture keyposes.

A hand that holds nothing (the scripts' ``relaxed`` grasp: walking, standing, sitting between
tasks) is not frozen in one pose. :class:`FreeHand` moves it through a stream of *segments*,
each a minimum-jerk transition (0.3–0.6 s, finger speeds below ~750 deg/s) from the current pose to a keypose of
:data:`reach.synth.grasps.GESTURE_POSES` (or relaxed / open / flat / point) and a hold, some with
a periodic motion on top (typing taps, scratching, a bye-bye wave of the fingers) or a chain of
keyposes (counting on the fingers: one to five). Which keypose comes next is drawn from the
person's own preferences (a Dirichlet draw per subject) times the body's *context* — ``walk``
(the gait is on), ``sit`` (the pelvis is low) or ``stand`` — so that a posture says something
about the hand, as the paper assumes; the person's tempo scales every duration, and each
keypose instance is jittered, so no two repeats are identical.

Angles are anatomical ``(..., 15, 3)`` (flex, abd, twist; rad; :mod:`reach.synth.grasps`),
templates before the person's style (gain, offset) and the joint-limit clip, which the
evaluator applies to every hand pose alike. Labels name the keypose a frame is closer to in
time: a transition hands over its label at its midpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reach.synth import grasps as G
from reach.synth.activities.transforms import min_jerk

__all__ = ["CONTEXTS", "FREE_HAND_LABELS", "FreeHand", "context_weights"]

CONTEXTS = ("walk", "stand", "sit")

#: Keyposes a segment can hold still, and the choices with a motion on top (each label is its
#: template's name in :func:`reach.synth.grasps.grasp_anatomical`).
_STATIC = (
    "relaxed", "open", "flat", "point", "fist", "half_fist", "spread", "hook", "claw", "thumbs_up",
    "ok", "pinch_air", "count_2", "count_4",
)  # fmt: skip
_DYNAMIC = ("typing", "scratch", "wave", "count")  # periodic motions, and a chain of keyposes
_COUNT = ("point", "count_2", "count_3", "count_4", "spread")
#: Every label a free hand's frames can carry (all in :data:`reach.synth.grasps.GRASP_NAMES`).
FREE_HAND_LABELS: tuple[str, ...] = tuple(dict.fromkeys(_STATIC + _DYNAMIC[:3] + _COUNT))

# Context weights (before the person's preferences): a walking hand mostly swings loosely, a
# sitting one types, rests and scratches, a standing one gestures.
_CONTEXT_WEIGHTS = {
    "walk": {"relaxed": 3.0, "half_fist": 2.0, "open": 1.0, "hook": 1.0, "flat": 0.6, "fist": 0.6, "point": 0.3},
    "sit": {"typing": 2.0, "relaxed": 1.2, "flat": 1.2, "scratch": 1.0, "count": 0.6, "half_fist": 0.8, "ok": 0.4},
    "stand": {},  # every keypose alike
}
_DEFAULT_WEIGHT = {"walk": 0.08, "sit": 0.3, "stand": 1.0}


def context_weights(context: str) -> np.ndarray:
    """``(len(_STATIC) + len(_DYNAMIC),)`` unnormalised choice weights of ``context``."""
    if context not in CONTEXTS:
        raise ValueError(f"context: expected one of {CONTEXTS}, got {context!r}")
    table = _CONTEXT_WEIGHTS[context]
    return np.array([table.get(k, _DEFAULT_WEIGHT[context]) for k in _STATIC + _DYNAMIC])


@dataclass
class _Segment:
    label: str
    target: np.ndarray  # (15, 3)
    n_trans: int  # frames
    n_hold: int
    motion: str | None  # periodic motion on top of the hold: typing / scratch / wave


def _motion(kind: str | None, t: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Periodic finger motion ``(len(t), 15, 3)`` at times ``t`` (s) of the hold; ``phase (4,)``
    per finger (index, middle, ring, pinky) offsets (rad)."""
    out = np.zeros((len(t), 15, 3))
    if kind is None:
        return out
    rows = {"index": 0, "middle": 3, "ring": 9, "pinky": 6}  # first row of each finger (MCP)
    for f, r in enumerate(rows.values()):
        if kind == "typing":  # taps: half-wave rectified, each finger its own phase
            a = 0.30 * np.maximum(np.sin(2 * np.pi * 3.5 * t + phase[f]), 0.0) ** 2
            out[:, r, 0] += a
            out[:, r + 1, 0] += 0.8 * a
        elif kind == "scratch":  # all fingers together, curling and extending
            a = 0.35 * np.sin(2 * np.pi * 3.0 * t + 0.2 * f)
            out[:, r, 0] += 0.5 * a
            out[:, r + 1, 0] += a
            out[:, r + 2, 0] += 0.7 * a
        elif kind == "wave":  # bye-bye: the fingers fold at the knuckles
            out[:, r, 0] += 0.55 * (1 - np.cos(2 * np.pi * 2.2 * t - 0.25 * f))
    return out


class FreeHand:
    """The finger-motion stream of one free hand; state carries over between calls.

    ``rng`` drives the stream; ``prefs`` ``(n_choices,)`` the person's preferences over the
    keyposes (:func:`person_prefs`); ``tempo`` scales durations; ``fps`` the motion grid rate.
    """

    def __init__(self, rng: np.random.Generator, prefs: np.ndarray, tempo: float, fps: float):
        self.rng, self.prefs, self.tempo, self.fps = rng, np.asarray(prefs, dtype=np.float64), float(tempo), float(fps)
        self.pose = G.grasp_anatomical("relaxed")
        self.label = "relaxed"
        self.queue: list[_Segment] = []
        self.seg: _Segment | None = None
        self.k = 0  # frames into self.seg
        self.start = self.pose
        self.phase = rng.uniform(0, 2 * np.pi, 4)
        self.last_choice = ""

    @staticmethod
    def person_prefs(rng: np.random.Generator) -> np.ndarray:
        """A person's keypose preferences: Dirichlet(1) over the choices, floored so that
        nothing is impossible."""
        p = rng.dirichlet(np.ones(len(_STATIC) + len(_DYNAMIC)))
        return 0.25 / len(p) + p

    def _frames(self, lo: float, hi: float) -> int:
        return max(1, int(round(self.rng.uniform(lo, hi) * self.tempo * self.fps)))

    def _jittered(self, name: str) -> np.ndarray:
        g = G.grasp_anatomical(name).copy()
        g[:, 0] += self.rng.normal(0.0, 0.08, 15)
        g[:, 1] += self.rng.normal(0.0, 0.03, 15)
        return G.clip_to_limits(g)

    def _plan(self, context: str) -> None:
        w = context_weights(context) * self.prefs
        choices = _STATIC + _DYNAMIC
        w = np.where(np.array(choices) == self.last_choice, 0.15 * w, w)
        pick = choices[int(self.rng.choice(len(choices), p=w / w.sum()))]
        self.last_choice = pick
        if pick == "count":
            for name in _COUNT:
                self.queue.append(
                    _Segment(name, self._jittered(name), self._frames(0.3, 0.45), self._frames(0.2, 0.45), None)
                )
            return
        motion = pick if pick in _DYNAMIC else None
        hold = (0.8, 2.0) if motion else (0.3, 1.6)
        self.queue.append(_Segment(pick, self._jittered(pick), self._frames(0.32, 0.6), self._frames(*hold), motion))

    def take(self, n: int, context: str) -> tuple[np.ndarray, np.ndarray]:
        """The next ``n`` frames: anatomical angles ``(n, 15, 3)`` and labels ``(n,)``."""
        out = np.empty((n, 15, 3))
        labels = np.empty(n, dtype="<U24")
        i = 0
        while i < n:
            if self.seg is None or self.k >= self.seg.n_trans + self.seg.n_hold:
                if not self.queue:
                    self._plan(context)
                self.start = self.pose
                self.seg, self.k = self.queue.pop(0), 0
            seg = self.seg
            m = min(n - i, seg.n_trans + seg.n_hold - self.k)
            k = self.k + np.arange(m)
            w = min_jerk(np.clip((k + 1) / seg.n_trans, 0.0, 1.0))
            base = self.start + w[:, None, None] * (seg.target - self.start)
            hold_t = np.maximum(k - seg.n_trans, 0) / self.fps
            left_t = (seg.n_trans + seg.n_hold - 1 - k) / self.fps
            ramp = np.clip(np.minimum(hold_t, left_t) / 0.2, 0.0, 1.0)[:, None, None]  # motion eases in and out
            out[i : i + m] = base + ramp * _motion(seg.motion, hold_t, self.phase)
            labels[i : i + m] = np.where(k + 1 >= seg.n_trans / 2, seg.label, self.label)
            self.k += m
            i += m
            if self.k >= seg.n_trans + seg.n_hold:
                self.pose, self.label = seg.target, seg.label
        return out, labels
