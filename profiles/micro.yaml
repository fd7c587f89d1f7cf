# The tiny profile of the end-to-end test (tests/test_e2e.py): every stage, seconds each.
# A profile replaces each section it names, whole (reach.params.apply_profile).
synth:
  rooms: [living_a, living_b]
  n_subjects: 3
  takes_per_subject: 1
  activities_per_take: 1
  duration_s: 1.0
  fps: 10.0
  n_room_cameras: 4
  room_width: 160
  room_height: 120
  chest_size: 192
  chest_fov_deg: 175.0
  noise_sigma: 0.01
  max_start_offset_s: 0.2  # a 1 s take with 0.5 s offsets leaves the flash numbering ambiguous
  max_drift_ppm: 50.0
  drop_rate: 0.002
  strobe_lead_s: 0.8
  window: active
  markers_at_strobe: 3  # the protocol: a chest camera sees 3+ ceiling markers through one strobe burst
  hand_poses: task
  hands: capsules
synth_arctic:
  n_subjects: 1
  seqs_per_subject: 1
  n_frames: 24  # ARCTIC's protocol drops 10 images at each end (arctic.trim_frames): 4 are evaluated
  width: 96
  height: 72
split:
  n_val: 1
  n_test: 1
  method: last
perception:
  weights: models/perception  # the shipped pretrained weights, frozen
  body: reach
  body_features: reach
  segmentation: body
  hand_detector: reach
  hand_regressor: reach
  external: weights
annotation_accuracy:
  n_manual: 10
  click_noise_px: 2.0
  click_reference_width_px: 2704
  clear_px: 30
tokens:
  stride: 1
  labels: truth  # the e2e checks the stages, not how many hands the weights find at 160x120
  sides: room
  conf_min: 0.3
  crop_px: 64
  threads: 2
reach_net:
  pose_dim: 16
  pose_layers: 1
  pose_heads: 2
  dim: 32
  layers: 1
  heads: 4
  mlp_ratio: 2.0
  ray_freqs: 4
  dropout: 0.1
train:
  sequences: 2
  frames: 3
  lr: 0.0003
  weight_decay: 0.01
  grad_clip: 1.0
  val_every: 2
  ckpt_every: 2
  threads: 1
  s1:
    steps: 3
    cameras: 4
    lr: null
  s2:
    steps: 2
    cameras: 2
    lr: 0.0001
  loss:
    R: 1.0
    T: 1.0
    beta: 1.0
    theta: 1.0
    J: 1.0
    C: 0.1
cross_room:  # one training subject (living_a) and one test subject (living_a): the mechanics only
  train_room: living_a
  test_room: living_a
