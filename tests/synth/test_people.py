"""Tests of the twin's subjects."""

import json

import numpy as np
import pytest

from reach.synth.people import HAND_LENGTH_RANGE, HEIGHT_RANGE, make_subjects
from reach.synth.skeleton import BUILDS

SUBJECTS = make_subjects(40, seed=3)


def test_default_has_ten_deterministic_subjects():
    a, b = make_subjects(), make_subjects()
    assert len(a) == 10
    assert [s.to_subject_json() for s in a] == [s.to_subject_json() for s in b]
    np.testing.assert_array_equal(a[3].betas, b[3].betas)
    assert [s.to_subject_json() for s in make_subjects(10, seed=1)] != [s.to_subject_json() for s in a]
    assert len({s.subject_id for s in SUBJECTS}) == len(SUBJECTS)
    with pytest.raises(ValueError, match="n"):
        make_subjects(0)


def test_ranges_and_variety():
    h = np.array([s.height_m for s in SUBJECTS])
    hl = np.array([s.hand_length_m for s in SUBJECTS])
    hw = np.array([s.hand_width_m for s in SUBJECTS])
    assert h.min() >= HEIGHT_RANGE[0] and h.max() <= HEIGHT_RANGE[1] and np.ptp(h) > 0.2
    assert hl.min() >= HAND_LENGTH_RANGE[0] and hl.max() <= HAND_LENGTH_RANGE[1]
    assert np.corrcoef(h, hl)[0, 1] > 0.7  # hand length follows height
    assert np.all((hw > 0.38 * hl) & (hw < 0.52 * hl))
    assert {s.build for s in SUBJECTS} == set(BUILDS)
    assert {s.sex for s in SUBJECTS} == {"female", "male"}
    m = np.mean([s.height_m for s in SUBJECTS if s.sex == "male"])
    f = np.mean([s.height_m for s in SUBJECTS if s.sex == "female"])
    assert m > f
    colours = {tuple(np.round(s.top_rgb, 3)) for s in SUBJECTS}
    assert len(colours) > 4
    for s in SUBJECTS:
        assert s.betas.shape == (10,)
        assert np.all((s.skin_rgb >= 0) & (s.skin_rgb <= 1))
        assert s.handedness in ("left", "right") and s.dominant != s.non_dominant
        sk = s.skeleton()
        assert sk.height == s.height_m and sk.build == s.build


def test_subject_json_fields_are_plain_json():
    d = SUBJECTS[0].to_subject_json()
    assert set(d) == {"subject_id", "height_m", "hand_length_m", "hand_width_m", "sex", "build"}
    assert json.loads(json.dumps(d)) == d
    assert isinstance(d["height_m"], float) and isinstance(d["subject_id"], str)


def test_body_parts_take_the_subjects_colours():
    """Hair, shoes, eyes and skin are coloured apart (a front and a back to every person); the
    shoes are the subject's own, the same on every call, and vary between people."""
    from reach.synth.assemble import body_primitives
    from reach.synth.skeleton import body_geometry, pose_trunk, posture_stand

    s = SUBJECTS[0]
    sk = s.skeleton()
    g = body_geometry(pose_trunk(sk, np.zeros((1, 2)), np.zeros(1), posture_stand(sk)[None]))
    caps, ells = body_primitives(
        g.capsules_a[0],
        g.capsules_b[0],
        g.radii,
        g.capsule_names,
        g.ellipsoid_centres[0],
        g.ellipsoid_axes[0],
        g.ellipsoid_radii,
        g.ellipsoid_names,
        s,
    )
    ell = dict(zip(g.ellipsoid_names, np.asarray(ells.color)))
    cap = dict(zip(g.capsule_names, np.asarray(caps.color)))
    np.testing.assert_allclose(ell["hair"], s.hair_rgb)
    np.testing.assert_allclose(ell["head"], s.skin_rgb)
    np.testing.assert_allclose(ell["nose"], s.skin_rgb)
    np.testing.assert_allclose(cap["l_foot"], s.shoe_rgb)
    np.testing.assert_allclose(cap["l_thigh"], s.trousers_rgb)
    assert ell["l_eye"].max() < 0.1
    np.testing.assert_array_equal(s.shoe_rgb, SUBJECTS[0].shoe_rgb)
    assert len({tuple(x.shoe_rgb) for x in SUBJECTS}) > 2
