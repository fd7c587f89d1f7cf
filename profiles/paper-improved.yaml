# The paper's configuration with our measured improvements to its annotation; apply after it:
#   reach params show --profile profiles/paper.yaml --profile profiles/paper-improved.yaml
#   dvc exp run $(reach params set-args profiles/paper.yaml profiles/paper-improved.yaml)
# It differs from profiles/paper.yaml in these keys only (tests/test_profiles.py checks);
# docs/paper-profile.md compares the two annotations on the twin.
chest_pose:
  workers: 2
  keyframe_stride: 3
  pose_graph: true         # marker rays refine the similarity-aligned SfM trajectory (App. B: alignment only)
triangulate:
  method: consensus        # the largest set of cameras that agree (App. C: pairwise reliability)
  tau_m: 0.15
  accept_m: 0.1
  conf_min: 0.3
  min_views: 3             # 2 views cannot outvote a wrong detection (App. C: a reliable pair suffices)
  rolling_shutter: false
