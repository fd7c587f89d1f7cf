"""The profiles against the paper: profiles/paper.yaml is the paper's configuration key by key,
the improved and smoke profiles differ from it only where they say, and the paper's scale
reaches the networks it configures."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from reach.params import Params, apply_profile, flatten, parse_params, read_yaml, to_plain

ROOT = Path(__file__).resolve().parents[1]
PROFILES = ROOT / "profiles"

#: (dotted key, the paper's value, where the paper says it). Keys the paper is silent on are not
#: here: profiles/paper.yaml names our choice for each in a comment.
PAPER = [
    ("synth.n_subjects", 50, "Sec. 3.1: 50 participants"),
    ("synth.rooms", ["living_a", "living_b"], "Sec. 5.4: the two rooms of the dataset"),
    ("synth.n_room_cameras", 16, "Sec. 3.1: 16 cameras in the ceiling corners and on the walls"),
    ("synth.room_width", 2704, "Sec. 3.1: 2704 x 2028 px"),
    ("synth.room_height", 2028, "Sec. 3.1: 2704 x 2028 px"),
    ("synth.fps", 60.0, "Sec. 3.1: 60 FPS"),
    ("synth.chest_fov_deg", 175.0, "Sec. 3.2: GoPro 12 with the Max Lens Mod 2, 175 degrees"),
    ("split.n_val", 5, "App. D: 40 / 5 / 5 subjects"),
    ("split.n_test", 5, "App. D: 40 / 5 / 5 subjects"),
    ("split.method", "random", "App. D: the participants are randomly split"),
    ("pretrain.scale", "paper", "Sec. 3.2, 4.1: HaMeR's 256 x 256 crops, ViTPose, ResNet layer 3"),
    ("pretrain.hand_feature_dim", 1024, "App. D: e = 256 + 1024 + 1024"),
    ("body2d.frame_stride", 1, "Sec. 3.2: every single frame is annotated"),
    ("chest_pose.pose_graph", False, "App. B: SLAM trajectory similarity-aligned to the marker poses"),
    ("triangulate.method", "paper", "App. C: reliable camera pairs, then the reliable cameras"),
    ("triangulate.min_views", 2, "App. C: one reliable pair suffices"),
    ("annotate.box_scale", 1.0, "Sec. 3.2: the virtual camera has the FoV of the box's longer side"),
    ("annotation_accuracy.n_manual", 100, "Sec. 5.1: 100 randomly selected frames"),
    ("annotation_accuracy.click_reference_width_px", 2704, "Sec. 3.1: 2704 px wide frames"),
    ("tokens.stride", 4, "App. D: temporal stride 4 (15 FPS)"),
    ("tokens.labels", "annotations", "Sec. 3.2: trained on the automatic annotation"),
    ("tokens.crop_px", 256, "Sec. 3.2: 256 x 256 hand crops (HaMeR's input)"),
    ("reach_net.pose_dim", 256, "App. D: Pose Encoder hidden 256"),
    ("reach_net.pose_layers", 6, "App. D: Pose Encoder 6 layers"),
    ("reach_net.pose_heads", 8, "App. D: Pose Encoder 8 heads"),
    ("reach_net.dim", 1024, "App. D: encoder-decoder hidden 1024"),
    ("reach_net.layers", 6, "App. D: 6-layer encoder-decoder"),
    ("reach_net.heads", 4, "App. D: 4 attention heads"),
    ("reach_net.dropout", 0.0, "App. D: no dropout is named"),
    ("train.sequences", 8, "App. D: 8 temporal batches per training batch"),
    ("train.frames", 4, "App. D: temporal batch size 4"),
    ("train.lr", 2e-5, "App. D: AdamW, learning rate 2e-5"),
    ("train.weight_decay", 1e-4, "App. D: weight decay 1e-4"),
    ("train.s1.steps", 60000, "App. D: 60k iterations for the first stage"),
    ("train.s2.steps", 60000, "App. D: 60k iterations for the second stage"),
    ("train.s1.cameras", 4, "Sec. 4.4: N = 4 in the first stage"),
    ("train.s2.cameras", 2, "Sec. 4.4: N = 2 in the second stage"),
    ("train.loss.R", 1.0, "App. D: lambda_R = 1"),
    ("train.loss.T", 1.0, "App. D: lambda_T = 1"),
    ("train.loss.beta", 1.0, "App. D: lambda_beta = 1"),
    ("train.loss.theta", 1.0, "App. D: lambda_theta = 1"),
    ("train.loss.J", 1.0, "App. D: lambda_J = 1"),
    ("train.loss.C", 0.1, "App. D: lambda_C = 0.1"),
    ("evaluate.n_cameras", 2, "Sec. 4: typically 2 cameras; stage 2 trains with N = 2"),
    ("ablations.no_multiview.cameras", 1, "Sec. 5.5: w/o multiview"),
    ("ablations.no_body.use_body", False, "Sec. 5.5: w/o body pose"),
    ("ablations.no_autoregressive.autoregressive", False, "Sec. 5.5: w/o autoregressive"),
    ("ablations.no_ray_embedding.ray_after_first", False, "Sec. 5.5: w/o ray embedding after frame 1"),
    ("baselines.names", ["hamer", "wilor", "arcticnet_sf", "arcticnet_lstm", "body2hands"], "Sec. 5.2"),
    ("baselines.steps", None, "Sec. 5.2: fine-tuned for the second stage's iterations"),
    ("cross_room.train_room", "living_a", "Sec. 5.4: trained on one room"),
    ("cross_room.test_room", "living_b", "Sec. 5.4: tested on the other"),
]

#: what profiles/paper-improved.yaml changes, and to what
IMPROVED = {
    "triangulate.method": "consensus",
    "triangulate.min_views": 3,
    "triangulate.resolve_sides": True,
    "chest_pose.pose_graph": True,
    "chest_pose.rig_fill": True,
}

#: keys profiles/paper-smoke.yaml may change: counts, sizes, durations, steps, and one label source
SMOKE_MAY_CHANGE = re.compile(
    r"synth\.(n_subjects|takes_per_subject|activities_per_take|duration_s|n_room_cameras|"
    r"room_width|room_height|chest_size|max_start_offset_s)|synth_arctic\..*|split\.n_(val|test)|"
    r"pretrain\.(corpus\..*|n_val|\w+_steps|batch|hand_regressor_batch)|annotation_accuracy\.n_manual|"
    r"train\.(sequences|val_every|ckpt_every|s[12]\.steps)|tokens\.labels"
)


def _merged(*names: str) -> dict:
    raw = read_yaml(ROOT / "params.yaml")
    for name in names:
        raw = apply_profile(raw, read_yaml(PROFILES / f"{name}.yaml"), name)
    return flatten(to_plain(parse_params(raw, src="+".join(names))))


@pytest.mark.parametrize("key, value, where", PAPER, ids=[k for k, _, _ in PAPER])
def test_paper_profile_holds_the_papers_value(key, value, where):
    assert _merged("paper")[key] == (pytest.approx(value) if isinstance(value, float) else value), where


def test_paper_profile_owns_every_section():
    """No demo value of params.yaml survives: the paper profile states every key of the schema."""
    assert set(flatten(read_yaml(PROFILES / "paper.yaml"))) == set(flatten(to_plain(Params())))


def test_both_stages_train_at_the_papers_rate():
    """App. D gives one rate: each stage's own rate is unset, so both train at 2e-5 (the demo's
    stage-2 rate of 1e-4 once survived a recursive merge)."""
    m = _merged("paper")
    assert [m[f"train.{s}.lr"] or m["train.lr"] for s in ("s1", "s2")] == [pytest.approx(2e-5)] * 2
    assert m["baselines.lr"] == pytest.approx(2e-5)  # the paper names no other rate


def test_improved_profile_changes_only_its_improvements():
    paper, improved = _merged("paper"), _merged("paper", "paper-improved")
    assert {k: v for k, v in improved.items() if paper[k] != v} == IMPROVED


def test_smoke_profile_changes_only_the_scale():
    paper, smoke = _merged("paper"), _merged("paper", "paper-smoke")
    changed = sorted(k for k, v in smoke.items() if paper[k] != v)
    assert changed and all(SMOKE_MAY_CHANGE.fullmatch(k) for k in changed), changed


def test_paper_scale_reaches_the_networks():
    """The paper profile builds the paper's perception inputs and REACH-Net's 2304-wide tokens."""
    from reach.perception.run import pretrain_settings

    raw = apply_profile(read_yaml(ROOT / "params.yaml"), read_yaml(PROFILES / "paper.yaml"), "paper")
    cfg = pretrain_settings(parse_params(raw))
    assert cfg.hand_regressor.input_size == 256 and cfg.hand_regressor.feature_dim == 1024
    assert cfg.body.crop_hw == (256, 192) and cfg.body.feature_channels == 256
    assert cfg.hand_view_scale == 1.0
    assert cfg.body.feature_channels + 2 * cfg.hand_regressor.feature_dim == 2304  # App. D
    demo = pretrain_settings(parse_params(read_yaml(ROOT / "params.yaml")))
    assert demo.hand_regressor.input_size == 64 and demo.body.crop_hw == (96, 72) and demo.hand_view_scale == 1.25


def test_the_hand_detectors_size_is_a_pretrain_setting_and_the_shipped_one_by_default():
    """``pretrain.hand_detector_widths`` / ``_input`` reach the detector's config; at the defaults
    it is the shipped detector's config, so ``reach pretrain`` keeps adopting the shipped weights."""
    import torch

    from reach.perception.run import pretrain_settings

    raw = read_yaml(ROOT / "params.yaml")
    shipped = torch.load(ROOT / "models" / "perception" / "hand_detector.pt", weights_only=True)["config"]
    cfg = pretrain_settings(parse_params(raw)).hand_detector
    assert (cfg.classes, cfg.input_hw, cfg.widths) == (shipped["classes"], shipped["input_hw"], shipped["widths"])
    raw["pretrain"] = {**raw["pretrain"], "hand_detector_widths": [16, 32, 48, 64], "hand_detector_input": 256}
    cfg = pretrain_settings(parse_params(raw)).hand_detector
    assert cfg.widths == (16, 32, 48, 64) and cfg.input_hw == (256, 256)


