# Demo scale: the whole `dvc repro` runs on a 2-core CPU machine. The paper's configuration is
# profiles/paper.yaml (see docs/paper-profile.md): a profile replaces each section it names, whole;
# apply it with `reach params apply` or `dvc exp run $(reach params set-args profiles/paper.yaml)`.
base:
  seed: 0
synth:
  rooms: [living_a, living_b]
  n_subjects: 20  # 14 train / 3 val / 3 test (split below)
  takes_per_subject: 1
  activities_per_take: 3  # the take's window is the busiest stretch of three: test hands near, mid and far (docs/findings.md)
  duration_s: 2.0  # short takes keep 20 people within the CPU budget
  fps: 15.0
  n_room_cameras: 4
  room_width: 2080  # the paper's hand sizes (40 px at 4 m, 20 px at 8 m) at the twin's 84° field of view
  room_height: 1560
  chest_size: 384
  chest_fov_deg: 175.0
  noise_sigma: 0.01
  max_start_offset_s: 0.5
  max_drift_ppm: 50.0
  drop_rate: 0.002
  strobe_lead_s: 0.8
  window: active
  markers_at_strobe: 3  # the protocol: a chest camera sees 3+ ceiling markers through one strobe burst
  hand_poses: task  # the scripts' fingers (broad: every articulation, for a perception corpus)
  hands: capsules  # one capsule per bone (mesh: the hand model's skinned mesh; docs/findings.md)
synth_arctic:
  n_subjects: 2
  seqs_per_subject: 2
  n_frames: 44  # ARCTIC's protocol evaluates all but 10 images at each end (arctic.trim_frames)
  width: 320
  height: 240
split:
  n_val: 3
  n_test: 3
  method: last  # the last subjects by id: the twin alternates rooms, so each split holds both (paper: random)
sync:
  workers: 2
  min_rise: 0.15  # relative brightening of a row that counts as lit
  min_peak: 0.5
  noise_k: 6.0
  baseline_frames: 15  # odd
  dup_level: 16
  dup_ratio: 0.01
  dup_min_motion_px: 50
  outlier_ms: 0.5  # edge residuals beyond this are rejected (twin at 200 ppm, 3 % drops: worst frame 0.93 ms at 0.5, 2.87 at 3.0)
  match_tol: 0.25  # fraction of the strobe's flash period
  max_drift_ppm: 1000.0
perception:
  weights: models/perception  # the pretrained, frozen checkpoints (pretrain/dvc.yaml; model cards beside them)
  body: reach
  body_features: reach
  segmentation: body
  hand_detector: reach
  hand_regressor: reach
  external: weights  # official weights you supply (HaMeR, ...): `reach backends` lists the files
pretrain:  # the perception models' own corpus and training: `make pretrain`, not the default repro
  seed: 1000  # people, motion, furniture jitter, cameras and markers the twin (base.seed) never draws
  corpus:
    rooms: [living_a, living_b]
    n_subjects: 96
    takes_per_subject: 1
    activities_per_take: 1
    duration_s: 1.5
    fps: 15.0
    n_room_cameras: 4
    room_width: 640
    room_height: 480
    chest_size: 384
    chest_fov_deg: 175.0
    noise_sigma: 0.01
    max_start_offset_s: 0.5
    max_drift_ppm: 50.0
    drop_rate: 0.002
    strobe_lead_s: 0.8
    window: active
    markers_at_strobe: 0  # no protocol (the shipped weights' corpus was rendered without one)
    hand_poses: task  # the shipped weights' corpus; broad (reach.synth.hand_prior) left the regressor at its prior (docs/findings.md)
    hands: capsules  # the shipped weights' corpus
  n_val: 8  # held-out corpus people, for the model cards
  scale: demo  # input sizes and widths (paper: 256x192 person, 256x256 hand crops)
  sample_stride: 1
  person_detector_steps: 1500
  body_steps: 5000
  hand_detector_steps: 2000
  hand_detector_widths: [8, 16, 24, 32]  # the chest hand detector: encoder channels at strides 2, 4, 8, 16 (bench/hand_detector_variants.py)
  hand_detector_input: 192  # square px of the 384² chest frame
  person_detector_input: [180, 240]  # h, w px each room frame is resized to (90x120 lost limbs: bench/body_boxes.py)
  hand_regressor_steps: 3000
  batch: 16
  lr: 0.01
  hand_regressor_batch: 64
  hand_regressor_lr: 0.001
  hand_regressor_backbone: cnn  # the hand regressor's network: a ViT (HaMeR's kind) or a CNN (bench/hand_crop_learnability.py)
  hand_feature_dim: 256
  threads: 2
