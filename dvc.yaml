stages:
  synth:
    cmd: reach synth --captures pipeline/captures --truth pipeline/truth --stats reports/twin_stats.json --figure reports/figures/twin.png --hands-figure reports/figures/twin_hands.png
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
    - reach/stages/synth.py
    - reach/synth
    params:
    - base.seed
    - split
    - synth
    outs:
    - pipeline/captures
    - pipeline/truth
    - reports/figures/twin.png:
        cache: false
    - reports/figures/twin_hands.png:
        cache: false
    metrics:
    - reports/twin_stats.json:
        cache: false
  synth_arctic:
    cmd: reach synth-arctic --out pipeline/arctic
    deps:
    - reach/__init__.py
    - reach/cli.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/body
    - reach/geometry/__init__.py
    - reach/geometry/cameras.py
    - reach/geometry/rotations.py
    - reach/io/__init__.py
    - reach/io/atomic.py
    - reach/io/errors.py
    - reach/io/identifiers.py
    - reach/render
    - reach/stages/__init__.py
    - reach/stages/synth_arctic.py
    - reach/synth/__init__.py
    - reach/synth/arctic.py
    - reach/synth/assemble.py
    - reach/synth/grasps.py
    - reach/synth/rooms.py
    params:
    - base.seed
    - synth_arctic
    outs:
    - pipeline/arctic
  sync:
    cmd: reach sync --captures pipeline/captures --out pipeline/sync
    deps:
    - pipeline/captures
    - reach/__init__.py
    - reach/cli.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/sync.py
    - reach/artifacts/__init__.py
    - reach/artifacts/sync.py
    - reach/geometry/__init__.py
    - reach/geometry/cameras.py
    - reach/geometry/rotations.py
    - reach/io
    - reach/stages/__init__.py
    - reach/stages/sync.py
    params:
    - sync
    outs:
    - pipeline/sync
  perception_eval:
    cmd: reach perception-eval --perception '${perception.weights}' --captures pipeline/captures --truth pipeline/truth --metrics reports/metrics/perception.json
    deps:
    - ${perception.weights}
    - pipeline/captures
    - pipeline/truth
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
    - reach/stages/perception_eval.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    params:
    - base.seed
    - split
    - body2d.person_score_min
    metrics:
    - reports/metrics/perception.json:
        cache: false
  body2d:
    cmd: reach body2d --captures pipeline/captures --perception '${perception.weights}' --out pipeline/body2d
    deps:
    - pipeline/captures
    - ${perception.weights}
    - reach/__init__.py
    - reach/cli.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/body2d.py
    - reach/artifacts/__init__.py
    - reach/artifacts/body2d.py
    - reach/body
    - reach/geometry
    - reach/io
    - reach/perception
    - reach/stages/__init__.py
    - reach/stages/body2d.py
    params:
    - perception.body
    - perception.segmentation
    - perception.external
    - body2d
    outs:
    - pipeline/body2d
  chest_pose:
    cmd: reach chest-pose --captures pipeline/captures --sync pipeline/sync --out pipeline/chest_pose
    deps:
    - pipeline/captures
    - pipeline/sync
    - reach/__init__.py
    - reach/cli.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/chest_pose.py
    - reach/annotate/markers.py
    - reach/artifacts/__init__.py
    - reach/artifacts/chest_pose.py
    - reach/artifacts/sync.py
    - reach/geometry
    - reach/io
    - reach/stages/__init__.py
    - reach/stages/chest_pose.py
    params:
    - chest_pose
    outs:
    - pipeline/chest_pose
  triangulate:
    cmd: reach triangulate --captures pipeline/captures --sync pipeline/sync --chest-pose pipeline/chest_pose --body2d pipeline/body2d --out pipeline/triangulate
    deps:
    - pipeline/captures
    - pipeline/sync
    - pipeline/chest_pose
    - pipeline/body2d
    - reach/__init__.py
    - reach/cli.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/triangulate.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/stages/__init__.py
    - reach/stages/triangulate.py
    params:
    - triangulate
    outs:
    - pipeline/triangulate
  annotate_hands:
    cmd: reach annotate-hands --captures pipeline/captures --sync pipeline/sync --chest-pose pipeline/chest_pose --triangulate pipeline/triangulate --body2d pipeline/body2d --perception '${perception.weights}' --out pipeline/annotations
    deps:
    - pipeline/captures
    - pipeline/sync
    - pipeline/chest_pose
    - pipeline/triangulate
    - pipeline/body2d
    - ${perception.weights}
    - reach/__init__.py
    - reach/cli.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/annotate_hands.py
    - reach/annotate/hand_keypoint.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/perception
    - reach/stages/__init__.py
    - reach/stages/annotate_hands.py
    params:
    - perception.hand_detector
    - perception.hand_regressor
    - perception.external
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
    - reach/__init__.py
    - reach/cli.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/split.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/accuracy.py
    - reach/annotate/chest_pose.py
    - reach/annotate/markers.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/stages/__init__.py
    - reach/stages/annotation_accuracy.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    params:
    - base.seed
    - split
    - annotation_accuracy
    - annotate.max_marker_gap_s
    - perception.hand_regressor
    - perception.external
    outs:
    - reports/tables/annotation.md:
        cache: false
    - reports/figures/chest_trajectories.png:
        cache: false
    metrics:
    - reports/metrics/annotation.json:
        cache: false
  tokens:
    cmd: reach tokens --captures pipeline/captures --sync pipeline/sync --body2d pipeline/body2d --labels pipeline/'${tokens.labels}' --perception '${perception.weights}' --out pipeline/tokens
    deps:
    - pipeline/captures
    - pipeline/sync
    - pipeline/body2d
    - ${perception.weights}
    - pipeline/${tokens.labels}
    - reach/__init__.py
    - reach/cli.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/split.py
    - reach/variants.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/perception
    - reach/stages/__init__.py
    - reach/stages/tokens.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    - reach/tokens
    params:
    - base.seed
    - split
    - perception.body_features
    - perception.hand_regressor
    - perception.external
    - tokens
    outs:
    - pipeline/tokens
  train_s1:
    cmd: reach train --stage 1 --tokens pipeline/tokens --out pipeline/train/s1 --curves reports/train/s1
    deps:
    - pipeline/tokens
    - reach/__init__.py
    - reach/cli.py
    - reach/curves.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/prediction.py
    - reach/training.py
    - reach/variants.py
    - reach/artifacts/__init__.py
    - reach/artifacts/annotations.py
    - reach/artifacts/body2d.py
    - reach/body
    - reach/geometry
    - reach/io
    - reach/models
    - reach/perception/__init__.py
    - reach/perception/body_model.py
    - reach/perception/checkpoint.py
    - reach/perception/crops.py
    - reach/perception/features.py
    - reach/perception/hand_regressor.py
    - reach/perception/nets.py
    - reach/stages/__init__.py
    - reach/stages/train.py
    - reach/tokens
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
    - perception.hand_regressor
    - perception.external
    outs:
    - pipeline/train/s1
    - reports/train/s1:
        cache: false
  train_s2:
    cmd: reach train --stage 2 --tokens pipeline/tokens --init pipeline/train/s1/model.pt --out pipeline/train/s2 --curves reports/train/s2
    deps:
    - pipeline/tokens
    - pipeline/train/s1
    - reach/__init__.py
    - reach/cli.py
    - reach/curves.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/prediction.py
    - reach/training.py
    - reach/variants.py
    - reach/artifacts/__init__.py
    - reach/artifacts/annotations.py
    - reach/artifacts/body2d.py
    - reach/body
    - reach/geometry
    - reach/io
    - reach/models
    - reach/perception/__init__.py
    - reach/perception/body_model.py
    - reach/perception/checkpoint.py
    - reach/perception/crops.py
    - reach/perception/features.py
    - reach/perception/hand_regressor.py
    - reach/perception/nets.py
    - reach/stages/__init__.py
    - reach/stages/train.py
    - reach/tokens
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
    - train.s2
    - perception.hand_regressor
    - perception.external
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
      - pipeline/captures
      - pipeline/truth
      - pipeline/sync
      - reach/__init__.py
      - reach/cli.py
      - reach/evaluation.py
      - reach/metrics.py
      - reach/params.py
      - reach/paths.py
      - reach/prediction.py
      - reach/variants.py
      - reach/artifacts
      - reach/body
      - reach/geometry
      - reach/io
      - reach/models
      - reach/perception/__init__.py
      - reach/perception/body_model.py
      - reach/perception/checkpoint.py
      - reach/perception/crops.py
      - reach/perception/features.py
      - reach/perception/hand_regressor.py
      - reach/perception/nets.py
      - reach/stages/__init__.py
      - reach/stages/evaluate.py
      - reach/synth/__init__.py
      - reach/synth/truth.py
      - reach/tokens
      params:
      - evaluate
      - perception.hand_regressor
      - perception.external
      outs:
      - pipeline/eval/${key}
      metrics:
      - reports/metrics/${key}.json:
          cache: false
  evaluate_mean_pose:
    cmd: reach evaluate mean_pose --mean-pose --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --annotations pipeline/annotations --out pipeline/eval/mean_pose --metrics reports/metrics/mean_pose.json
    deps:
    - pipeline/tokens
    - pipeline/captures
    - pipeline/truth
    - pipeline/sync
    - pipeline/annotations
    - reach/__init__.py
    - reach/cli.py
    - reach/evaluation.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/prediction.py
    - reach/variants.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/models
    - reach/perception/__init__.py
    - reach/perception/body_model.py
    - reach/perception/checkpoint.py
    - reach/perception/crops.py
    - reach/perception/features.py
    - reach/perception/hand_regressor.py
    - reach/perception/nets.py
    - reach/stages/__init__.py
    - reach/stages/evaluate.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    - reach/tokens
    params:
    - evaluate
    - perception.hand_regressor
    - perception.external
    outs:
    - pipeline/eval/mean_pose
    metrics:
    - reports/metrics/mean_pose.json:
        cache: false
  baselines:
    foreach: ${baselines.names}
    do:
      cmd: reach baseline '${item}' --tokens pipeline/tokens --perception '${perception.weights}'
      deps:
      - pipeline/tokens
      - ${perception.weights}
      - reach/__init__.py
      - reach/cli.py
      - reach/curves.py
      - reach/evaluation.py
      - reach/metrics.py
      - reach/params.py
      - reach/paths.py
      - reach/prediction.py
      - reach/training.py
      - reach/variants.py
      - reach/artifacts
      - reach/body
      - reach/geometry
      - reach/io
      - reach/models
      - reach/perception
      - reach/stages/__init__.py
      - reach/stages/baseline.py
      - reach/synth/__init__.py
      - reach/synth/truth.py
      - reach/tokens
      params:
      - base.seed
      - baselines
      - perception.hand_regressor
      - perception.external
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
      - pipeline/train/${item}
      - reports/train/${item}:
          cache: false
  evaluate_baselines:
    foreach: ${baselines.names}
    do:
      cmd: reach evaluate '${item}' --checkpoint pipeline/train/'${item}'/model.pt --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --out pipeline/eval/'${item}' --metrics reports/metrics/'${item}'.json
      deps:
      - pipeline/train/${item}
      - pipeline/tokens
      - pipeline/captures
      - pipeline/truth
      - pipeline/sync
      - reach/__init__.py
      - reach/cli.py
      - reach/evaluation.py
      - reach/metrics.py
      - reach/params.py
      - reach/paths.py
      - reach/prediction.py
      - reach/variants.py
      - reach/artifacts
      - reach/body
      - reach/geometry
      - reach/io
      - reach/models
      - reach/perception/__init__.py
      - reach/perception/body_model.py
      - reach/perception/checkpoint.py
      - reach/perception/crops.py
      - reach/perception/features.py
      - reach/perception/hand_regressor.py
      - reach/perception/nets.py
      - reach/stages/__init__.py
      - reach/stages/evaluate.py
      - reach/synth/__init__.py
      - reach/synth/truth.py
      - reach/tokens
      params:
      - evaluate
      - perception.hand_regressor
      - perception.external
      outs:
      - pipeline/eval/${item}
      metrics:
      - reports/metrics/${item}.json:
          cache: false
  ablations:
    foreach: ${ablations}
    do:
      cmd: reach ablation '${key}' --tokens pipeline/tokens
      deps:
      - pipeline/tokens
      - reach/__init__.py
      - reach/cli.py
      - reach/curves.py
      - reach/evaluation.py
      - reach/metrics.py
      - reach/params.py
      - reach/paths.py
      - reach/prediction.py
      - reach/training.py
      - reach/variants.py
      - reach/artifacts
      - reach/body
      - reach/geometry
      - reach/io
      - reach/models
      - reach/perception/__init__.py
      - reach/perception/body_model.py
      - reach/perception/checkpoint.py
      - reach/perception/crops.py
      - reach/perception/features.py
      - reach/perception/hand_regressor.py
      - reach/perception/nets.py
      - reach/stages/__init__.py
      - reach/stages/ablation.py
      - reach/synth/__init__.py
      - reach/synth/truth.py
      - reach/tokens
      params:
      - base.seed
      - ablations.${key}
      - reach_net
      - train
      - perception.hand_regressor
      - perception.external
      outs:
      - pipeline/train/${key}
      - reports/train/${key}_s1:
          cache: false
      - reports/train/${key}_s2:
          cache: false
  evaluate_ablations:
    foreach: ${ablations}
    do:
      cmd: reach evaluate '${key}' --checkpoint pipeline/train/'${key}'/s2/model.pt --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --out pipeline/eval/'${key}' --metrics reports/metrics/'${key}'.json
      deps:
      - pipeline/train/${key}
      - pipeline/tokens
      - pipeline/captures
      - pipeline/truth
      - pipeline/sync
      - reach/__init__.py
      - reach/cli.py
      - reach/evaluation.py
      - reach/metrics.py
      - reach/params.py
      - reach/paths.py
      - reach/prediction.py
      - reach/variants.py
      - reach/artifacts
      - reach/body
      - reach/geometry
      - reach/io
      - reach/models
      - reach/perception/__init__.py
      - reach/perception/body_model.py
      - reach/perception/checkpoint.py
      - reach/perception/crops.py
      - reach/perception/features.py
      - reach/perception/hand_regressor.py
      - reach/perception/nets.py
      - reach/stages/__init__.py
      - reach/stages/evaluate.py
      - reach/synth/__init__.py
      - reach/synth/truth.py
      - reach/tokens
      params:
      - evaluate
      - perception.hand_regressor
      - perception.external
      outs:
      - pipeline/eval/${key}
      metrics:
      - reports/metrics/${key}.json:
          cache: false
  cross_room:
    cmd: reach cross-room --tokens pipeline/tokens
    deps:
    - pipeline/tokens
    - reach/__init__.py
    - reach/cli.py
    - reach/curves.py
    - reach/evaluation.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/prediction.py
    - reach/training.py
    - reach/variants.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/models
    - reach/perception/__init__.py
    - reach/perception/body_model.py
    - reach/perception/checkpoint.py
    - reach/perception/crops.py
    - reach/perception/features.py
    - reach/perception/hand_regressor.py
    - reach/perception/nets.py
    - reach/stages/__init__.py
    - reach/stages/cross_room.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    - reach/tokens
    params:
    - base.seed
    - cross_room.train_room
    - reach_net
    - train
    - perception.hand_regressor
    - perception.external
    outs:
    - pipeline/train/cross_room
    - reports/train/cross_room_s1:
        cache: false
    - reports/train/cross_room_s2:
        cache: false
  evaluate_cross_room:
    cmd: reach evaluate cross_room --checkpoint pipeline/train/cross_room/s2/model.pt --tokens pipeline/tokens --captures pipeline/captures --truth pipeline/truth --sync pipeline/sync --room '${cross_room.test_room}' --out pipeline/eval/cross_room --metrics reports/metrics/cross_room.json
    deps:
    - pipeline/train/cross_room
    - pipeline/tokens
    - pipeline/captures
    - pipeline/truth
    - pipeline/sync
    - reach/__init__.py
    - reach/cli.py
    - reach/evaluation.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/prediction.py
    - reach/variants.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/models
    - reach/perception/__init__.py
    - reach/perception/body_model.py
    - reach/perception/checkpoint.py
    - reach/perception/crops.py
    - reach/perception/features.py
    - reach/perception/hand_regressor.py
    - reach/perception/nets.py
    - reach/stages/__init__.py
    - reach/stages/evaluate.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    - reach/tokens
    params:
    - evaluate
    - perception.hand_regressor
    - perception.external
    outs:
    - pipeline/eval/cross_room
    metrics:
    - reports/metrics/cross_room.json:
        cache: false
  arctic:
    cmd: reach arctic --root '${arctic.root}' --checkpoint pipeline/train/s2/model.pt --perception '${perception.weights}' --tokens pipeline/tokens --out pipeline/eval/arctic --metrics reports/metrics/arctic.json
    deps:
    - ${arctic.root}
    - pipeline/train/s2
    - ${perception.weights}
    - pipeline/tokens
    - reach/__init__.py
    - reach/cli.py
    - reach/curves.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/prediction.py
    - reach/training.py
    - reach/variants.py
    - reach/arctic
    - reach/artifacts/__init__.py
    - reach/artifacts/annotations.py
    - reach/artifacts/body2d.py
    - reach/body
    - reach/geometry
    - reach/io
    - reach/models
    - reach/perception
    - reach/stages/__init__.py
    - reach/stages/arctic.py
    - reach/tokens
    params:
    - arctic
    - perception.body
    - perception.body_features
    - perception.hand_regressor
    - perception.external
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
    - reach/__init__.py
    - reach/cli.py
    - reach/metrics.py
    - reach/params.py
    - reach/paths.py
    - reach/stats.py
    - reach/variants.py
    - reach/annotate/__init__.py
    - reach/annotate/accuracy.py
    - reach/annotate/chest_pose.py
    - reach/annotate/markers.py
    - reach/artifacts
    - reach/body
    - reach/geometry
    - reach/io
    - reach/report
    - reach/stages/__init__.py
    - reach/stages/report.py
    - reach/synth/__init__.py
    - reach/synth/truth.py
    params:
    - cross_room.test_room
    outs:
    - reports/tables/baselines.md:
        cache: false
    - reports/tables/baselines.tex:
        cache: false
    - reports/tables/baselines.csv:
        cache: false
    - reports/tables/placement.md:
        cache: false
    - reports/tables/placement.tex:
        cache: false
    - reports/tables/placement.csv:
        cache: false
    - reports/tables/per_take.md:
        cache: false
    - reports/tables/per_take.tex:
        cache: false
    - reports/tables/per_take.csv:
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
