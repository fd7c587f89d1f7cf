# The paper's configuration (REACH: Hand Pose Estimation from Room Corners), every section whole.
#
# A profile replaces each section it names (reach.params.apply_profile), and this one names them
# all, so no demo value of params.yaml survives. Each value is the paper's, with its place
# (Sec. 3 dataset, Sec. 4 REACH-Net, Sec. 5 experiments, App. B chest poses, App. C wrist
# triangulation, App. D model and training details); "paper: silent" marks our choice where
# the paper states none. tests/test_profiles.py asserts the paper's numbers key by key.
#   reach params show --profile profiles/paper.yaml          # the merged, validated params
#   dvc exp run $(reach params set-args profiles/paper.yaml) # far beyond a CPU: GPUs and days
# docs/paper-profile.md prints it next to the paper's values; profiles/paper-smoke.yaml runs it
# end to end on a small twin, profiles/paper-improved.yaml adds our measured improvements.
base:
  seed: 0                  # paper: silent
synth:
  rooms: [living_a, living_b]  # Sec. 5.4: "the two rooms in our dataset"
  n_subjects: 50           # Sec. 3.1: 50 participants
  takes_per_subject: 4     # paper: silent (1M room-camera frames in all, take lengths not given)
  activities_per_take: 6   # paper: silent (wipe, shelf and sofa, remote, fold clothes, ...)
  duration_s: 120.0        # paper: silent
  fps: 60.0                # Sec. 3.1: 60 FPS
  n_room_cameras: 16       # Sec. 3.1: 16 cameras in the ceiling corners and on the walls
  room_width: 2704         # Sec. 3.1: 2704 x 2028 px
  room_height: 2028
  chest_size: 1920         # paper: silent (GoPro 12; the twin's chest view is square)
  chest_fov_deg: 175.0     # Sec. 3.2: Max Lens Mod 2, 175 degrees
  noise_sigma: 0.01        # the twin's sensor model (paper: a real capture)
  max_start_offset_s: 0.5  # the twin's clocks (paper: strobe-synchronised before and after)
  max_drift_ppm: 50.0
  drop_rate: 0.002
  strobe_lead_s: 0.8
  window: active
  markers_at_strobe: 3  # the protocol: a chest camera sees 3+ ceiling markers through one strobe burst
  hand_poses: task         # the twin's scripted fingers (paper: a real capture)
  hands: capsules           # one capsule per bone (paper: a real capture)
synth_arctic:              # the ARCTIC-layout twin (real ARCTIC: point arctic.root at it)
  n_subjects: 2
  seqs_per_subject: 2
  n_frames: 24
  width: 320
  height: 240
split:
  n_val: 5                 # App. D: 40 / 5 / 5 subjects,
  n_test: 5
  method: random           # App. D: "randomly split" (drawn from base.seed)
perception:
  weights: models/perception-paper  # the pretrained weights at the paper's scale: `make pretrain`
                           #   with this profile applied (not shipped: hours of CPU; paper: released weights)
  body: reach              # ViTPose + SAM2 + ResNet stand-in (profiles/official.yaml: ViTPose, HaMeR, MediaPipe)
  body_features: reach     # ResNet layer 3 stand-in (profiles/official.yaml: resnet)
  segmentation: body       # SAM2 stand-in: the body model's own segmentation head
  hand_detector: reach     # MediaPipe stand-in
  hand_regressor: reach    # HaMeR stand-in
  external: weights        # official weights you supply (unused by the stand-ins)
pretrain:                  # paper: released weights, trained on public datasets (ours: a corpus of our own)
  seed: 1000               # people, rooms' furniture, cameras and markers the twin never draws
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
    hand_poses: broad      # every articulation (paper: FreiHAND, HO3D, ... behind HaMeR)
    hands: capsules    # as the shipped weights' corpus
  n_val: 8
  scale: paper             # Sec. 3.2 / 4.1: HaMeR's 256 x 256 hand crops, ViTPose's person crops,
                           #   256-d ResNet layer-3 body features
  sample_stride: 1
  person_detector_steps: 400
  body_steps: 1800
  hand_detector_steps: 600
  hand_detector_widths: [8, 16, 24, 32]
  hand_detector_input: 192
  person_detector_input: [360, 480]
  hand_regressor_steps: 150
  batch: 16
  lr: 0.01
  hand_regressor_batch: 64
  hand_regressor_lr: 0.001
  hand_regressor_backbone: vit  # Sec. 3.2: HaMeR, a ViT
  hand_feature_dim: 1024   # App. D: e = 256 + 1024 + 1024
  threads: 2
body2d:
  frame_stride: 1          # Sec. 3.2: "for every single frame"
  person_score_min: 0.3    # paper: silent
sync:
  workers: 2               # compute only
  min_rise: 0.15           # paper: silent (the strobe detector's thresholds are ours)
  min_peak: 0.5            # paper: silent
  noise_k: 6.0             # paper: silent
  baseline_frames: 15      # paper: silent
  dup_level: 16            # paper: silent
  dup_ratio: 0.01          # paper: silent
  dup_min_motion_px: 50    # paper: silent
  outlier_ms: 0.5          # paper: silent
  match_tol: 0.25          # paper: silent
  max_drift_ppm: 1000.0    # paper: silent
