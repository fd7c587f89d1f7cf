"""Subjects of the synthetic twin: body size and build, hand size, appearance, motion style.

Hand length (wrist crease to middle fingertip) follows height (Drillis & Contini: 0.108 H)
with individual noise; hand width (breadth across the MCP joints) is ~0.45 of the length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reach.synth.skeleton import BUILDS, Skeleton, make_skeleton

__all__ = ["Subject", "make_subject", "make_subjects", "HEIGHT_RANGE", "HAND_LENGTH_RANGE"]

HEIGHT_RANGE = (1.50, 1.90)
HAND_LENGTH_RANGE = (0.16, 0.21)

_SKIN = np.array(
    [
        [0.95, 0.80, 0.69],
        [0.87, 0.68, 0.55],
        [0.76, 0.57, 0.42],
        [0.62, 0.44, 0.31],
        [0.45, 0.31, 0.21],
        [0.33, 0.22, 0.15],
    ]
)
_CLOTHES = np.array(
    [
        [0.15, 0.18, 0.30],
        [0.35, 0.35, 0.38],
        [0.55, 0.12, 0.12],
        [0.12, 0.35, 0.20],
        [0.75, 0.72, 0.65],
        [0.10, 0.10, 0.10],
        [0.40, 0.28, 0.18],
        [0.30, 0.45, 0.62],
        [0.55, 0.50, 0.20],
        [0.45, 0.25, 0.45],
    ]
)
_HAIR = np.array([[0.05, 0.04, 0.03], [0.25, 0.16, 0.09], [0.45, 0.32, 0.18], [0.60, 0.58, 0.55]])
_SHOES = np.array([[0.06, 0.06, 0.07], [0.85, 0.85, 0.82], [0.30, 0.18, 0.10], [0.15, 0.20, 0.35], [0.55, 0.10, 0.08]])


@dataclass(frozen=True)
class Subject:
    """One participant. Lengths in metres, colours linear RGB in [0, 1].

    ``betas (10,)`` are the hand-shape coefficients handed to the hand layer (standard-normal
    prior, drawn per subject); the physical hand size is ``hand_length_m`` / ``hand_width_m``
    (the integrator scales the rendered hand to it, as the paper scales its annotations).
    ``tempo`` scales phase durations (< 1 = faster), ``walk_speed`` is m/s, ``handedness``
    'right' or 'left' chooses the hand that does single-handed tasks.
    """

    subject_id: str
    sex: str
    age: int
    height_m: float
    build: str
    hand_length_m: float
    hand_width_m: float
    handedness: str
    betas: np.ndarray
    skin_rgb: np.ndarray
    top_rgb: np.ndarray
    trousers_rgb: np.ndarray
    hair_rgb: np.ndarray
    tempo: float
    walk_speed: float
    seed: int

    def skeleton(self) -> Skeleton:
        return make_skeleton(self.height_m, self.build, self.sex)

    @property
    def shoe_rgb(self) -> np.ndarray:
        """The shoes' colour, drawn from the subject's own ``seed`` (so adding it changed no
        other draw)."""
        return _SHOES[np.random.default_rng([self.seed, 5]).integers(len(_SHOES))].copy()

    @property
    def dominant(self) -> str:
        return self.handedness

    @property
    def non_dominant(self) -> str:
        return "left" if self.handedness == "right" else "right"

    def to_subject_json(self) -> dict:
        """The capture layout's ``subject.json`` content (plain JSON types)."""
        return {
            "subject_id": self.subject_id,
            "height_m": round(float(self.height_m), 4),
            "hand_length_m": round(float(self.hand_length_m), 4),
            "hand_width_m": round(float(self.hand_width_m), 4),
            "sex": self.sex,
            "build": self.build,
        }


def make_subject(index: int, rng: np.random.Generator, sex: str | None = None) -> Subject:
    """Draw subject ``index`` (id ``s{index+1:02d}``) from ``rng``."""
    if sex is None:
        sex = "male" if rng.random() < 0.54 else "female"
    if sex not in ("female", "male"):
        raise ValueError(f"sex: expected 'female' or 'male', got {sex!r}")
    mean, sd = (1.76, 0.065) if sex == "male" else (1.63, 0.06)
    h = float(np.clip(rng.normal(mean, sd), *HEIGHT_RANGE))
    build = str(rng.choice(list(BUILDS), p=[0.3, 0.45, 0.25]))
    hl = float(np.clip(0.108 * h + rng.normal(0.0, 0.004), *HAND_LENGTH_RANGE))
    hw = float(
        np.clip(
            hl * rng.normal(0.45 if sex == "male" else 0.44, 0.012) * (1.0 + 0.04 * (BUILDS[build] - 1.0)), 0.065, 0.105
        )
    )
    return Subject(
        subject_id=f"s{index + 1:02d}",
        sex=sex,
        age=int(rng.integers(20, 70)),
        height_m=h,
        build=build,
        hand_length_m=hl,
        hand_width_m=hw,
        handedness="left" if rng.random() < 0.12 else "right",
        betas=np.clip(rng.normal(0.0, 0.8, 10), -2.5, 2.5),
        skin_rgb=np.clip(_SKIN[rng.integers(len(_SKIN))] * rng.uniform(0.95, 1.05), 0, 1),
        top_rgb=_CLOTHES[rng.integers(len(_CLOTHES))].copy(),
        trousers_rgb=_CLOTHES[rng.integers(len(_CLOTHES))].copy() * 0.8,
        hair_rgb=_HAIR[rng.integers(len(_HAIR))].copy(),
        tempo=float(rng.uniform(0.85, 1.2)),
        walk_speed=float(rng.uniform(0.9, 1.3)),
        seed=int(rng.integers(2**31 - 1)),
    )


def make_subjects(n: int = 10, seed: int = 0) -> tuple[Subject, ...]:
    """``n`` subjects drawn deterministically from ``seed``; sexes alternate (about half each)
    so that small sets stay balanced."""
    if int(n) < 1:
        raise ValueError(f"n: expected >= 1, got {n}")
    rng = np.random.default_rng([int(seed), 4_0_2])
    return tuple(make_subject(i, rng, sex="male" if i % 2 == 0 else "female") for i in range(int(n)))
