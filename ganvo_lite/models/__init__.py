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
>>> from ganvo_lite.config import Config
>>> cfg = Config.preset("mini")
>>> cfg.loss.disc_condition = "source"          # the D variant comes from the run's loss settings
>>> build_models(cfg)["disc"].in_channels
6
"""
from __future__ import annotations

from ..config import PRESETS, Config, LossConfig, ModelConfig
from .depth import DepthNet, Encoder, Generator, disparity_to_depth, tanh_to_disparity
from .discriminator import Discriminator, build_discriminator
from .pose import PoseRegressor

__all__ = ["PRESETS", "ModelConfig", "DepthNet", "Encoder", "Generator", "Discriminator", "PoseRegressor",
           "build_models", "build_discriminator", "count_parameters", "tanh_to_disparity", "disparity_to_depth"]


def build_models(cfg: Config | ModelConfig | str, loss: LossConfig | None = None) -> dict:
    """``dict(depth=DepthNet, disc=Discriminator, pose=PoseRegressor)`` (``torch.nn.Module`` each).

    Args:
        cfg: a run :class:`ganvo_lite.config.Config` (widths from ``cfg.model``, D's variant from
            ``cfg.loss``), a :class:`ModelConfig`, or a preset name (``"mini"``, ``"kitti"``: that
            preset's ModelConfig).
        loss: D's variant (a :class:`ganvo_lite.config.LossConfig`) when ``cfg`` is a ModelConfig or a name;
            with a Config it replaces ``cfg.loss``. ``None`` with a ModelConfig or a name: the paper's D
            (3 input channels, no spectral normalisation).

    The variant (``loss.disc_condition``, ``loss.disc_spectral_norm``) is applied by
    :func:`ganvo_lite.models.discriminator.build_discriminator`. The networks are built in the order
    depth, D, pose, so for the paper's D the initial weights are those of every earlier version.
    """
    if isinstance(cfg, Config):
        cfg, loss = cfg.model, cfg.loss if loss is None else loss
    elif isinstance(cfg, str):
        cfg = ModelConfig.preset(cfg)
    if not isinstance(cfg, ModelConfig):
        raise ValueError(f"cfg must be a Config, a ModelConfig or a preset name, got {type(cfg).__name__}")
    return {"depth": DepthNet(cfg), "disc": build_discriminator(cfg, loss), "pose": PoseRegressor(cfg)}


def count_parameters(module) -> int:
    """Number of trainable parameters of a ``torch.nn.Module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
