# The paper's perception with official weights you supply (README "Official weights you
# supply"): ViTPose on the room views' person boxes (transformers; the `transformers` extra),
# MediaPipe Hands on perspective virtual views of the chest fisheyes (the `mediapipe` extra) and
# HaMeR on their hand crops (its own 8/3 × box crops; annotate.box_scale is the shipped
# regressor's), and a ResNet's layer 3 as the body features (transformers). The person detector
# and the segmentation stay the shipped pretrained weights. Check with
# `reach backends --params <applied params>`; apply as an experiment:
#   dvc exp run $(reach params set-args profiles/official.yaml)
# Swap `body: onnx` to run an ONNX top-down model (weights/body.onnx; the `onnx` extra) instead.
perception:
  weights: models/perception
  body: vitpose
  body_features: resnet
  segmentation: body
  hand_detector: mediapipe
  hand_regressor: hamer
  external: weights
