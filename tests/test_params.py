"""params.yaml → typed config: defaults, validation errors that name the key, overlays."""

import re
from pathlib import Path

import pytest
import yaml

from reach.params import (
    Params,
    ParamsError,
    apply_profile,
    check_profile,
    flatten,
    load_params,
    parse_params,
    read_yaml,
    to_plain,
)

ROOT = Path(__file__).resolve().parents[1]


def test_repository_params_and_profiles_validate():
    cfg = load_params(ROOT / "params.yaml")
    assert isinstance(cfg, Params)
    for profile in sorted((ROOT / "profiles").glob("*.yaml")):
        parse_params(apply_profile(read_yaml(ROOT / "params.yaml"), read_yaml(profile), str(profile)), src=str(profile))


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
        ({"pretrain": {"hand_detector_widths": [8, 16, 24]}}, "pretrain.hand_detector_widths: expected at least 4"),
    ],
)
def test_bad_values_name_the_key(raw, message):
    with pytest.raises(ParamsError) as err:
        parse_params(raw, src="params.yaml")
    assert str(err.value).startswith("params.yaml: ")
    assert message in str(err.value)


@pytest.mark.parametrize(
    "raw, message",
    [
        ({"pretrain": {"hand_detector_widths": [8, 16, 24, 32, 48]}}, "pretrain.hand_detector_widths: expected 4"),
        ({"pretrain": {"hand_detector_input": 200}}, "pretrain.hand_detector_input: expected a multiple of 16"),
        ({"pretrain": {"person_detector_input": [180, 240, 320]}}, "pretrain.person_detector_input: expected"),
    ],
)
def test_inconsistent_values_name_the_key(raw, message):
    with pytest.raises(ParamsError, match=message):
        parse_params(raw, src="params.yaml")


def test_load_params_errors_name_the_file(tmp_path):
    with pytest.raises(ParamsError, match="missing.yaml: file not found"):
        load_params(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("synth: [unclosed\n")
    with pytest.raises(ParamsError, match="bad.yaml: not valid YAML"):
        load_params(bad)


def test_params_yaml_states_every_tunable():
    """Every key of the schema is in params.yaml, so that `dvc params diff` sees each one."""
    check_profile(read_yaml(ROOT / "params.yaml"), "params.yaml")  # every section it names is whole
    assert set(read_yaml(ROOT / "params.yaml")) == set(to_plain(Params()))


def test_profile_replaces_whole_sections():
    base = to_plain(Params())
    section = dict(base["train"], lr=2e-5)
    merged = apply_profile(base, {"train": section}, "p.yaml")
    assert merged["train"] == section and merged["synth"] == base["synth"]
    assert parse_params(merged).train.s2.lr == base["train"]["s2"]["lr"]  # stated by the profile, not kept


@pytest.mark.parametrize(
    "profile, message",
    [
        (
            {"train": {"lr": 2e-5}},
            "train: a profile states every key of each section it names; missing train.sequences",
        ),
        ({"train": {**to_plain(Params())["train"], "s2": {"steps": 5, "cameras": 2}}}, "missing train.s2.lr"),
        ({"ablations": {"no_body": {"use_body": False}}}, "missing ablations.no_body.cameras"),
        ({"bogus": {}}, "bogus: unknown key"),
    ],
)
def test_partial_profile_is_refused(profile, message):
    """The demo's stage-2 rate once outlived the paper profile's train.lr through a recursive merge."""
    with pytest.raises(ParamsError, match="^p.yaml: ") as err:
        check_profile(profile, "p.yaml")
    assert message in str(err.value)


def test_to_plain_round_trips():
    cfg = load_params(ROOT / "params.yaml")
    plain = to_plain(cfg)
    assert yaml.safe_load(yaml.safe_dump(plain)) == plain
    assert parse_params(plain) == cfg


def test_dvc_exponent_floats_read_as_numbers(tmp_path):
    """`dvc exp run -S train.lr=2e-5` writes `2e-05`, which plain YAML 1.1 reads as a string."""
    path = tmp_path / "params.yaml"
    path.write_text("train:\n  lr: 2e-05\n  weight_decay: 1E+2\n  steps: 10\n")
    raw = read_yaml(path)
    assert raw["train"] == {"lr": 2e-05, "weight_decay": 100.0, "steps": 10}
    assert isinstance(raw["train"]["steps"], int)


def test_flatten():
    assert flatten({"a": {"b": 5, "c": 2}, "d": [2, 3]}) == {"a.b": 5, "a.c": 2, "d": [2, 3]}


@pytest.mark.parametrize(
    "raw, key",
    [
        ({"ablations": {"x; rm -rf ~": {}}}, "ablations"),
        ({"ablations": {"../escape": {}}}, "ablations"),
        ({"ablations": {"no_body\n": {}}}, "ablations"),
        ({"cross_room": {"train_room": "$(id)"}}, "cross_room.train_room"),
        ({"synth": {"rooms": ["living_a", "living b"]}}, "synth.rooms[1]"),
    ],
)
def test_names_that_reach_shell_commands_and_paths_are_identifiers(raw, key):
    """Variant names become dvc stage names, `${key}` words of shell commands and paths under
    pipeline/; rooms become paths and --room arguments."""
    with pytest.raises(ParamsError, match=rf"^params.yaml: {re.escape(key)}: .* is not a name"):
        parse_params(raw)