body2d:
  frame_stride: 1
  person_score_min: 0.3
chest_pose:
  workers: 2
  upsample: 4.0
  max_marker_err_deg: 1.0
  min_pnp_markers: 2
  keyframe_stride: 3
  max_features: 1024
  overlap: 5
  init_min_tri_angle_deg: 8.0
  lens_margin_deg: 2.0
  seed: 0
  densify_missing: true
  track_frames: true
  min_align_frames: 5
  max_model_disagreement_m: 0.15
  pose_graph: true
  ray_sigma_deg: 0.2
  graph_rot_sigma_deg: 0.1
  graph_trans_sigma_m: 0.003
  max_interp_gap: 8
  rig_fill: true  # unposed frames take the other chest camera's pose through the rig (sync time base)
triangulate:
  method: consensus
  tau_m: 0.15
  accept_m: 0.1
  conf_min: 0.3
  min_views: 3
  rolling_shutter: false
  resolve_sides: true
annotate:
  score_min: 0.3
  box_scale: 1.25
  neighbour_weight: 0.5
  batch: 32
  ratios: [0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0]
  ratio_frames: 24
  max_marker_gap_s: 0.5  # chest frames farther from a marker-posed frame are not used (pose confidence)
annotation_accuracy:
  n_manual: 100
  click_noise_px: 2.0  # at the paper's 2704 px wide cameras; scaled to each camera's width
  click_reference_width_px: 2704
  clear_px: 30
tokens:
  stride: 1
  labels: annotations
  sides: room  # left/right agreed across the room views, told apart by the head's facing
  conf_min: 0.3
  crop_px: 64
  threads: 2
reach_net:
  pose_dim: 64
  pose_layers: 2
  pose_heads: 4
  dim: 128
  layers: 2
  heads: 4
  mlp_ratio: 2.0
  ray_freqs: 4
  dropout: 0.1
train:
  # demo scale: the full model, its four ablations, cross-room and the baselines all train within
  # the experiments' CPU budget (paper: 8 sequences, 60k steps per stage: profiles/paper.yaml);
  # 150 + 150 steps left the world orientation at chance (docs/findings.md)
  sequences: 4
  frames: 4
  lr: 0.0003
  weight_decay: 0.01
  grad_clip: 1.0
  val_every: 250
  ckpt_every: 250
  threads: 2
  s1:
    steps: 1000
    cameras: 4
    lr: null  # train.lr
  s2:
    steps: 500
    cameras: 2
    lr: 0.0001
  loss:
    R: 1.0
    T: 1.0
    beta: 1.0
    theta: 1.0
    J: 1.0
    C: 0.1
evaluate:
  n_cameras: 2
  clip_s: 1.0
ablations:  # each trains both stages like the full model with one component removed
  no_multiview:
    cameras: 1
    use_body: true
    autoregressive: true
    ray_after_first: true
  no_body:
    cameras: null  # the stages' own N
    use_body: false
    autoregressive: true
    ray_after_first: true
  no_autoregressive:
    cameras: null
    use_body: true
    autoregressive: false
    ray_after_first: true
  no_ray_embedding:
    cameras: null
    use_body: true
    autoregressive: true
    ray_after_first: false
baselines:
  names: [hamer, wilor, arcticnet_sf, arcticnet_lstm, body2hands]
  steps: null  # null: train.s2.steps, as the paper fine-tunes them for its second stage's iterations
  lr: 0.0003
cross_room:
  train_room: living_a
  test_room: living_b
arctic:
  root: pipeline/arctic
  views:
  - 1
  - 5
  mano_dir: null
  trim_frames: 10  # ARCTIC's splits drop the first and last 10 images of each sequence
  images: auto  # images/ where a sequence has them, else cropped_images/ (needs processed_seqs/)
