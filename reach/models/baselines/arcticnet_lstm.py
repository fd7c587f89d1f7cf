"""ArcticNet-LSTM baseline (Fan et al. 2023, without the object decoder): ArcticNet-SF's per-frame
features of a window of frames through an LSTM (single view, temporal).

The SF backbone (:mod:`arcticnet_sf`) encodes each frame's crops; per hand, a one-layer LSTM
(causal: frame t sees frames ≤ t of the window it is given — during training 4-frame windows,
at evaluation the whole take) turns the feature sequence into temporal features, and the same
iterative regressors as SF read them.
"""

from __future__ import annotations

import torch
from torch import nn

from reach.models.baselines.arcticnet_sf import ArcticConfig, ArcticNetSF, IterativeRegressor
from reach.models.baselines.common import n_params


class ArcticNetLSTM(ArcticNetSF):
    def __init__(self, cfg: ArcticConfig):
        super().__init__(cfg)
        self.lstm = nn.LSTM(cfg.widths[-1], cfg.lstm_hidden, batch_first=True)
        self.regressors = nn.ModuleList(
            IterativeRegressor(cfg.lstm_hidden, cfg.hidden, n_params(cfg.num_betas), cfg.iterations) for _ in range(2)
        )

    def estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        f = self.features(batch)  # (B, T, 2, C)
        B, T = f.shape[:2]
        seq = f.permute(0, 2, 1, 3).reshape(B * 2, T, -1)
        h, _ = self.lstm(seq)
        return self.regress(h.reshape(B, 2, T, -1).permute(0, 2, 1, 3))
