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
      - annotate.box_scale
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
      - reach/artifacts
      - reach/geometry
    params:
      - base.seed
      - triangulate
    outs:
      - pipeline/triangulate
  annotate_hands:
    cmd: reach annotate-hands --captures pipeline/captures --sync pipeline/sync --chest-pose pipeline/chest_pose --triangulate pipeline/triangulate --body2d pipeline/body2d --perception pipeline/perception --out pipeline/annotations
    deps:
      - pipeline/captures
      - pipeline/sync
      - pipeline/chest_pose
      - pipeline/triangulate
      - pipeline/body2d
      - pipeline/perception
      - reach/annotate/annotate_hands.py
      - reach/annotate/hand_keypoint.py
      - reach/artifacts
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
      - reach/annotate/hand_keypoint.py
      - reach/split.py
    params:
      - base.seed
      - split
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
      - reach/annotate/hand_keypoint.py
      - reach/perception
      - reach/split.py
    params:
      - base.seed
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
      cmd: reach evaluate ${key} --checkpoint ${item}/model.pt --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --out pipeline/eval/${key} --metrics reports/metrics/${key}.json
      deps:
        - ${item}
        - pipeline/tokens
        - pipeline/truth
        - pipeline/sync
        - reach/evaluate.py
        - reach/metrics.py
        - reach/models
        - reach/tokens/dataset.py
        - reach/body
        - reach/geometry
      params:
        - evaluate
      outs:
        - pipeline/eval/${key}
      metrics:
        - reports/metrics/${key}.json:
            cache: false
  evaluate_mean_pose:
    cmd: reach evaluate mean_pose --mean-pose --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --annotations pipeline/annotations --out pipeline/eval/mean_pose --metrics reports/metrics/mean_pose.json
    deps:
      - pipeline/tokens
      - pipeline/truth
      - pipeline/sync
      - pipeline/annotations
      - reach/evaluate.py
      - reach/metrics.py
      - reach/tokens/dataset.py
      - reach/body
      - reach/geometry
    params:
      - evaluate
    outs:
      - pipeline/eval/mean_pose
    metrics:
      - reports/metrics/mean_pose.json:
          cache: false
  baselines:
    foreach: ${baselines.names}
    do:
      cmd: reach experiment ${item} --tokens pipeline/tokens --perception pipeline/perception --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync
      deps:
        - pipeline/tokens
        - pipeline/perception
        - pipeline/truth
        - pipeline/sync
        - reach/train.py
        - reach/models
        - reach/tokens/dataset.py
        - reach/body
        - reach/geometry
        - reach/evaluate.py
        - reach/metrics.py
      params:
        - base.seed
        - baselines
        - perception.body
        - perception.hand_regressor
        - train.sequences
        - train.frames
        - train.weight_decay
        - train.grad_clip
        - train.val_every
        - train.ckpt_every
        - train.threads
        - train.loss
        - train.s2
        - evaluate
      outs:
        - pipeline/train/${item}
        - pipeline/eval/${item}
        - reports/train/${item}:
            cache: false
      metrics:
        - reports/metrics/${item}.json:
            cache: false
  ablations:
    foreach: ${ablations}
    do:
      cmd: reach experiment ${key} --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync
      deps:
        - pipeline/tokens
        - pipeline/truth
        - pipeline/sync
        - reach/train.py
        - reach/models
        - reach/tokens/dataset.py
        - reach/body
        - reach/geometry
        - reach/evaluate.py
        - reach/metrics.py
      params:
        - base.seed
        - ablations.${key}
        - reach_net
        - train
        - evaluate
      outs:
        - pipeline/train/${key}
        - pipeline/eval/${key}
        - reports/train/${key}_s1:
            cache: false
        - reports/train/${key}_s2:
            cache: false
      metrics:
        - reports/metrics/${key}.json:
            cache: false
  cross_room:
    cmd: reach experiment cross_room --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync
    deps:
      - pipeline/tokens
      - pipeline/truth
      - pipeline/sync
      - reach/train.py
      - reach/models
      - reach/tokens/dataset.py
      - reach/body
      - reach/geometry
      - reach/evaluate.py
      - reach/metrics.py
    params:
      - base.seed
      - cross_room
      - reach_net
      - train
      - evaluate
    outs:
      - pipeline/train/cross_room
      - pipeline/eval/cross_room
      - reports/train/cross_room_s1:
          cache: false
      - reports/train/cross_room_s2:
          cache: false
    metrics:
      - reports/metrics/cross_room.json:
          cache: false
  arctic:
    cmd: reach arctic --root ${arctic.root} --checkpoint pipeline/train/s2/model.pt --perception pipeline/perception --tokens pipeline/tokens --out pipeline/eval/arctic --metrics reports/metrics/arctic.json
    deps:
      - ${arctic.root}
      - pipeline/train/s2
      - pipeline/perception
      - pipeline/tokens
      - reach/arctic
      - reach/io
      - reach/evaluate.py
      - reach/metrics.py
      - reach/train.py
      - reach/models
      - reach/tokens/build.py
      - reach/tokens/dataset.py
      - reach/perception
      - reach/body
      - reach/geometry
    params:
      - arctic
      - perception.body
      - perception.hand_regressor
      - body2d.person_score_min
      - tokens.conf_min
      - tokens.crop_px
      - tokens.threads
    outs:
      - pipeline/eval/arctic
    metrics:
      - reports/metrics/arctic.json:
          cache: false
  report:
    cmd: reach report --metrics reports/metrics --eval pipeline/eval --captures pipeline/captures --curves reports/train --twin-stats reports/twin_stats.json --tokens pipeline/tokens --tables reports/tables --figures reports/figures --readme reports/README.md
    deps:
      - reports/metrics/hamer.json
      - reports/metrics/wilor.json
      - reports/metrics/arcticnet_sf.json
      - reports/metrics/arcticnet_lstm.json
      - reports/metrics/body2hands.json
      - reports/metrics/mean_pose.json
      - reports/metrics/reach_net.json
      - reports/metrics/reach_net_s1.json
      - reports/metrics/no_multiview.json
      - reports/metrics/no_body.json
      - reports/metrics/no_autoregressive.json
      - reports/metrics/no_ray_embedding.json
      - reports/metrics/cross_room.json
      - reports/metrics/arctic.json
      - reports/metrics/annotation.json
      - pipeline/eval/hamer
      - pipeline/eval/wilor
      - pipeline/eval/arcticnet_sf
      - pipeline/eval/arcticnet_lstm
      - pipeline/eval/body2hands
      - pipeline/eval/mean_pose
      - pipeline/eval/reach_net
      - pipeline/eval/reach_net_s1
      - pipeline/eval/no_multiview
      - pipeline/eval/no_body
      - pipeline/eval/no_autoregressive
      - pipeline/eval/no_ray_embedding
      - pipeline/eval/cross_room
      - reports/train/s1
      - reports/train/s2
      - reports/train/hamer
      - reports/train/wilor
      - reports/train/arcticnet_sf
      - reports/train/arcticnet_lstm
      - reports/train/body2hands
      - reports/train/no_multiview_s1
      - reports/train/no_multiview_s2
      - reports/train/no_body_s1
      - reports/train/no_body_s2
      - reports/train/no_autoregressive_s1
      - reports/train/no_autoregressive_s2
      - reports/train/no_ray_embedding_s1
      - reports/train/no_ray_embedding_s2
      - reports/train/cross_room_s1
      - reports/train/cross_room_s2
      - reports/twin_stats.json
      - pipeline/tokens
      - pipeline/captures
      - reach/report
      - reach/stats.py
      - reach/annotate/accuracy.py
      - reach/annotate/hand_keypoint.py
      - reach/split.py
    params:
      - cross_room.test_room
    outs:
      - reports/tables/baselines.md:
          cache: false
      - reports/tables/baselines.tex:
          cache: false
      - reports/tables/baselines.csv:
          cache: false
      - reports/tables/distance.md:
          cache: false
      - reports/tables/distance.tex:
          cache: false
      - reports/tables/distance.csv:
          cache: false
      - reports/tables/ablations.md:
          cache: false
      - reports/tables/ablations.tex:
          cache: false
      - reports/tables/ablations.csv:
          cache: false
      - reports/tables/generalisation.md:
          cache: false
      - reports/tables/generalisation.tex:
          cache: false
      - reports/tables/generalisation.csv:
          cache: false
      - reports/tables/annotation_accuracy.md:
          cache: false
      - reports/tables/annotation_accuracy.tex:
          cache: false
      - reports/tables/annotation_accuracy.csv:
          cache: false
      - reports/tables/dataset.md:
          cache: false
      - reports/tables/dataset.tex:
          cache: false
      - reports/tables/dataset.csv:
          cache: false
      - reports/figures/qualitative.png:
          cache: false
      - reports/figures/trajectory.png:
          cache: false
      - reports/figures/curves.png:
          cache: false
      - reports/README.md:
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
  - reports/train/hamer/plots/metrics:
      x: step
  - reports/train/wilor/plots/metrics:
      x: step
  - reports/train/arcticnet_sf/plots/metrics:
      x: step
  - reports/train/arcticnet_lstm/plots/metrics:
      x: step
  - reports/train/body2hands/plots/metrics:
      x: step
  - reports/train/no_multiview_s1/plots/metrics:
      x: step
  - reports/train/no_multiview_s2/plots/metrics:
      x: step
  - reports/train/no_body_s1/plots/metrics:
      x: step
  - reports/train/no_body_s2/plots/metrics:
      x: step
  - reports/train/no_autoregressive_s1/plots/metrics:
      x: step
  - reports/train/no_autoregressive_s2/plots/metrics:
      x: step
  - reports/train/no_ray_embedding_s1/plots/metrics:
      x: step
  - reports/train/no_ray_embedding_s2/plots/metrics:
      x: step
  - reports/train/cross_room_s1/plots/metrics:
      x: step
  - reports/train/cross_room_s2/plots/metrics:
      x: step
