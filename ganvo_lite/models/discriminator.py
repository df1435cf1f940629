"""View discriminator D of GANVO: image -> patch logits (paper section IV-D/IV-E).

D follows DCGAN's discriminator: stride-2 4x4 convolutions instead of pooling, batch norm after every
convolution but the output one, LeakyReLU (slope 0.2) everywhere. It is shown the real target image or the
target reconstructed from a source view by warping with G's depth and the pose net's motion.

Output: a *patch* of logits ``(B, 1, H/16, W/16)`` (four stages) rather than one number. A global output would
need a fully connected layer or a global pooling, both against the rules above and tied to one image size;
each patch logit judges one receptive field (78x78 pixels for four stages), and warping errors from a wrong depth
are local (stretched edges, duplicated or missing texture), so local judgements are what carry the signal. The
loss averages the patch terms. Logits, not probabilities: the loss uses ``binary_cross_entropy_with_logits``,
which is stable where ``log(sigmoid(x))`` underflows.

Two variants of the architecture (both measured no better than the paper's D; chosen by the GAN settings of :class:`ganvo_lite.config.LossConfig`
through :func:`build_discriminator`, which ``build_models(cfg)``, the trainer and ``load_models`` use, so a
run and its checkpoint always hold the D its config names):

* ``in_channels=6``: a D *conditioned on the source* (pix2pix): it reads the source frame stacked with the
  candidate target, so "the unwarped source" is no longer a real-looking answer (a real pair always shows
  motion between its two images).
* ``spectral_norm=True``: every convolution's weight is divided by its largest singular value (Miyato et
  al. 2018), which bounds how sharply D can change and so how large its gradients on the generator get.
  The parametrisation renames the weights in the state dict (``parametrizations.weight.original``).
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig
from .checks import check_bchw

__all__ = ["Discriminator", "build_discriminator"]


class Discriminator(nn.Module):
    """D: ``img (B, in_channels, H, W)`` in [0, 1] -> logits ``(B, 1, floor(H / 2^k), floor(W / 2^k))``,
    k = len(disc_channels).

    >>> d = Discriminator(ModelConfig.preset("mini")).eval()
    >>> tuple(d(torch.rand(2, 3, 128, 416)).shape)
    (2, 1, 8, 26)
    """

    def __init__(self, cfg: ModelConfig, in_channels: int = 3, spectral_norm: bool = False):
        super().__init__()
        self.in_channels = int(in_channels)
        self.spectral_norm = bool(spectral_norm)  # read by the trainer's check that D matches loss.disc_spectral_norm
        wrap = nn.utils.parametrizations.spectral_norm if spectral_norm else (lambda m: m)
        layers = []
        c_in = self.in_channels
        for c_out in cfg.disc_channels:
            layers += [
                wrap(nn.Conv2d(c_in, c_out, 4, stride=2, padding=1, bias=False)),  # H -> floor(H / 2)
                nn.BatchNorm2d(c_out),
                nn.LeakyReLU(cfg.leaky_slope, inplace=True),
            ]
            c_in = c_out
        self.features = nn.Sequential(*layers)
        # output layer: one logit per position, no BN, no activation
        self.out = wrap(nn.Conv2d(c_in, 1, 3, padding=1))
        self.channels_last = bool(cfg.channels_last)
        if self.channels_last:
            self.to(memory_format=torch.channels_last)

    def forward(self, img: torch.Tensor, return_features: bool = False):
        """Patch logits; with ``return_features=True`` also the output of every stage (after its LeakyReLU),
        a list of ``(B, disc_channels[i], H / 2^(i+1), W / 2^(i+1))``, for feature matching."""
        check_bchw(img, "img", channels=self.in_channels)
        if self.channels_last:
            img = img.contiguous(memory_format=torch.channels_last)
        x = img * 2.0 - 1.0
        if not return_features:
            return self.out(self.features(x))
        feats = []
        for i, layer in enumerate(self.features):
            x = layer(x)
            if i % 3 == 2:  # after each stage's activation
                feats.append(x)
        return self.out(x), feats


def build_discriminator(model_cfg: ModelConfig, loss_cfg=None) -> Discriminator:
    """D for a run: widths from ``model_cfg``, the variant from ``loss_cfg`` (a LossConfig; duck-typed so this
    module needs no import of the run config): ``disc_condition == "source"`` -> 6 input channels,
    ``disc_spectral_norm`` -> spectral normalisation; ``None`` -> the paper's D (3 channels, no SN)."""
    condition = getattr(loss_cfg, "disc_condition", "none")
    if condition not in ("none", "source"):
        raise ValueError(f"loss.disc_condition must be 'none' or 'source', got {condition!r}")
    return Discriminator(model_cfg, in_channels=6 if condition == "source" else 3,
                         spectral_norm=bool(getattr(loss_cfg, "disc_spectral_norm", False)))
