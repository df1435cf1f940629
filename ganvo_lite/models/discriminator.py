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
"""
from __future__ import annotations

import torch
from torch import nn

from .config import ModelConfig
from .depth import _check_image


class Discriminator(nn.Module):
    """D: ``img (B, 3, H, W)`` in [0, 1] -> logits ``(B, 1, floor(H / 2^k), floor(W / 2^k))``, k = len(disc_channels).

    >>> d = Discriminator(ModelConfig.preset("mini")).eval()
    >>> tuple(d(torch.rand(2, 3, 128, 416)).shape)
    (2, 1, 8, 26)
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        layers = []
        c_in = 3
        for c_out in cfg.disc_channels:
            layers += [
                nn.Conv2d(c_in, c_out, 4, stride=2, padding=1, bias=False),  # H -> floor(H / 2)
                nn.BatchNorm2d(c_out),
                nn.LeakyReLU(cfg.leaky_slope, inplace=True),
            ]
            c_in = c_out
        self.features = nn.Sequential(*layers)
        # output layer: one logit per position, no BN, no activation
        self.out = nn.Conv2d(c_in, 1, 3, padding=1)
        self.channels_last = bool(cfg.channels_last)
        if self.channels_last:
            self.to(memory_format=torch.channels_last)

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        _check_image(img)
        if self.channels_last:
            img = img.contiguous(memory_format=torch.channels_last)
        return self.out(self.features(img * 2.0 - 1.0))
