"""params.yaml → typed config: defaults, validation errors that name the key, overlays."""

from pathlib import Path

import pytest
import yaml

from reach.params import Params, ParamsError, apply_overlay, flatten, load_params, parse_params

ROOT = Path(__file__).resolve().parents[1]


def test_repository_params_and_profiles_validate():
    cfg = load_params(ROOT / "params.yaml")
    assert isinstance(cfg, Params)
    for profile in sorted((ROOT / "profiles").glob("*.yaml")):
        raw = apply_overlay(yaml.safe_load((ROOT / "params.yaml").read_text()), yaml.safe_load(profile.read_text()))
        parse_params(raw, src=str(profile))


def test_defaults_fill_missing_sections():
    cfg = parse_params({})
    assert cfg == Params()
    assert cfg.synth.fps > 0


@pytest.mark.parametrize(
    "raw, message",
    [
        ({"synth": {"fpss": 30}}, "synth.fpss: unknown key"),
        ({"bogus": {}}, "bogus: unknown key"),
        ({"synth": {"fps": "fast"}}, "synth.fps: expected a number"),
        ({"synth": {"fps": 0}}, "synth.fps: expected a number >= 1.0 and <= 240.0, got 0.0"),
        ({"synth": {"n_subjects": 2.5}}, "synth.n_subjects: expected an integer"),
        ({"synth": {"n_subjects": True}}, "synth.n_subjects: expected an integer"),
        ({"synth": {"rooms": []}}, "synth.rooms: expected at least 1"),
        ({"synth": {"rooms": ["a", "a"]}}, "synth.rooms: items must be unique"),
        ({"synth": {"duration_s": float("nan")}}, "synth.duration_s: expected a finite number"),
        ({"base": 3}, "base: expected a mapping"),
    ],
)
def test_bad_values_name_the_key(raw, message):
    with pytest.raises(ParamsError) as err:
        parse_params(raw, src="params.yaml")
    assert str(err.value).startswith("params.yaml: ")
    assert message in str(err.value)


def test_load_params_errors_name_the_file(tmp_path):
    with pytest.raises(ParamsError, match="missing.yaml: file not found"):
        load_params(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("synth: [unclosed\n")
    with pytest.raises(ParamsError, match="bad.yaml: not valid YAML"):
        load_params(bad)


def test_overlay_and_flatten():
    merged = apply_overlay({"a": {"b": 1, "c": 2}, "d": [1]}, {"a": {"b": 5}, "d": [2, 3]})
    assert merged == {"a": {"b": 5, "c": 2}, "d": [2, 3]}
    assert flatten(merged) == {"a.b": 5, "a.c": 2, "d": [2, 3]}
