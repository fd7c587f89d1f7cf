"""End to end: copy the repository, apply the micro profile, run `dvc repro`, check the outputs.

Every stage that exists in dvc.yaml runs here on a tiny twin; each stage's checks live in
``check_<stage>`` below, and later stages add theirs.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from reach.params import apply_profile, load_params, read_yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _repo_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True, capture_output=True
    ).stdout.decode()
    return [f for f in out.split("\0") if f and (ROOT / f).is_file()]


@pytest.fixture(scope="module")
def micro_repo(tmp_path_factory) -> Path:
    """A copy of the working tree with profiles/micro.yaml applied and `dvc repro` run in it."""
    repo = tmp_path_factory.mktemp("repo")
    for rel in _repo_files():
        dst = repo / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dst)
    for stale in ("dvc.lock",):
        (repo / stale).unlink(missing_ok=True)
    params = apply_profile(read_yaml(repo / "params.yaml"), read_yaml(repo / "profiles" / "micro.yaml"))
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "DVC_NO_ANALYTICS": "1"}
    for cmd in (["git", "init", "-q"], [str(BIN / "dvc"), "repro"]):
        proc = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return repo


@pytest.mark.slow
def test_repro_is_then_up_to_date(micro_repo):
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    # the default pipeline (pretrain/dvc.yaml's corpus is not in a clone: it lives in the DVC cache)
    proc = subprocess.run(
        [str(BIN / "dvc"), "status", "dvc.yaml"], cwd=micro_repo, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "up to date" in proc.stdout or proc.stdout.strip() == "", proc.stdout


@pytest.mark.slow
def test_synth_stage_outputs(micro_repo):
    from reach.io.capture import find_captures, load_capture

    params = load_params(micro_repo / "params.yaml")
    takes = find_captures(micro_repo / "pipeline" / "captures")
    assert len(takes) == params.synth.n_subjects * params.synth.takes_per_subject
    for take in takes:
        cap = load_capture(take)
        assert len(cap.room_videos) == params.synth.n_room_cameras
        assert (micro_repo / "pipeline" / "truth" / cap.take.take_id / "clocks.json").is_file()
    stats = json.loads((micro_repo / "reports" / "twin_stats.json").read_text())
    assert stats["takes"] == len(takes) and stats["rooms"] == len(params.synth.rooms)
    assert all(isinstance(v, (int, float)) for v in stats.values())  # flat, for `dvc metrics diff`
    assert (micro_repo / "reports" / "figures" / "twin.png").stat().st_size > 10_000
    assert (micro_repo / "reports" / "figures" / "twin_hands.png").stat().st_size > 1_000


def test_annotation_stages_outputs(micro_repo):
    """sync → perception-eval → body2d → chest-pose → triangulate → annotate-hands →
    annotation-accuracy: every take has its outputs, the metrics are flat and the table exists."""
    from reach.io.capture import find_captures
    from reach.io.shards import read_arrays

    pipe = micro_repo / "pipeline"
    takes = [t.name for t in find_captures(pipe / "captures")]
    for take in takes:
        assert (pipe / "sync" / take / "time_model.json").is_file()
        poses = read_arrays(pipe / "chest_pose" / take / "poses", columns=["n_markers", "source", "marker_gap_s"])
        own = (poses["n_markers"] >= 2) & (poses["source"] != "rig")
        assert (poses["marker_gap_s"][own] == 0).all()  # a frame whose markers were read is its own anchor
        rows = read_arrays(pipe / "annotations" / take / "hands", columns=["ref_frame", "left_valid"])
        assert len(rows["ref_frame"]) > 0
    body2d = read_arrays(pipe / "body2d", columns=["take"])
    assert set(body2d["take"]) == set(takes)
    perception = json.loads((micro_repo / "reports" / "metrics" / "perception.json").read_text())
    assert all(v is None or isinstance(v, (int, float)) for v in perception.values())  # null: no samples
    assert perception["n_subjects"] == 2  # the frozen weights on the validation and test people
    accuracy = json.loads((micro_repo / "reports" / "metrics" / "annotation.json").read_text())
    assert "annotation_pa_mpjpe_mm" in accuracy and "sync_error_ms_max" in accuracy
    # the held-out subjects' figures and the mean-pose reference sit beside the all-takes ones
    assert {"annotation_pa_mpjpe_mm_heldout", "mean_pose_pa_mpjpe_mm", "coverage_left_heldout"} <= set(accuracy)
    assert {"chest_ate_mm_all", "chest_used_frame_share"} <= set(accuracy)
    assert all(v is None or isinstance(v, (int, float)) for v in accuracy.values())
    assert (micro_repo / "reports" / "tables" / "annotation.md").read_text().startswith("| Quantity")
    assert (micro_repo / "reports" / "figures" / "chest_trajectories.png").stat().st_size > 5_000


def test_reach_net_stages_outputs(micro_repo):
    """tokens → train s1 → train s2 → evaluate (REACH-Net s1/s2 and the mean pose): the token
    shards per split, both checkpoints, curves, and metrics files with one set of flat keys."""
    from reach.training import load_reach_net

    pipe = micro_repo / "pipeline"
    manifest = json.loads((pipe / "tokens" / "manifest.json").read_text())
    assert {p.split("/")[0] for p in manifest["parts"]} == {"train", "val", "test"}
    for stage in (1, 2):
        _, meta = load_reach_net(pipe / "train" / f"s{stage}" / "model.pt")
        assert meta["stage"] == stage
        assert (micro_repo / "reports" / "train" / f"s{stage}" / "plots" / "metrics" / "loss_total.tsv").is_file()
    keys = None
    for name in ("reach_net_s1", "reach_net", "mean_pose"):
        m = json.loads((micro_repo / "reports" / "metrics" / f"{name}.json").read_text())
        assert all(v is None or isinstance(v, (int, float)) for v in m.values())
        assert m["n_samples"] > 0 and m["pa_mpjpe_mm"] is not None
        keys = keys or set(m)
        assert set(m) == keys
        assert (pipe / "eval" / name / "per_clip.parquet").is_file()


def test_experiments_and_report_outputs(micro_repo):
    """baselines, ablations, cross-room and ARCTIC each write a metrics file with the models'
    flat keys and per-clip values; `reach report` writes every table and figure."""
    from reach.models.registry import load_model

    pipe, reports = micro_repo / "pipeline", micro_repo / "reports"
    params = load_params(micro_repo / "params.yaml")
    keys = set(json.loads((reports / "metrics" / "reach_net.json").read_text()))
    for name in (*params.baselines.names, *params.ablations, "cross_room"):
        m = json.loads((reports / "metrics" / f"{name}.json").read_text())
        assert set(m) == keys, name
        assert (pipe / "eval" / name / "per_clip.parquet").is_file()
    for name in params.baselines.names:
        _, got, meta = load_model(pipe / "train" / name / "model.pt")
        assert got == name and meta["settings"]["cameras"] == 1
    _, _, meta = load_model(pipe / "train" / "no_multiview" / "s2" / "model.pt")
    assert meta["settings"]["cameras"] == 1
    arctic = json.loads((reports / "metrics" / "arctic.json").read_text())
    assert arctic["n_frames"] > 0 and arctic["mpjpe_ra_mm"] is not None
    for table in ("baselines", "distance", "ablations", "generalisation", "annotation_accuracy", "dataset"):
        for ext in ("md", "tex", "csv"):
            assert (reports / "tables" / f"{table}.{ext}").stat().st_size > 0
    for fig in ("qualitative", "trajectory", "curves"):
        assert (reports / "figures" / f"{fig}.png").stat().st_size > 1_000
    assert "REACH-Net" in (reports / "README.md").read_text()
