"""GANVO's networks: the depth GAN (encoder E, generator G, discriminator D) and the LSTM pose regressor.

>>> from ganvo_lite.models import ModelConfig, build_models
>>> nets = build_models(ModelConfig.preset("mini"))
>>> sorted(nets)
['depth', 'disc', 'pose']
"""
from __future__ import annotations

from torch import nn

from .config import PRESETS, ModelConfig
from .depth import DepthNet, Encoder, Generator, disparity_to_depth, tanh_to_disparity
from .discriminator import Discriminator
from .pose import PoseRegressor

__all__ = ["PRESETS", "ModelConfig", "DepthNet", "Encoder", "Generator", "Discriminator", "PoseRegressor",
           "build_models", "count_parameters", "tanh_to_disparity", "disparity_to_depth"]


def build_models(cfg: ModelConfig | str) -> dict[str, nn.Module]:
    """``dict(depth=DepthNet, disc=Discriminator, pose=PoseRegressor)`` for a config or a preset name."""
    if isinstance(cfg, str):
        cfg = ModelConfig.preset(cfg)
    if not isinstance(cfg, ModelConfig):
        raise ValueError(f"cfg must be a ModelConfig or a preset name, got {type(cfg).__name__}")
    return {"depth": DepthNet(cfg), "disc": Discriminator(cfg), "pose": PoseRegressor(cfg)}


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters of ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
