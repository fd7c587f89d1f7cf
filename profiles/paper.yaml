# The paper's scale (REACH: 50 subjects, 16 room cameras of which 2-4 are used, 2704x2028 @ 60 FPS,
# 175-degree chest fisheyes). Far beyond a CPU machine: meant for a workstation with GPUs.
synth:
  n_subjects: 50
  takes_per_subject: 4
  activities_per_take: 6
  duration_s: 120.0
  fps: 60.0
  n_room_cameras: 16
  room_width: 2704
  room_height: 2028
  chest_size: 1920
split:
  n_val: 5
  n_test: 5
perception:
  hand_feature_dim: 1024
tokens:
  stride: 4  # 60 FPS sampled at 15 FPS
reach_net:
  pose_dim: 256
  pose_layers: 6
  pose_heads: 8
  dim: 1024
  layers: 6
  heads: 4
  mlp_ratio: 4.0
train:
  sequences: 8
  frames: 4
  lr: 0.00002
  weight_decay: 0.0001
  val_every: 2000
  ckpt_every: 2000
  s1:
    steps: 60000
    cameras: 4
  s2:
    steps: 60000
    cameras: 2
