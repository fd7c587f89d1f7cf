stages:
  synth:
    cmd: reach synth --captures pipeline/captures --truth pipeline/truth --stats reports/twin_stats.json --figure reports/figures/twin.png
    deps:
      - reach/synth
      - reach/render
      - reach/body
      - reach/geometry
      - reach/io
    params:
      - base.seed
      - synth
    outs:
      - pipeline/captures
      - pipeline/truth
      - reports/figures/twin.png:
          cache: false
    metrics:
      - reports/twin_stats.json:
          cache: false
  synth_arctic:
    cmd: reach synth-arctic --out pipeline/arctic
    deps:
      - reach/synth
      - reach/render
      - reach/body
      - reach/geometry
      - reach/io
    params:
      - base.seed
      - synth_arctic
    outs:
      - pipeline/arctic
  sync:
    cmd: reach sync --captures pipeline/captures --out pipeline/sync
    deps:
      - pipeline/captures
      - reach/annotate/sync.py
      - reach/io
    params:
      - sync
    outs:
      - pipeline/sync
  train_perception:
    cmd: reach train-perception --captures pipeline/captures --truth pipeline/truth --out pipeline/perception --curves reports/train/perception --metrics reports/metrics/perception.json
    deps:
      - pipeline/captures
      - pipeline/truth
      - reach/perception
      - reach/split.py
    params:
      - base.seed
      - split
      - perception
      - body2d.person_score_min
    outs:
      - pipeline/perception
      - reports/train/perception:
          cache: false
    metrics:
      - reports/metrics/perception.json:
          cache: false
  body2d:
    cmd: reach body2d --captures pipeline/captures --perception pipeline/perception --out pipeline/body2d
    deps:
      - pipeline/captures
      - pipeline/perception
      - reach/annotate/body2d.py
      - reach/perception
    params:
      - perception.body
      - body2d
    outs:
      - pipeline/body2d
  chest_pose:
    cmd: reach chest-pose --captures pipeline/captures --out pipeline/chest_pose
    deps:
      - pipeline/captures
      - reach/annotate/chest_pose.py
      - reach/annotate/markers.py
      - reach/geometry
    params:
      - chest_pose
    outs:
      - pipeline/chest_pose
  triangulate:
    cmd: reach triangulate --captures pipeline/captures --sync pipeline/sync --body2d pipeline/body2d --out pipeline/triangulate
    deps:
      - pipeline/captures
      - pipeline/sync
      - pipeline/body2d
      - reach/annotate/triangulate.py
      - reach/geometry
    params:
      - base.seed
      - triangulate
    outs:
      - pipeline/triangulate
  annotate_hands:
    cmd: reach annotate-hands --captures pipeline/captures --sync pipeline/sync --chest-pose pipeline/chest_pose --triangulate pipeline/triangulate --perception pipeline/perception --out pipeline/annotations
    deps:
      - pipeline/captures
      - pipeline/sync
      - pipeline/chest_pose
      - pipeline/triangulate
      - pipeline/perception
      - reach/annotate/annotate_hands.py
      - reach/perception
    params:
      - perception.hand_detector
      - perception.hand_regressor
      - annotate
    outs:
      - pipeline/annotations
  annotation_accuracy:
    cmd: reach annotation-accuracy --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --chest-pose pipeline/chest_pose --triangulate pipeline/triangulate --annotations pipeline/annotations --metrics reports/metrics/annotation.json --table reports/tables/annotation.md --figure reports/figures/chest_trajectories.png
    deps:
      - pipeline/truth
      - pipeline/sync
      - pipeline/chest_pose
      - pipeline/triangulate
      - pipeline/annotations
      - reach/annotate/accuracy.py
    params:
      - base.seed
      - annotation_accuracy
    outs:
      - reports/tables/annotation.md:
          cache: false
      - reports/figures/chest_trajectories.png:
          cache: false
    metrics:
      - reports/metrics/annotation.json:
          cache: false
plots:
  - reports/train/perception/person_detector/plots/metrics:
      x: step
  - reports/train/perception/body/plots/metrics:
      x: step
  - reports/train/perception/hand_detector/plots/metrics:
      x: step
  - reports/train/perception/hand_regressor/plots/metrics:
      x: step