chest_pose:
  workers: 2               # compute only
  upsample: 4.0            # paper: silent (marker re-reads in virtual views are ours)
  max_marker_err_deg: 1.0  # paper: silent
  min_pnp_markers: 2       # paper: silent
  keyframe_stride: 3       # paper: ORB-SLAM3 tracks every frame; our SfM registers every 3rd as a keyframe
  max_features: 1024       # paper: silent (SfM in place of ORB-SLAM3)
  overlap: 5               # paper: silent
  init_min_tri_angle_deg: 8.0  # paper: silent
  lens_margin_deg: 2.0     # paper: silent
  seed: 0                  # paper: silent
  densify_missing: true    # paper: silent
  track_frames: true       # paper: SLAM tracks every frame
  min_align_frames: 5      # paper: silent
  max_model_disagreement_m: 0.15  # paper: silent
  pose_graph: false        # App. B: the SLAM trajectory similarity-aligned to the marker poses, nothing more
  ray_sigma_deg: 0.2       # used only by the pose graph
  graph_rot_sigma_deg: 0.1
  graph_trans_sigma_m: 0.003
  max_interp_gap: 8        # paper: silent
  rig_fill: false          # paper: each chest camera posed on its own
triangulate:
  method: paper            # App. C: reliable camera pairs, then the reliable cameras together
  tau_m: 0.15              # App. C: "a certain threshold" (pair agreement); value ours
  accept_m: 0.1            # App. C: "a certain threshold" (acceptance); value ours
  conf_min: 0.3            # paper: silent
  min_views: 2             # App. C: one reliable pair suffices
  rolling_shutter: false   # paper: silent (the twin renders each frame at one instant)
  resolve_sides: false     # paper: silent (each keypoint triangulated on its own)
annotate:
  score_min: 0.3           # paper: silent
  box_scale: 1.0           # Sec. 3.2: the virtual camera "has the same FoV as the longer side of the bounding box"
  neighbour_weight: 0.0    # Sec. 3.2: each frame annotated from its own estimates (no temporal fusion named)
  batch: 32                # compute only
  ratios: [0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0]  # Sec. 3.2: the ratio that best fits the hand masks
  ratio_frames: 24         # paper: silent
  max_marker_gap_s: 1.0e9  # paper: every frame its ORB-SLAM3 trajectory poses
annotation_accuracy:
  n_manual: 100            # Sec. 5.1: 100 random frames, 2D keypoints clicked in all clear views
  click_noise_px: 2.0      # paper: silent (the clicks' error)
  click_reference_width_px: 2704  # Sec. 3.1
  clear_px: 30             # paper: silent ("clear views")
tokens:
  stride: 4                # App. D: temporal stride 4 (60 FPS sampled at 15 FPS)
  labels: annotations      # Sec. 3.2: trained on the automatic annotation
  sides: room              # paper: silent (sides agreed across the room views)
  conf_min: 0.3            # paper: silent
  crop_px: 256             # Sec. 3.2: HaMeR's 256 x 256 input (the baselines' crops)
  threads: 2
reach_net:
  pose_dim: 256            # App. D: Pose Encoder 6 layers, 8 heads, hidden 256
  pose_layers: 6
  pose_heads: 8
  dim: 1024                # App. D: encoder-decoder 6 layers, 4 heads, hidden 1024
  layers: 6
  heads: 4
  mlp_ratio: 4.0           # paper: silent (the Transformer's usual 4 x)
  ray_freqs: 4             # paper: silent
  dropout: 0.0             # paper: names none
train:
  sequences: 8             # App. D: 8 temporal batches of 4 frames
  frames: 4
  lr: 0.00002              # App. D: AdamW, learning rate 2e-5, weight decay 1e-4
  weight_decay: 0.0001
  grad_clip: 1.0           # paper: silent
  val_every: 2000          # paper: silent
  ckpt_every: 2000
  threads: 2
  s1:
    steps: 60000           # App. D: 60k iterations per stage
    cameras: 4             # Sec. 4.4: N = 4 in the first stage,
    lr: null               #   at train.lr (the paper gives one rate)
  s2:
    steps: 60000
    cameras: 2             # Sec. 4.4: then N = 2
    lr: null
  loss:                    # App. D: all 1, lambda_C 0.1
    R: 1.0
    T: 1.0
    beta: 1.0
    theta: 1.0
    J: 1.0
    C: 0.1
evaluate:
  n_cameras: 2             # Sec. 4: "typically 2 or 3" cameras; stage 2 trains with N = 2
  clip_s: 1.0              # paper: silent (the Welch t-test's samples)
ablations:                 # Sec. 5.5: w/o multiview, body pose, autoregression, ray embedding after frame 1
  no_multiview:
    cameras: 1
    use_body: true
    autoregressive: true
    ray_after_first: true
  no_body:
    cameras: null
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
  names: [hamer, wilor, arcticnet_sf, arcticnet_lstm, body2hands]  # Sec. 5.2
  steps: null              # Sec. 5.2: fine-tuned for as many iterations as the second stage
  lr: 0.00002              # paper: silent; REACH-Net's rate, its only stated one
cross_room:                # Sec. 5.4: trained on one room, tested on the other
  train_room: living_a
  test_room: living_b
arctic:
  root: pipeline/arctic    # Sec. 5.4: zero-shot on ARCTIC (a user points this at the real data)
  views: [1, 5]            # paper: silent (two allocentric views, as stage 2's N = 2)
  mano_dir: null
  trim_frames: 10          # ARCTIC's protocol (src/arctic/split.py): first and last 10 images dropped
  images: auto             # images/ where a sequence has them, else ARCTIC's cropped_images/
