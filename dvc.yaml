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
  tokens:
    cmd: reach tokens --captures pipeline/captures --sync pipeline/sync --body2d pipeline/body2d --perception pipeline/perception --out pipeline/tokens
    deps:
      - pipeline/captures
      - pipeline/sync
      - pipeline/body2d
      - pipeline/perception
      - pipeline/annotations
      - pipeline/truth
      - reach/tokens/build.py
      - reach/perception
      - reach/split.py
    params:
      - split
      - perception.body
      - perception.hand_regressor
      - tokens
    outs:
      - pipeline/tokens
  train_s1:
    cmd: reach train --stage 1 --tokens pipeline/tokens --out pipeline/train/s1 --curves reports/train/s1
    deps:
      - pipeline/tokens
      - reach/train.py
      - reach/models
      - reach/tokens/dataset.py
    params:
      - base.seed
      - reach_net
      - train.sequences
      - train.frames
      - train.lr
      - train.weight_decay
      - train.grad_clip
      - train.val_every
      - train.ckpt_every
      - train.threads
      - train.loss
      - train.s1
    outs:
      - pipeline/train/s1
      - reports/train/s1:
          cache: false
  train_s2:
    cmd: reach train --stage 2 --tokens pipeline/tokens --init pipeline/train/s1/model.pt --out pipeline/train/s2 --curves reports/train/s2
    deps:
      - pipeline/tokens
      - pipeline/train/s1
      - reach/train.py
      - reach/models
      - reach/tokens/dataset.py
    params:
      - base.seed
      - train.sequences
      - train.frames
      - train.lr
      - train.weight_decay
      - train.grad_clip
      - train.val_every
      - train.ckpt_every
      - train.threads
      - train.loss
      - train.s2
    outs:
      - pipeline/train/s2
      - reports/train/s2:
          cache: false
  evaluate:
    foreach:
      reach_net_s1: pipeline/train/s1
      reach_net: pipeline/train/s2
    do:
      cmd: reach evaluate ${key} --model reach_net --checkpoint ${item}/model.pt --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --out pipeline/eval/${key} --metrics reports/metrics/${key}.json
      deps:
        - ${item}
        - pipeline/tokens
        - pipeline/truth
        - pipeline/sync
        - reach/evaluate.py
        - reach/metrics.py
        - reach/models
        - reach/tokens/dataset.py
      params:
        - evaluate
      outs:
        - pipeline/eval/${key}
      metrics:
        - reports/metrics/${key}.json:
            cache: false
  evaluate_mean_pose:
    cmd: reach evaluate mean_pose --model mean_pose --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --triangulate pipeline/triangulate --out pipeline/eval/mean_pose --metrics reports/metrics/mean_pose.json
    deps:
      - pipeline/tokens
      - pipeline/truth
      - pipeline/sync
      - pipeline/triangulate
      - reach/evaluate.py
      - reach/metrics.py
      - reach/tokens/dataset.py
    params:
      - evaluate
    outs:
      - pipeline/eval/mean_pose
    metrics:
      - reports/metrics/mean_pose.json:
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
  - reports/train/s1/plots/metrics:
      x: step
  - reports/train/s2/plots/metrics:
      x: step
