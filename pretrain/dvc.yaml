# The perception models' pretraining: `make pretrain` (pretrain/rebuild.py). It renders its own
# corpus (params.yaml: pretrain) and trains the weights that the default pipeline uses frozen
# (params.yaml: perception.weights, committed to git with their model cards). Both stages are
# frozen, like downloaded weights: the default `dvc repro` (and a fresh clone, which has no
# corpus) uses the committed weights and never re-renders the corpus or retrains. DVC never runs
# a frozen stage, not even with --force, so `make pretrain` runs these two commands as DVC renders
# them and `dvc commit`s each (hours on 2 cores; `reach pretrain` resumes after the last finished
# model, pretrain/work/).
vars:
- ../params.yaml
stages:
  corpus:
    wdir: ..
    frozen: true  # the shipped weights: `make pretrain` rebuilds them, `dvc repro` never
    cmd: reach pretrain-corpus --captures pretrain/corpus/captures --truth pretrain/corpus/truth --stats pretrain/reports/corpus_stats.json --figure pretrain/reports/corpus.png
    deps:
    - reach/__init__.py
    - reach/cli.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/body
    - reach/geometry/__init__.py
    - reach/geometry/align.py
    - reach/geometry/cameras.py
    - reach/geometry/rotations.py
    - reach/io
    - reach/metrics.py
    - reach/render
    - reach/split.py
    - reach/stages/__init__.py
    - reach/stages/pretrain_corpus.py
    - reach/synth
    params:
    - base.seed
    - pretrain.seed
    - pretrain.corpus
    - pretrain.n_val
    outs:
    - pretrain/corpus/captures
    - pretrain/corpus/truth
    - pretrain/reports/corpus.png:
        cache: false
    metrics:
    - pretrain/reports/corpus_stats.json:
        cache: false
  train:
    wdir: ..
    frozen: true  # the shipped weights: `make pretrain` rebuilds them, `dvc repro` never
    cmd: reach pretrain --captures pretrain/corpus/captures --truth pretrain/corpus/truth --out '${perception.weights}' --curves pretrain/reports/train --metrics pretrain/reports/metrics.json --work pretrain/work
    deps:
    - pretrain/corpus/captures
    - pretrain/corpus/truth
    - reach/__init__.py
    - reach/cli.py
    - reach/curves.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/split.py
    - reach/variants.py
    - reach/artifacts/__init__.py
    - reach/artifacts/body2d.py
    - reach/body
    - reach/geometry
    - reach/io
    - reach/perception
    - reach/stages/__init__.py
    - reach/stages/pretrain.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    params:
    - pretrain
    - body2d.person_score_min
    - annotate.box_scale
    outs:
    - ${perception.weights}:
        cache: false
    - pretrain/reports/train:
        cache: false
    metrics:
    - pretrain/reports/metrics.json:
        cache: false
plots:
- pretrain/reports/train/person_detector/plots/metrics:
    x: step
- pretrain/reports/train/body/plots/metrics:
    x: step
- pretrain/reports/train/hand_detector/plots/metrics:
    x: step
- pretrain/reports/train/hand_regressor/plots/metrics:
    x: step
