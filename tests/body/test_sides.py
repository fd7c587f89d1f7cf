"""Left and right from the room views alone (:mod:`reach.body.sides`): the head's facing against
known skeletons, and the room views of the tiny twin with their labels traded in known frames
and views, some of them in every view at once."""

from __future__ import annotations

import numpy as np
import pytest

from reach.body.coco import MIRROR, NAMES, facing_left, left_axis
from reach.io.capture import WORLD_UP, load_capture
from reach.io.shards import read_arrays
from reach.synth.truth import interp_at
from reach.tokens.build import view_sides

IDX = {n: i for i, n in enumerate(NAMES)}


def _standing(forward: np.ndarray) -> np.ndarray:
    """``(17, 3)`` a person at the origin facing ``forward`` (horizontal), z up: shoulders, hips
    and ears on their left/right, the nose and eyes ahead of the ears."""
    f = np.asarray(forward, float) / np.linalg.norm(forward)
    left = np.cross([0.0, 0.0, 1.0], f)
    J = np.zeros((17, 3))
    for part, half, z in (("shoulder", 0.2, 1.45), ("hip", 0.15, 0.95), ("ear", 0.08, 1.65), ("eye", 0.03, 1.68)):
        J[IDX[f"left_{part}"]] = half * left + [0, 0, z]
        J[IDX[f"right_{part}"]] = -half * left + [0, 0, z]
    J[IDX["left_eye"]] += 0.09 * f
    J[IDX["right_eye"]] += 0.09 * f
    J[IDX["nose"]] = 0.11 * f + [0, 0, 1.62]
    for part, z in (("elbow", 1.15), ("wrist", 0.9), ("knee", 0.5), ("ankle", 0.08)):
        J[IDX[f"left_{part}"]] = 0.2 * left + [0, 0, z]
        J[IDX[f"right_{part}"]] = -0.2 * left + [0, 0, z]
    return J


def test_facing_left_reads_the_head_whatever_the_labels_say():
    forward = np.array([0.6, 0.8, 0.0])
    J = _standing(forward)
    swapped = J[list(MIRROR)]
    want = np.cross([0.0, 0.0, 1.0], forward)
    no_nose, no_ears, no_front = J.copy(), J.copy(), J.copy()
    no_nose[IDX["nose"]] = np.nan
    no_ears[[IDX["left_ear"], IDX["right_ear"]]] = np.nan
    no_front[[IDX["nose"], IDX["left_eye"]]] = np.nan
    got = facing_left(np.stack([J, swapped, no_nose, no_ears, no_front]), WORLD_UP)
    for row in got[:4]:
        np.testing.assert_allclose(row, want, atol=1e-12)
    assert np.isnan(got[4]).all()
    # the labels' own left agrees with the head's only when the labels are right
    axes = left_axis(np.stack([J, swapped]))
    assert axes[0] @ want > 0 > axes[1] @ want
    # a head looking straight down gives no facing
    down = J.copy()
    down[IDX["nose"]] = down[[IDX["left_ear"], IDX["right_ear"]]].mean(0) - [0, 0, 0.1]
    assert np.isnan(facing_left(down[None], WORLD_UP)).all()


def _room_keypoints(root, take, stride=2):
    """The take's room cameras and, per camera, the truth's COCO keypoints projected at the same
    times ``(Q, 17, 3)`` (x, y, confidence 1)."""
    cap = load_capture(root / "captures" / take)
    hands = read_arrays(root / "truth" / take / "hands", columns=["time", "body_joints"])
    t = hands["time"][::stride]
    J = interp_at(hands["time"], hands["body_joints"], t)[:, :17]
    cams = [cap.room_camera(c) for c in cap.room_camera_ids]
    kps = []
    for cam in cams:
        uv = cam.project(J.reshape(-1, 3)).reshape(len(t), 17, 2)
        kps.append(np.concatenate([uv, np.ones((len(t), 17, 1))], -1))
    return cams, kps


@pytest.mark.parametrize("case", ["run", "run_without_face", "every_frame"])
def test_view_sides_puts_every_view_on_the_persons_sides(tiny_twin, case):
    """Each view's labels traded in 30 % of its frames at random, and in every view at once for
    a run of frames (what a detector that sees the person from behind in every camera does; the
    views' agreement cannot tell it) or for the whole take (then only the head's facing can): the
    views to trade back are exactly those. With the face hidden in the middle of the run, the
    frames on either side carry it."""
    root, _ = tiny_twin
    take = sorted((root / "captures").iterdir())[0].name
    cams, kps = _room_keypoints(root, take)
    Q, C = len(kps[0]), len(cams)
    rng = np.random.default_rng(3)
    traded = rng.random((Q, C)) < 0.3
    if case == "every_frame":
        traded[:] = True
    else:
        traded[Q // 3 : Q // 3 + 8] = True
    detected = []
    for c, kp in enumerate(kps):
        kp = kp.copy()
        kp[traded[:, c]] = kp[traded[:, c]][:, list(MIRROR)]
        if case == "run_without_face":
            hidden = np.arange(Q // 3 + 2, Q // 3 + 6)
            face = [IDX[n] for n in ("nose", "left_eye", "right_eye", "left_ear", "right_ear")]
            kp[np.ix_(hidden, face, [0, 1])] = np.nan
            kp[np.ix_(hidden, face, [2])] = 0.0
        detected.append(kp)
    got = view_sides(cams, detected, conf_min=0.3)
    assert got.shape == (Q, C) and got.dtype == bool
    np.testing.assert_array_equal(got, traded)


def test_view_sides_keeps_a_lone_view_and_frames_without_a_person(tiny_twin):
    """One camera has nothing to agree with: its labels stand. Frames where no view sees the
    person are never traded."""
    root, _ = tiny_twin
    take = sorted((root / "captures").iterdir())[0].name
    cams, kps = _room_keypoints(root, take)
    for kp in kps:
        kp[5:9, :, :2] = np.nan
        kp[5:9, :, 2] = 0.0
    assert not view_sides(cams[:1], kps[:1], conf_min=0.3).any()
    assert not view_sides(cams, kps, conf_min=0.3).any()
