# The paper's configuration with our measured improvements to its annotation; apply after it:
#   reach params show --profile profiles/paper.yaml --profile profiles/paper-improved.yaml
#   dvc exp run $(reach params set-args profiles/paper.yaml profiles/paper-improved.yaml)
# It differs from profiles/paper.yaml in these keys only (tests/test_profiles.py checks);
# docs/paper-profile.md compares the two annotations on the twin.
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
  pose_graph: true         # marker rays refine the similarity-aligned SfM trajectory (App. B: alignment only)
  ray_sigma_deg: 0.2
  graph_rot_sigma_deg: 0.1
  graph_trans_sigma_m: 0.003
  max_interp_gap: 8
  rig_fill: true           # a frame left unposed takes the other chest camera's pose through the rig (beyond App. B)
triangulate:
  method: consensus        # the largest set of cameras that agree (App. C: pairwise reliability)
  tau_m: 0.15
  accept_m: 0.1
  conf_min: 0.3
  min_views: 3             # 2 views cannot outvote a wrong detection (App. C: a reliable pair suffices)
  rolling_shutter: false
  resolve_sides: true      # views that swap left and right are mirrored per frame (beyond App. C)
