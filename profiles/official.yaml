# The paper's perception with official weights you supply (README "Official weights you
# supply"): ViTPose on the room views' person boxes (transformers; the `transformers` extra),
# MediaPipe Hands on perspective virtual views of the chest fisheyes (the `mediapipe` extra) and
# HaMeR on their hand crops (its own 8/3 × box crops; annotate.box_scale is the shipped
# regressor's), a ResNet's layer 3 as the body features and SAM 2 as the segmentation
# (transformers; 17 s a person crop at 1024² on 2 CPU cores, bench/results/backend_timing_sam2.md:
# a GPU's work). The person detector stays the shipped pretrained weights. Check with
# `reach backends --params <applied params>`; apply as an experiment:
#   dvc exp run $(reach params set-args profiles/official.yaml)
# Swap `body: onnx` to run an ONNX top-down model (weights/body.onnx; the `onnx` extra) instead.
perception:
  weights: models/perception
  body: vitpose
  body_features: resnet
  segmentation: sam2
  hand_detector: mediapipe
  hand_regressor: hamer
  external: weights