def test_the_person_detectors_input_is_a_pretrain_setting_and_the_shipped_one_by_default():
    """``pretrain.person_detector_input`` reaches the person detector's config; at the defaults it
    is the shipped detector's, so ``reach pretrain`` keeps adopting the shipped weights."""
    import torch

    from reach.perception.run import pretrain_settings

    raw = read_yaml(ROOT / "params.yaml")
    shipped = torch.load(ROOT / "models" / "perception" / "person_detector.pt", weights_only=True)["config"]
    cfg = pretrain_settings(parse_params(raw)).person_detector
    assert (cfg.input_hw, cfg.background) == (tuple(shipped["input_hw"]), shipped["background"])
    raw["pretrain"] = {**raw["pretrain"], "person_detector_input": [120, 160]}
    assert pretrain_settings(parse_params(raw)).person_detector.input_hw == (120, 160)


def test_the_papers_split_is_40_5_5_at_random():
    from reach.split import assign_splits

    ids = [f"s{i:02d}" for i in range(1, 51)]
    splits = assign_splits(ids, 5, 5, method="random", seed=0)
    assert sorted(splits.values()).count("train") == 40 and list(splits.values()).count("test") == 5
    test = sorted(s for s, v in splits.items() if v == "test")
    assert test != ids[-5:] and test == sorted(
        s for s, v in assign_splits(ids[::-1], 5, 5, method="random", seed=0).items() if v == "test"
    )
    assert test != sorted(s for s, v in assign_splits(ids, 5, 5, method="random", seed=1).items() if v == "test")


