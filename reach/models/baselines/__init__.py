"""The paper's baselines, each a small-scale reimplementation of its method's architecture class
(one file each), trained on the same tokens and crops for as many iterations as REACH-Net's
stage 2 and scored by :mod:`reach.evaluation` like every model.

All of them are single-view (``N = 1``) and speak REACH-Net's output contract
(:mod:`reach.models.baselines.common`); single-view models are evaluated on each of the test
views separately and their per-sample errors averaged over the views.

    hamer           ViT on the crop + Transformer decoder head (from the HaMeR stand-in's ViT)
    wilor           HaMeR-like first estimate refined from image-aligned multi-scale features
    arcticnet_sf    CNN + iterative regressor on the crop (single frame)
    arcticnet_lstm  the SF features of the window's frames through an LSTM
    body2hands      arm keypoints over time (+ the crop feature when the hand is detected)
"""

from reach.models.baselines.arcticnet_lstm import ArcticNetLSTM
from reach.models.baselines.arcticnet_sf import ArcticConfig, ArcticNetSF
from reach.models.baselines.body2hands import Body2Hands, Body2HandsConfig
from reach.models.baselines.hamer import Hamer, HamerConfig
from reach.models.baselines.wilor import Wilor

#: name → (config class, model class)
BASELINES = {
    "hamer": (HamerConfig, Hamer),
    "wilor": (HamerConfig, Wilor),
    "arcticnet_sf": (ArcticConfig, ArcticNetSF),
    "arcticnet_lstm": (ArcticConfig, ArcticNetLSTM),
    "body2hands": (Body2HandsConfig, Body2Hands),
}

__all__ = ["BASELINES"]
