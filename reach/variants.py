"""The experiments of the paper by name — the one registry that the params' validation, the
models, the report and ``dvc.yaml`` follow (``tests/test_architecture.py`` checks dvc.yaml).

Each name is the name of its result: ``reports/metrics/<name>.json``, ``pipeline/eval/<name>/``."""

from __future__ import annotations

#: REACH-Net after both training stages, and after stage 1 only
REACH_NET = "reach_net"
REACH_NET_S1 = "reach_net_s1"
#: the trivial predictor: the training labels' mean pose at the annotated hand keypoints
MEAN_POSE = "mean_pose"
#: REACH-Net trained on one room and tested on the other
CROSS_ROOM = "cross_room"

#: the paper's baselines (dvc stages ``baselines@<name>``, :mod:`reach.models.baselines`) → label
BASELINES: dict[str, str] = {
    "hamer": "HaMeR",
    "wilor": "WiLoR",
    "arcticnet_sf": "ArcticNet-SF",
    "arcticnet_lstm": "ArcticNet-LSTM",
    "body2hands": "Body2Hands",
}
#: the paper's four ablations (dvc stages ``ablations@<name>``; their switches are the params'
#: ``ablations.<name>``) → label
ABLATIONS: dict[str, str] = {
    "no_multiview": "w/o multiview",
    "no_body": "w/o body pose",
    "no_autoregressive": "w/o autoregressive",
    "no_ray_embedding": "w/o ray embedding after frame 1",
}