def test_docs_print_the_paper_profile_as_reach_params_show_does():
    """docs/paper-profile.md carries the output of `reach params show --profile profiles/paper.yaml`."""
    shown = subprocess.run(
        [sys.executable, "-m", "reach.cli", "params", "show", "--profile", "profiles/paper.yaml"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    doc = (ROOT / "docs" / "paper-profile.md").read_text()
    block = re.search(r"<!-- params show -->\n```yaml\n(.*?)```", doc, re.S)
    assert block is not None and block.group(1) == shown
    for key, _, _where in PAPER:
        assert f"`{key}`" in doc, key


def test_real_profile_selects_the_mediapipe_backends_and_nothing_else():
    from reach.perception.backends import BACKENDS

    base, real = _merged(), _merged("real")
    assert {k: v for k, v in real.items() if base[k] != v} == {
        "perception.body": "mediapipe",
        "perception.hand_detector": "mediapipe",
    }
    for role in BACKENDS:
        spec = BACKENDS[role][real[f"perception.{role}"]]
        assert spec.extra in (None, "mediapipe")


def test_official_profile_selects_vitpose_resnet_sam2_mediapipe_hands_and_hamer_and_nothing_else():
    from reach.perception.backends import BACKENDS

    base, official = _merged(), _merged("official")
    assert {k: v for k, v in official.items() if base[k] != v} == {
        "perception.body": "vitpose",
        "perception.body_features": "resnet",
        "perception.segmentation": "sam2",
        "perception.hand_detector": "mediapipe",
        "perception.hand_regressor": "hamer",
    }
    assert BACKENDS["hand_regressor"]["hamer"].files and BACKENDS["body"]["vitpose"].files  # yours to supply
    assert BACKENDS["body_features"]["resnet"].files and BACKENDS["segmentation"]["sam2"].files
