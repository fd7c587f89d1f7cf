"""Which source files each DVC stage runs: the static import closure of its stage module
(``reach/stages/<command>.py``) plus the module-level imports of ``reach/cli.py``, the entry point
that dispatches to it. ``tests/test_architecture.py`` asserts that dvc.yaml's deps cover it;
``python tests/stage_closure.py`` prints, per stage, the files a dvc.yaml deps list must cover.

Every ``import`` in a module counts (also those inside functions: they run when the function
does), except in ``reach/cli.py``, whose function-level imports belong to other stages."""

from __future__ import annotations

import ast
import shlex
import sys
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "reach"


def module_file(name: str) -> Path | None:
    """The file of module ``reach.a.b`` (its ``__init__.py`` for a package), or None."""
    rel = Path(*name.split("."))
    for candidate in (ROOT / rel.with_suffix(".py"), ROOT / rel / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _packages(name: str) -> list[Path]:
    """``reach.a.b`` imports ``reach/__init__.py`` and ``reach/a/__init__.py`` too."""
    parts = name.split(".")
    return [f for i in range(1, len(parts)) if (f := module_file(".".join(parts[:i]))) is not None]


def _imported(path: Path, top_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names if module_file(f"{node.module}.{a.name}")}
    return {n for n in names if n == "reach" or n.startswith("reach.")}


@cache
def closure(name: str) -> frozenset[Path]:
    """Every file of ``reach`` that importing module ``name`` (and calling its functions) may run."""
    seen: set[Path] = set()
    todo = [name]
    while todo:
        mod = todo.pop()
        path = module_file(mod)
        if path is None or path in seen:
            continue
        seen.add(path)
        seen |= set(_packages(mod))
        todo += sorted(_imported(path, top_level_only=False))
        todo += [
            str(p.relative_to(ROOT).with_suffix("")).replace("/", ".").removesuffix(".__init__") for p in _packages(mod)
        ]
    return frozenset(seen)


def cli_closure() -> frozenset[Path]:
    """``reach/cli.py`` and what it imports at module level."""
    cli = PACKAGE / "cli.py"
    files = {cli}
    for mod in _imported(cli, top_level_only=True):
        files |= closure(mod)
    return frozenset(files)


def stage_module(cmd: str) -> tuple[str, str | None]:
    """``(stage module, variant)`` of a dvc stage's ``cmd`` (``reach <command> [NAME] …``)."""
    words = shlex.split(cmd)
    assert words[0] == "reach", cmd
    command = words[1].replace("-", "_")
    variant = None
    if command == "train":
        variant = words[words.index("--stage") + 1] if "--stage" in words else "1"
    elif command in ("baseline", "ablation"):
        variant = words[2]
    return f"reach.stages.{command}", variant


def stage_files(cmd: str) -> frozenset[Path]:
    return closure(stage_module(cmd)[0]) | cli_closure()


def dvc_stages() -> list:
    from dvc.repo import Repo

    return list(Repo(str(ROOT)).index.stages)


if __name__ == "__main__":  # pragma: no cover - a maintainer's tool
    for stage in dvc_stages():
        files = sorted(str(p.relative_to(ROOT)) for p in stage_files(stage.cmd))
        sys.stdout.write(f"{stage.addressing}:\n" + "".join(f"  - {f}\n" for f in files))
