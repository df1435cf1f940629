"""Depth generator of GANVO: encoder E (image -> spatial code z), generator G (z -> tanh maps), DepthNet = E + G.

The layers follow the DCGAN rules the paper adopts (section IV-E):

- no fully connected hidden layers: every layer is a convolution, so the networks work at any image size;
- E downsamples with strided convolutions (no pooling); G upsamples with fractional-strided (transposed)
  convolutions (no unpooling or interpolation);
- batch norm after every convolution except the output ones;
- ReLU in G, a tanh output; LeakyReLU (slope 0.2) in E by default, as in DCGAN's image-reading network.

``z`` is E's deepest feature map, a *spatial* code ``(B, C, H/128, W/128)`` rather than a vector: a vector would
need a fully connected layer (forbidden above, and tied to one image size) and would throw away where things
are in the image, which is exactly what a depth map needs.

Two switches go beyond the paper, both on by default because unsupervised depth at our training budget only
learns with them: ``skips`` (U-Net connections from E's stage at each resolution into G) and ``num_scales``
(depth outputs at 1/1, 1/2, 1/4, 1/8 resolution for a multi-scale photometric loss).

From tanh to depth: ``t in [-1, 1] -> disparity = 1/max_depth + (1/min_depth - 1/max_depth) * (t + 1) / 2
-> depth = 1 / disparity``, clamped to ``[min_depth, max_depth]`` against float round-off.
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig
from .checks import check_bchw


def conv_bn_act(c_in: int, c_out: int, kernel: int, stride: int, act: nn.Module) -> nn.Sequential:
    """Conv (no bias: BN's shift replaces it) -> BatchNorm -> activation; 'same' padding, so
    ``H_out = ceil(H_in / stride)`` for odd kernels."""
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, kernel, stride=stride, padding=kernel // 2, bias=False),
        nn.BatchNorm2d(c_out),
        act,
    )


def upconv_bn_relu(c_in: int, c_out: int, mode: str = "transposed") -> nn.Sequential:
    """x2 upsampling ``(B, c_in, h, w) -> (B, c_out, 2h, 2w)`` -> BatchNorm -> ReLU.

    ``mode="transposed"``: a fractional-strided 4x4 convolution (stride 2), the paper's. Every output pixel
    gets 2x2 taps, but the taps come from different kernel weights on even and odd pixels, so the output
    can still carry a 2-pixel periodic texture (the checkerboard), and stacked stages repeat it at every
    scale. ``"nearest"`` / ``"bilinear"``: resize x2, then a 3x3 convolution: one kernel for every output
    pixel, so no such texture can come from the layer itself."""
    if mode == "transposed":
        up = [nn.ConvTranspose2d(c_in, c_out, 4, stride=2, padding=1, bias=False)]
    elif mode in ("nearest", "bilinear"):
        resize = (nn.Upsample(scale_factor=2, mode="nearest") if mode == "nearest"
                  else nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False))
        up = [resize, nn.Conv2d(c_in, c_out, 3, padding=1, bias=False)]
    else:
        raise ValueError(f"mode must be 'transposed', 'nearest' or 'bilinear', got {mode!r}")
    return nn.Sequential(*up, nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


def tanh_to_disparity(t: torch.Tensor, min_depth: float, max_depth: float) -> torch.Tensor:
    """Affine map of G's tanh output ``t in [-1, 1]`` to disparity in ``[1/max_depth, 1/min_depth]``."""
    min_disp, max_disp = 1.0 / max_depth, 1.0 / min_depth
    return min_disp + (max_disp - min_disp) * (t + 1.0) * 0.5


def disparity_to_depth(disp: torch.Tensor, min_depth: float, max_depth: float) -> torch.Tensor:
    """``1 / disp``, clamped to ``[min_depth, max_depth]`` (the bounds are exact only up to round-off)."""
    return (1.0 / disp).clamp(min_depth, max_depth)


class Encoder(nn.Module):
    """E: image ``(B, 3, H, W)`` in [0, 1] -> list of feature maps, one per stage.

    Stage i (i = 1..n) is a strided convolution (stride 2, kernel ``cfg.enc_kernels[i-1]``) followed, if
    ``cfg.enc_convs[i-1] == 2``, by a stride-1 3x3 one; every convolution has BN and the E activation.
    Output ``i`` has shape ``(B, enc_channels[i-1], ceil(H / 2^i), ceil(W / 2^i))``; the last one is z.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()

        def act() -> nn.Module:
            if cfg.enc_activation == "relu":
                return nn.ReLU(inplace=True)
            return nn.LeakyReLU(cfg.leaky_slope, inplace=True)

        self.stages = nn.ModuleList()
        c_in = 3
        for c_out, k, n_conv in zip(cfg.enc_channels, cfg.enc_kernels, cfg.enc_convs):
            layers = [conv_bn_act(c_in, c_out, k, 2, act())]
            if n_conv == 2:
                layers.append(conv_bn_act(c_out, c_out, 3, 1, act()))
            self.stages.append(nn.Sequential(*layers))
            c_in = c_out
        self.out_channels = tuple(cfg.enc_channels)

    def forward(self, img: torch.Tensor) -> list[torch.Tensor]:
        """``img (B, 3, H, W)`` in [0, 1] -> ``[f_1 (B, C_1, H/2, W/2), ..., f_n = z (B, C_n, H/2^n, W/2^n)]``."""
        x = img * 2.0 - 1.0  # [0, 1] -> [-1, 1], the range DCGAN networks see (matches tanh)
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        return feats


class Generator(nn.Module):
    """G: E's features -> tanh maps ``t`` at ``num_scales`` resolutions (finest first).

    Stage j (coarse to fine) doubles the resolution with a fractional-strided convolution, crops to the
    size of the matching E stage (or of the image for the last stage; odd sizes make ``2 * ceil(h/2)``
    one pixel too big) and, when ``skips`` is on, concatenates E's feature at that resolution and fuses
    both with a stride-1 3x3 convolution (the full-resolution stage has no E feature to fuse, so it is the
    transposed convolution alone; with ``skips=False`` G is a pure DCGAN stack of fractional-strided
    convolutions). BN and ReLU follow every convolution except the output ones, which map to one channel
    (kernel ``cfg.out_kernel``) and are followed by tanh.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        n = len(cfg.enc_channels)
        self.skips = cfg.skips
        self.num_scales = cfg.num_scales
        self.ups = nn.ModuleList()
        self.merges = nn.ModuleDict()  # key = str(scale s): only where a skip joins
        self.heads = nn.ModuleDict()  # key = str(scale s), output at 1/2^s resolution
        c_in = cfg.enc_channels[-1]
        for j, c_out in enumerate(cfg.dec_channels):
            scale = n - 1 - j  # this stage's output is at 1/2^scale of the input
            self.ups.append(upconv_bn_relu(c_in, c_out, cfg.gen_upsample))
            if cfg.skips and scale > 0:
                c_skip = cfg.enc_channels[scale - 1]
                self.merges[str(scale)] = conv_bn_act(c_out + c_skip, c_out, 3, 1, nn.ReLU(inplace=True))
            if scale < cfg.num_scales:
                k = cfg.out_kernel
                head = nn.Sequential(nn.Conv2d(c_out, 1, k, padding=k // 2), nn.Tanh())
                with torch.no_grad():  # small weights, zero bias: t ~ 0, mid-range disparity, tanh not saturated
                    head[0].weight.mul_(cfg.out_init_scale)
                    head[0].bias.zero_()
                self.heads[str(scale)] = head
            c_in = c_out

    def forward(self, feats: list[torch.Tensor], image_size: tuple[int, int]) -> list[torch.Tensor]:
        """``feats`` from :class:`Encoder` (z = ``feats[-1]``), ``image_size = (H, W)`` ->
        ``[t_0 (B, 1, H, W), t_1 (B, 1, H/2, W/2), ...]`` in [-1, 1], ``num_scales`` of them.

        With ``skips=False`` only z is read; the other features give the sizes to crop to."""
        n = len(self.ups)
        if len(feats) != n:
            raise ValueError(f"feats must hold {n} feature maps (one per E stage), got {len(feats)}")
        x = feats[-1]
        outputs = {}
        for j, up in enumerate(self.ups):
            scale = n - 1 - j
            h, w = feats[scale - 1].shape[-2:] if scale > 0 else tuple(image_size)
            x = up(x)[..., :h, :w]  # (B, C_j, h, w)
            if str(scale) in self.merges:  # skip from E at this resolution, fused by a 3x3 convolution
                x = self.merges[str(scale)](torch.cat([x, feats[scale - 1]], dim=1))
            if str(scale) in self.heads:
                outputs[scale] = self.heads[str(scale)](x)
        return [outputs[s] for s in range(self.num_scales)]


class DepthNet(nn.Module):
    """E + G: ``img (B, 3, H, W)`` in [0, 1] -> list of depth maps in metres, finest first.

    ``depth[s]`` has shape ``(B, 1, ceil(H / 2^s), ceil(W / 2^s))`` for s = 0..num_scales-1 (exactly
    ``H / 2^s`` when H and W are multiples of 2^s) and lies in ``[min_depth, max_depth]``.

    >>> net = DepthNet(ModelConfig.preset("mini")).eval()
    >>> [tuple(d.shape) for d in net(torch.rand(1, 3, 64, 208))]
    [(1, 1, 64, 208), (1, 1, 32, 104), (1, 1, 16, 52), (1, 1, 8, 26)]
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(cfg)
        self.generator = Generator(cfg)
        self.min_depth = float(cfg.min_depth)
        self.max_depth = float(cfg.max_depth)
        self.num_scales = cfg.num_scales
        self.channels_last = bool(cfg.channels_last)
        if self.channels_last:
            self.to(memory_format=torch.channels_last)

    def forward(self, img: torch.Tensor, return_disp: bool = False):
        """Depth pyramid ``list[(B, 1, H/2^s, W/2^s)]``; with ``return_disp=True`` also the disparities
        (same shapes, in ``[1/max_depth, 1/min_depth]``) as a second list, e.g. for a smoothness loss."""
        check_bchw(img, "img", channels=3)
        if self.channels_last:
            img = img.contiguous(memory_format=torch.channels_last)
        feats = self.encoder(img)
        ts = self.generator(feats, img.shape[-2:])
        # the map to metres runs in float32 even under autocast: in bfloat16, t has a resolution of 2^-8
        # near -1, which would leave no representable depths between ~50 m and max_depth
        disps = [tanh_to_disparity(t.float(), self.min_depth, self.max_depth) for t in ts]
        depths = [disparity_to_depth(d, self.min_depth, self.max_depth) for d in disps]
        return (depths, disps) if return_disp else depths
