"""The house rules, checked: dvc.yaml watches what each stage runs and reads, stages do not import
each other, only the evaluation side reads the twin's truth, and the experiment variants follow
one registry."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest
import yaml
from stage_closure import ROOT, closure, dvc_stages, stage_files, stage_module

from reach import variants as V

STAGES_DIR = ROOT / "reach" / "stages"


@pytest.fixture(scope="module")
def stages():
    return dvc_stages()


def _split_deps(stage):
    from dvc.dependency.param import ParamsDependency

    params = [p for d in stage.deps if isinstance(d, ParamsDependency) for p in d.params]
    paths = [d.def_path for d in stage.deps if not isinstance(d, ParamsDependency)]
    return paths, params


def _covered(path: Path, deps: list[str]) -> bool:
    rel = path.relative_to(ROOT).as_posix()
    return any(rel == d.rstrip("/") or rel.startswith(d.rstrip("/") + "/") for d in deps)


def test_every_dvc_stage_runs_a_stage_module(stages):
    for stage in stages:
        name, _ = stage_module(stage.cmd)
        module = importlib.import_module(name)
        assert hasattr(module, "PARAMS") and callable(getattr(module, "run", None)), name


def test_dvc_deps_cover_each_stages_import_closure(stages):
    problems = []
    for stage in stages:
        deps, _ = _split_deps(stage)
        missing = sorted(p.relative_to(ROOT).as_posix() for p in stage_files(stage.cmd) if not _covered(p, deps))
        if missing:
            problems.append(f"{stage.addressing}: dvc.yaml deps miss {missing}")
    assert not problems, "\n".join(problems) + "\n(python tests/stage_closure.py lists each stage's files)"


def test_dvc_params_are_the_params_each_stage_reads(stages):
    """A stage reads only its PARAMS (reach.params.scoped refuses the rest), and those are its
    dvc.yaml params, so dvc reruns a stage exactly when a value it reads changes."""
    for stage in stages:
        name, variant = stage_module(stage.cmd)
        module = importlib.import_module(name)
        _, params = _split_deps(stage)
        declared = [k.format(variant=variant) for k in module.PARAMS]
        assert sorted(params) == sorted(declared), f"{stage.addressing}: dvc.yaml {params} vs {name}.PARAMS {declared}"


def test_a_stage_reading_an_undeclared_key_is_refused():
    from reach.params import Params, UndeclaredParamError, scoped

    cfg = scoped(Params(), ("train.s1", "ablations.no_body"), "train@1")
    assert cfg.train.s1.steps == Params().train.s1.steps
    assert cfg.ablations["no_body"].use_body is False and "no_body" in cfg.ablations
    for read in (lambda: cfg.train.s2, lambda: cfg.train.lr, lambda: cfg.base, lambda: cfg.ablations["no_multiview"]):
        with pytest.raises(UndeclaredParamError, match="train@1"):
            read()


def _reach_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def test_no_stage_imports_another_stage_and_no_core_module_imports_a_stage():
    for path in sorted((ROOT / "reach").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        stages = {n for n in _reach_imports(path) if n.startswith("reach.stages.")}
        if rel.startswith("reach/stages/"):
            assert stages <= {"reach.stages.stage_params"} or not stages, f"{rel} imports {sorted(stages)}"
        elif rel != "reach/cli.py":
            assert not stages, f"{rel} (core code) imports the stages {sorted(stages)}"


#: who may read the twin's truth (reach.artifacts.truth, reach.synth.truth), and why
TRUTH_READERS = {
    "reach/synth/": "the twin writes and measures it",
    "reach/artifacts/truth.py": "its reader",
    "reach/stages/evaluate.py": "the evaluation",
    "reach/evaluation.py": "the evaluation's core",
    "reach/stages/annotation_accuracy.py": "the accuracy stage",
    "reach/annotate/accuracy.py": "the accuracy stage's core",
    # the pretraining corpus's labels (reach pretrain: the corpus is the twin's renderer with other
    # people, so its labels are read as the twin's are) and perception-eval's held-out people;
    # tokens.labels: truth is a study of label noise
    "reach/perception/": "pretraining on the corpus (reach pretrain) and perception-eval",
    "reach/stages/perception_eval.py": "the frozen weights' evaluation",
    "reach/tokens/labels.py": "tokens.labels: truth",
}


def test_only_the_evaluation_side_reads_the_truth():
    readers = []
    for path in sorted((ROOT / "reach").rglob("*.py")):
        names = _reach_imports(path)
        if any(n.startswith(("reach.artifacts.truth", "reach.synth.truth")) for n in names):
            readers.append(path.relative_to(ROOT).as_posix())
    for rel in readers:
        assert any(rel == k or (k.endswith("/") and rel.startswith(k)) for k in TRUTH_READERS), (
            f"{rel} reads the twin's truth; only {sorted(TRUTH_READERS)} may"
        )
    # the annotation, inference and training stages must not (they run on real captures)
    for rel in (
        "reach/stages/baseline.py",
        "reach/stages/ablation.py",
        "reach/stages/cross_room.py",
        "reach/stages/train.py",
        "reach/stages/sync.py",
        "reach/stages/chest_pose.py",
        "reach/stages/triangulate.py",
        "reach/stages/annotate_hands.py",
        "reach/stages/body2d.py",
        "reach/stages/infer.py",
    ):
        files = {p.relative_to(ROOT).as_posix() for p in closure(rel.removesuffix(".py").replace("/", "."))}
        assert not files & {"reach/artifacts/truth.py", "reach/synth/truth.py"}, f"{rel} runs a truth reader"


#: the default pipeline's stages that may read pipeline/truth: the synth writes it, the rest evaluate
TRUTH_STAGES = re.compile(
    r"synth|perception_eval|annotation_accuracy|evaluate(@.*)?|evaluate_mean_pose|evaluate_(baselines|ablations)@.*"
    r"|evaluate_cross_room"
)


def test_in_dvc_yaml_only_the_synth_and_evaluation_stages_touch_the_truth(stages):
    """No weight is learnt from the twin's truth: the perception weights are pretrained on a corpus
    of their own (pretrain/dvc.yaml), and only the evaluation stages read pipeline/truth."""
    touching = []
    for stage in stages:
        if stage.path_in_repo != "dvc.yaml":
            continue
        paths = [str(o.def_path) for o in stage.outs] + [str(d.def_path) for d in stage.deps]
        if "pipeline/truth" in stage.cmd or any(p.startswith("pipeline/truth") for p in paths):
            touching.append(stage.addressing)
    assert touching and all(TRUTH_STAGES.fullmatch(name) for name in touching), touching
    assert "train_perception" not in (ROOT / "dvc.yaml").read_text()


def test_variants_follow_one_registry(stages):
    from reach.models.baselines import BASELINES
    from reach.params import Params
    from reach.report.tables import MODEL_NAMES

    assert list(BASELINES) == list(V.BASELINES)
    assert Params().baselines.names == tuple(V.BASELINES)
    assert list(Params().ablations) == list(V.ABLATIONS)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert list(params["ablations"]) == list(V.ABLATIONS) and params["baselines"]["names"] == list(V.BASELINES)
    names = {s.addressing for s in stages}
    assert {f"baselines@{n}" for n in V.BASELINES} | {f"ablations@{n}" for n in V.ABLATIONS} <= names
    report = next(s for s in stages if s.addressing == "report")
    deps, _ = _split_deps(report)
    for model in (*MODEL_NAMES, V.REACH_NET_S1):
        assert f"reports/metrics/{model}.json" in deps and f"pipeline/eval/{model}" in deps, model


def test_names_from_params_reach_the_shell_quoted():
    """dvc writes ``${…}`` from params.yaml into the shell command before reach validates it:
    every such value (not the fixed keys of a foreach written in dvc.yaml) is single-quoted."""
    import re

    stages = {}
    for file in ("dvc.yaml", "pretrain/dvc.yaml"):
        stages |= {f"{file}:{k}": v for k, v in yaml.safe_load((ROOT / file).read_text())["stages"].items()}
    for name, stage in stages.items():
        body = stage.get("do", stage)
        fixed = isinstance(stage.get("foreach"), dict)  # keys and items written in dvc.yaml itself
        for ref in re.finditer(r"(.)\$\{([^}]+)\}", body["cmd"]):
            if fixed and ref[2] in ("key", "item"):
                continue
            assert ref[1] == "'", f"{name}: ${{{ref[2]}}} reaches the shell unquoted"
