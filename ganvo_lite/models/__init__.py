"""GANVO's networks: the depth GAN (encoder E, generator G, discriminator D) and the LSTM pose regressor.

- :class:`DepthNet` = :class:`Encoder` E + :class:`Generator` G: image -> depth pyramid (metres), DCGAN rules
  (strided convs in E, fractional-strided convs in G, BN everywhere but the outputs, ReLU + tanh in G).
- :class:`Discriminator` D: image -> patch logits ``(B, 1, H/16, W/16)``; strided convs, BN, LeakyReLU.
- :class:`PoseRegressor`: snippet ``(B, N, 3, H, W)`` -> ``(B, N-1, 6)`` T_tgt_to_src; a CNN over
  (target, source) pairs with a global average, then two stacked LSTMs over the sources in temporal order
  (``pose_temporal="none"``: the LSTM-free ablation, SfMLearner's pose CNN).

Deviations from the paper (all settings of :class:`ModelConfig`, see its comments): U-Net skips E -> G and
four output scales (``skips``, ``num_scales``; needed for unsupervised depth to learn at our budget),
LeakyReLU in E (``enc_activation``), 1x1 output convolutions (``out_kernel``), a crop after each transposed
convolution for sizes that are not multiples of 2^7, widths chosen for a CPU inference budget, the
pose CNN reading (target, source) pairs with a global average pooling (a regressor, not part of the GAN)
and the LSTMs reading the sequence of pair features, and separate output scales for the pose's translation
and rotation (``pose_scale``, ``pose_rot_scale``; why: :mod:`ganvo_lite.models.pose`).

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
