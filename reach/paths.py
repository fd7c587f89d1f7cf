"""Every artifact path of the pipeline, in one place (relative to the repository root).

Stages receive these as plain ``Path`` values from the CLI; ``dvc.yaml`` spells the same paths.
"""

from __future__ import annotations

from pathlib import Path

PIPELINE = Path("pipeline")
CAPTURES = PIPELINE / "captures"  # one take directory per take, in the capture layout
TRUTH = PIPELINE / "truth"  # the twin's ground truth: read by evaluation stages only
ARCTIC = PIPELINE / "arctic"  # the ARCTIC-layout twin

REPORTS = Path("reports")
FIGURES = REPORTS / "figures"

