"""Rebuild the shipped perception weights: ``python pretrain/rebuild.py`` (``make pretrain``).

Both stages of ``pretrain/dvc.yaml`` are frozen, so that ``dvc repro`` uses the committed
weights and never renders the corpus. DVC never runs a frozen stage, not even under
``dvc repro --force`` (the ``dvc freeze`` reference), and ``dvc unfreeze`` cannot rewrite a
parametrized stage. So this runs each stage's own command, exactly as DVC renders it from
``pretrain/dvc.yaml`` and ``params.yaml`` (a profile applied included), in pipeline order, and
then records its dependencies and outputs in ``pretrain/dvc.lock`` (``dvc commit``), as
``dvc repro`` would have. ``--from train`` reuses a corpus already on disk; ``reach pretrain``
itself resumes after its last finished model (``pretrain/work/``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

from dvc.repo import Repo

STAGES = ("corpus", "train")  # pipeline order
PIPELINE = "pretrain/dvc.yaml"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--from", dest="first", choices=STAGES, default=STAGES[0], help="first stage to run")
    args = parser.parse_args()
    repo = Repo(".")
    stages = {s.name: s for s in repo.index.stages if s.path_in_repo == PIPELINE}
    missing = [name for name in STAGES if name not in stages]
    if missing:
        print(f"{PIPELINE}: no stage named {', '.join(missing)}", file=sys.stderr)
        return 2
    for name in STAGES[STAGES.index(args.first) :]:
        stage = stages[name]
        print(f"--- {stage.addressing}: {stage.cmd}", flush=True)
        start = time.monotonic()
        done = subprocess.run(stage.cmd, shell=True, cwd=stage.wdir)
        if done.returncode != 0:
            print(
                f"{stage.addressing} failed (exit {done.returncode}); {PIPELINE}'s lock left as it was", file=sys.stderr
            )
            return done.returncode
        subprocess.run(["dvc", "commit", "--force", stage.addressing], check=True)
        print(f"--- {stage.addressing} done in {time.monotonic() - start:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
