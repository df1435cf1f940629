"""Network variants for ablations (not part of GANVO itself).

``CnnPoseRegressor``: the pose regressor with its two LSTMs removed — each (target, source) pair's CNN
feature vector goes straight through a linear layer to the 6 pose numbers, as in SfMLearner's pose CNN.
Comparing it with the LSTM version isolates what the recurrent part (paper section IV-B) adds.
"""
from __future__ import annotations

import torch
from torch import nn

from ..models import ModelConfig, PoseRegressor

__all__ = ["CnnPoseRegressor"]


class CnnPoseRegressor(PoseRegressor):
    """``snippet (B,N,3,H,W)`` -> ``(B,N-1,6)``, every source pair independently (no temporal model)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        del self.lstm1, self.lstm2
        self.out = nn.Linear(cfg.pose_channels[-1], 6)

    def forward(self, snippet: torch.Tensor) -> torch.Tensor:
        if not isinstance(snippet, torch.Tensor) or snippet.dim() != 5 or snippet.shape[2] != 3:
            shape = tuple(snippet.shape) if isinstance(snippet, torch.Tensor) else type(snippet).__name__
            raise ValueError(f"snippet must be a (B, N, 3, H, W) tensor, got {shape}")
        return self.out(self.pair_features(snippet)) * self.pose_scale  # (B, N-1, 6)
