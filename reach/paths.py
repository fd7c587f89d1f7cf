"""Every artifact path of the pipeline, in one place (relative to the repository root).

Stages receive these as plain ``Path`` values from the CLI; ``dvc.yaml`` spells the same paths.
"""

from __future__ import annotations

from pathlib import Path

PIPELINE = Path("pipeline")
CAPTURES = PIPELINE / "captures"  # one take directory per take, in the capture layout
TRUTH = PIPELINE / "truth"  # the twin's ground truth: evaluation only
ARCTIC = PIPELINE / "arctic"  # the ARCTIC-layout twin
SYNC = PIPELINE / "sync"  # per take: time_model.json (each camera's clock vs the reference) + frames/
BODY2D = PIPELINE / "body2d"  # 2D keypoints, person boxes, hand silhouettes per room frame
CHEST_POSE = PIPELINE / "chest_pose"  # per take: world poses of both chest cameras, every frame
TRIANGULATE = PIPELINE / "triangulate"  # per take: 3D body keypoints + hand keypoints per reference frame
ANNOTATIONS = PIPELINE / "annotations"  # per take: MANO hands in world coordinates per reference frame
TOKENS = PIPELINE / "tokens"  # REACH-Net inputs + labels: <split>/<room>/ shards + manifest.json
TRAIN = PIPELINE / "train"  # s1/, s2/: REACH-Net checkpoints (model.pt, state.pt) per training stage
EVAL = PIPELINE / "eval"  # <model>/: per_frame.parquet, per_clip.parquet
INFER = PIPELINE / "infer"  # reach infer: per take hands.parquet + overlays/

PERCEPTION = Path("models") / "perception"  # the shipped pretrained weights + model cards (params: perception.weights)
PRETRAIN = Path("pretrain")  # the pretraining pipeline (pretrain/dvc.yaml)
CORPUS = PRETRAIN / "corpus"  # its corpus: captures/ + truth/, in the twin's layout
CORPUS_REPORTS = PRETRAIN / "reports"  # corpus statistics, training curves, held-out metrics
PRETRAIN_WORK = PRETRAIN / "work"  # finished models of an interrupted reach pretrain

REPORTS = Path("reports")
FIGURES = REPORTS / "figures"
METRICS = REPORTS / "metrics"
TABLES = REPORTS / "tables"
TRAIN_CURVES = REPORTS / "train"
