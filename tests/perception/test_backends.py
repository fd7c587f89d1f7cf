"""The perception backend registry: every backend follows its role's interface, says what it
needs, and a missing weight file or extra fails at once with one line naming both."""

from __future__ import annotations

import shutil
import subprocess
import sys
import typing

import numpy as np
import pytest
import torch
from stage_closure import ROOT

from reach import paths
from reach.params import ParamsError
from reach.perception import backends

WEIGHTS = ROOT / paths.PERCEPTION


def test_every_role_has_an_interface_and_the_params_choices_are_registered():
    from reach.params import PerceptionParams

    hints = typing.get_type_hints(PerceptionParams)
    assert set(backends.BACKENDS) == set(backends.ROLE_PROTOCOLS)
    for role, specs in backends.BACKENDS.items():
        assert set(specs) == set(typing.get_args(hints[role])), role
        for name, spec in specs.items():
            assert (spec.role, spec.name) == (role, name) and spec.summary
            assert set(spec.weights) <= set(backends.CHECKPOINTS)


@pytest.mark.parametrize("role", list(backends.BACKENDS))
def test_the_shipped_backends_follow_their_role_interface(role):
    from reach.params import PerceptionParams

    model = backends.load_backend(role, getattr(PerceptionParams(), role), WEIGHTS)  # the default
    assert isinstance(model, backends.ROLE_PROTOCOLS[role])


def test_the_body_backend_follows_its_documented_shapes():
    body = backends.load_backend("body", "reach", WEIGHTS, score_min=0.0)
    frames = np.zeros((2, 120, 160, 3), np.uint8)
    frames[:, 30:100, 70:90] = 200
    bg = np.zeros((120, 160, 3), np.uint8) if body.needs_background else None
    out = body(frames, background=bg)
    assert out.person_box.shape == (2, 4) and out.person_score.shape == (2,)
    assert out.keypoints.shape == (2, 17, 3) and out.regions.shape == (2, 4)


def test_the_body_backend_crops_the_body_model_at_the_detectors_box():
    """One body-model pass, on the crop region of the detector's box: keypoints and region are
    the body model's own on that crop."""
    from reach.perception import body_model as bm

    body = backends.load_backend("body", "reach", WEIGHTS, score_min=0.0)
    frames = np.zeros((2, 120, 160, 3), np.uint8)
    frames[:, 30:100, 70:90] = 200
    bg = np.zeros((120, 160, 3), np.uint8) if body.needs_background else None
    det_box = backends.detect_people(body.detector, body.body.cfg, frames, bg)[0]
    out = body(frames, background=bg)
    np.testing.assert_allclose(out.person_box, det_box)
    np.testing.assert_allclose(out.regions, bm.crop_box(body.body.cfg, det_box))
    alone = bm.predict_frames(body.body, frames, det_box)
    np.testing.assert_allclose(out.keypoints, alone.keypoints, atol=1e-5)


def test_the_reach_body_features_are_the_body_models_own_map():
    """``body_features: reach`` against the body model run by hand on the same crops."""
    from reach.perception.nets import to_tensor

    features = backends.load_backend("body_features", "reach", WEIGHTS)
    body = backends.load_backend("body", "reach", WEIGHTS).body
    rng = np.random.default_rng(0)
    crops = rng.integers(0, 256, (3, *features.crop_hw, 3), dtype=np.uint8)
    out = features(crops)
    h, w = features.crop_hw
    assert out.shape == (3, features.channels, -(-h // 16), -(-w // 16)) and out.dtype == torch.float32
    assert features.crop_hw == tuple(body.cfg.crop_hw) and features.channels == body.cfg.feature_channels
    with torch.no_grad():
        ref = body.eval()(to_tensor(crops))["features"]
    torch.testing.assert_close(out, ref)
    assert not out.requires_grad
    with pytest.raises(ValueError, match=r"body_features 'reach': expected crops \(N, \d+, \d+, 3\) uint8"):
        features(crops[:, :-1])


def test_a_missing_weight_file_is_one_line_naming_it_and_the_backend(tmp_path):
    for file in backends.CHECKPOINTS.values():
        shutil.copy(WEIGHTS / file, tmp_path / file)
    (tmp_path / "body.pt").unlink()
    with pytest.raises(backends.BackendUnavailable) as err:
        backends.load_backend("body", "reach", tmp_path)
    msg = str(err.value)
    assert "\n" not in msg and "body backend 'reach'" in msg and str(tmp_path / "body.pt") in msg
    assert isinstance(err.value, ParamsError)  # the CLI's one-line exit 1
    assert backends.load_backend("hand_detector", "reach", tmp_path) is not None  # the others still load


def test_a_missing_extra_is_one_line_naming_the_extra_and_the_backend(monkeypatch):
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # what an absent package looks like to importlib
    for role in ("body", "segmentation", "hand_detector"):
        with pytest.raises(backends.BackendUnavailable, match=rf"^{role} backend 'mediapipe': .*reach\[mediapipe\]"):
            backends.load_backend(role, "mediapipe", WEIGHTS)
    assert backends.BACKENDS["body"]["mediapipe"].missing(WEIGHTS) and not backends.BACKENDS["body"]["reach"].missing(
        WEIGHTS
    )


def _backends_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "reach.cli", "backends", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


def test_reach_backends_lists_every_backend_and_fails_when_a_chosen_one_is_missing(tmp_path):
    ok = _backends_cli()
    assert ok.returncode == 0, ok.stderr
    rows = [line for line in ok.stdout.splitlines() if line.startswith("| ") and not line.startswith("| role")]
    listed = {(r.split(" | ")[0][2:], r.split(" | ")[1].removesuffix(" *")) for r in rows}
    assert listed == {(role, name) for role, specs in backends.BACKENDS.items() for name in specs}
    assert sum(" * |" in r for r in rows) == len(backends.BACKENDS)  # one chosen per role
    bad = _backends_cli("--perception", str(tmp_path))
    assert bad.returncode == 1
    assert f"body backend 'reach': weight file {tmp_path / 'person_detector.pt'} does not exist" in bad.stderr


def test_the_baselines_body_model_is_the_one_every_body_backend_carries(tmp_path):
    """``load_body_model``: the pretrained body model the ArcticNets start from, read without
    building a ``body`` backend (and so without MediaPipe or ViTPose)."""
    model = backends.load_body_model(WEIGHTS)
    carried = backends.load_backend("body", "reach", WEIGHTS).body
    for (k, a), (k2, b) in zip(model.state_dict().items(), carried.state_dict().items()):
        assert k == k2 and torch.equal(a, b), k
    with pytest.raises(backends.BackendUnavailable, match=rf"weight file {tmp_path / 'body.pt'} does not exist"):
        backends.load_body_model(tmp_path)
