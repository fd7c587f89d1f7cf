# The tiny profile of the end-to-end test (tests/test_e2e.py): every stage, seconds each.
synth:
  n_subjects: 3
  activities_per_take: 1
  duration_s: 1.0
  fps: 10.0
  room_width: 160
  room_height: 120
  chest_size: 192
  strobe_lead_s: 0.8
  max_start_offset_s: 0.2  # a 1 s take with 0.5 s offsets leaves the flash numbering ambiguous
synth_arctic:
  n_subjects: 1
  seqs_per_subject: 1
  n_frames: 4
  width: 96
  height: 72
split:
  n_val: 1
  n_test: 1
perception:
  person_detector_steps: 4
  body_steps: 4
  hand_detector_steps: 4
  hand_regressor_steps: 4
  batch: 4
  hand_regressor_batch: 8
  threads: 1
annotation_accuracy:
  n_manual: 10
tokens:
  labels: truth  # the micro stand-ins train for 4 steps and find no hand to annotate
reach_net:
  pose_dim: 16
  pose_layers: 1
  pose_heads: 2
  dim: 32
  layers: 1
  heads: 4
train:
  sequences: 2
  frames: 3
  val_every: 2
  ckpt_every: 2
  threads: 1
  s1:
    steps: 3
    cameras: 4
  s2:
    steps: 2
    cameras: 2
cross_room:  # one training subject (living_a) and one test subject (living_a): the mechanics only
  train_room: living_a
  test_room: living_a
