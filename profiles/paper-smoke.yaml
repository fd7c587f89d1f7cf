# The paper's configuration (profiles/paper.yaml) at smoke scale: apply after it, e.g.
#   dvc exp run $(reach params set-args profiles/paper.yaml profiles/paper-smoke.yaml)
# Only counts, sizes and durations differ from the paper (tests/test_profiles.py checks), and
# one label source: the paper-scale weights train for 4 steps here (`make pretrain` first) and find no hand to annotate, so the
# tokens carry the twin's truth as labels. The networks keep the paper's widths and depths.
synth:
  rooms: [living_a, living_b]
  n_subjects: 4            # s01, s03 in living_a; s02, s04 in living_b
  takes_per_subject: 1
  activities_per_take: 1
  duration_s: 1.0
  fps: 60.0
  n_room_cameras: 4
  room_width: 320
  room_height: 240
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
  n_val: 1                 # random with seed 0: test s04 (living_b), val s01, train s02 and s03
  n_test: 1
  method: random
pretrain:
  seed: 1000
  corpus:
    rooms: [living_a, living_b]
    n_subjects: 4
    takes_per_subject: 1
    activities_per_take: 1
    duration_s: 1.0
    fps: 15.0
    n_room_cameras: 4
    room_width: 320
    room_height: 240
    chest_size: 192
    chest_fov_deg: 175.0
    noise_sigma: 0.01
    max_start_offset_s: 0.2
    max_drift_ppm: 50.0
    drop_rate: 0.002
    strobe_lead_s: 0.8
    window: active
    markers_at_strobe: 0  # no protocol (the shipped weights' corpus was rendered without one)
    hand_poses: broad
    hands: capsules
  n_val: 1
  scale: paper
  sample_stride: 1
  person_detector_steps: 4
  body_steps: 4
  hand_detector_steps: 4
  hand_detector_widths: [8, 16, 24, 32]
  hand_detector_input: 192
  person_detector_input: [360, 480]
  hand_regressor_steps: 4
  batch: 4
  lr: 0.01
  hand_regressor_batch: 4
  hand_regressor_lr: 0.001
  hand_regressor_backbone: vit
  hand_feature_dim: 1024
  threads: 2
annotation_accuracy:
  n_manual: 10
  click_noise_px: 2.0
  click_reference_width_px: 2704
  clear_px: 30
tokens:
  stride: 4
  labels: truth            # the one non-scale change (see the top)
  sides: room
  conf_min: 0.3
  crop_px: 256
  threads: 2
train:
  sequences: 2
  frames: 4
  lr: 0.00002
  weight_decay: 0.0001
  grad_clip: 1.0
  val_every: 2
  ckpt_every: 2
  threads: 2
  s1:
    steps: 2
    cameras: 4
    lr: null
  s2:
    steps: 2
    cameras: 2
    lr: null
  loss:
    R: 1.0
    T: 1.0
    beta: 1.0
    theta: 1.0
    J: 1.0
    C: 0.1
