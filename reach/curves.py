"""Training curves in dvclive's on-disk layout, written without dvclive's git integration.

``<dir>/plots/metrics/<name>.tsv`` (``step<TAB><name>`` rows, what ``dvc plots`` reads with
``x: step``) and ``<dir>/metrics.json`` (the last value of each curve). dvclive itself needs a
git repository with a commit; a user's fresh repository has none, so the stages write the same
files directly.
"""

from __future__ import annotations

from pathlib import Path

from reach.io.atomic import write_json_atomic


class Curves:
    """Append-only curves of one training run; ``log(step, {name: value})``; ``close()`` writes
    the summary. The directory is created (its previous content is the caller's business)."""

    def __init__(self, directory: str | Path):
        self.dir = Path(directory)
        (self.dir / "plots" / "metrics").mkdir(parents=True, exist_ok=True)
        self.last: dict[str, float] = {}

    def __call__(self, step: int, row: dict) -> None:
        for name, value in row.items():
            if name == "step" or not isinstance(value, (int, float)):
                continue
            path = self.dir / "plots" / "metrics" / f"{name}.tsv"
            new = not path.exists()
            with path.open("a") as fh:
                if new:
                    fh.write(f"step\t{name}\n")
                fh.write(f"{int(step)}\t{float(value)}\n")
            self.last[name] = float(value)

    def close(self) -> None:
        write_json_atomic(self.dir / "metrics.json", self.last)
