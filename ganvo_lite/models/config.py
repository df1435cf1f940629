"""Architecture settings of the three networks (E + G = DepthNet, D, the LSTM pose regressor).

Every default has a comment saying what it controls and why it has that value. Two presets:

- ``"kitti"``: paper size. E's widths are DispNet's down to 1/16 (32-64-128-256), then 256 for the three
  deepest stages (DispNet: 512; see ``enc_channels``), so the depth network is comparable to the
  SfMLearner / GANVO generation of models; it is laid out to run in well under 27 ms per 128x416 image on
  2 CPU cores (see ``ganvo_lite/benchmarks/models.py``).
- ``"mini"``: E 16-16-32-64-128-128-128 (half the width or less, two convolutions per stage from the third),
  D and the pose CNN at half width, for training at 64x208 (or 128x416) on 2 CPU cores in minutes.

``ModelConfig.to_dict()`` / ``ModelConfig.from_dict()`` round-trip through plain Python types, which is what
checkpoints store (``torch.load(weights_only=True)`` accepts them).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

PRESETS = ("mini", "kitti")


@dataclass
class ModelConfig:
    # ---- depth: encoder E ---------------------------------------------------------------------------
    # Output channels of E's stages. Stage i (i = 1..7) halves the resolution with a stride-2 convolution
    # (DCGAN: strided convolutions instead of pooling), so the deepest map z is 1/128 of the input.
    # DispNet's widths (32-64-128-256) down to 1/16; the three deepest stages keep 256 instead of
    # DispNet's 512: their maps are 4x13 pixels and smaller at 128x416, so a 512-channel layer is almost all
    # weights (2.4 M each) and on CPU costs as much as a full-resolution layer while adding little.
    enc_channels: tuple = (32, 64, 128, 256, 256, 256, 256)
    # Kernel size of each stage's strided convolution. The stem (first conv) reads the full-resolution
    # image, so a 5x5 there adds context for little cost (3 input channels); 3x3 elsewhere (DispNet: 7, 5, 3).
    enc_kernels: tuple = (5, 3, 3, 3, 3, 3, 3)
    # Convolutions per stage: 1 = only the strided one (DCGAN's discriminator layout), 2 = strided + one
    # stride-1 3x3 (DispNet has 2 everywhere). The kitti preset uses 1 everywhere to meet the CPU
    # inference target (27 ms at 128x416 on 2 cores); seven strided 3x3/5x5 layers already give a
    # receptive field of 257 pixels, more than the 128-pixel image height.
    enc_convs: tuple = (1, 1, 1, 1, 1, 1, 1)
    # Activation in E: "leaky_relu" (DCGAN uses LeakyReLU in its image -> code network, D; E plays the same
    # role, and a leak keeps gradients flowing for every pixel) or "relu".
    enc_activation: str = "leaky_relu"
    # Negative slope of every LeakyReLU (E and D): 0.2 as in DCGAN.
    leaky_slope: float = 0.2

    # ---- depth: generator G -------------------------------------------------------------------------
    # Output channels of G's stages from coarse to fine; stage j doubles the resolution with a
    # fractional-strided (transposed) 4x4 convolution, so there are as many stages as E has. The last
    # (full-resolution) stage is kept narrow: it runs on H*W pixels and dominates G's cost.
    dec_channels: tuple = (128, 128, 64, 32, 16, 16, 8)
    # How each G stage doubles the resolution: "transposed" = a fractional-strided 4x4 convolution (the
    # paper, DCGAN); "nearest" / "bilinear" = resize x2, then a 3x3 convolution (resize-convolution:
    # every output pixel gets the same taps, so no checkerboard texture from uneven kernel overlap).
    gen_upsample: str = "transposed"
    # U-Net skip connections from E's stage at the same resolution into G (deviation from the paper,
    # which feeds G only z: without them, unsupervised depth at this training budget stays blurry/flat).
    skips: bool = True
    # Number of depth outputs: 1/1, 1/2, ... 1/2^(num_scales-1) of the input (multi-scale supervision,
    # deviation from the paper; coarse outputs give the photometric loss a wider basin early in training).
    num_scales: int = 4
    # Kernel size of the output convolutions (one per scale, to one channel, then tanh). 1x1: the 3x3
    # convolution before it already mixes neighbours, and a 3x3 conv to a single channel at full
    # resolution costs about as much on CPU as a whole 16-channel layer.
    out_kernel: int = 1
    # Depth range in metres: tanh output t in [-1, 1] -> disparity in [1/max_depth, 1/min_depth] -> depth.
    min_depth: float = 0.1
    max_depth: float = 100.0
    # Scale of the output convolutions' initial weights relative to PyTorch's default init: small weights
    # and zero bias give t ~ 0, i.e. a mid-range disparity, far from tanh's saturated ends.
    out_init_scale: float = 0.1

    # ---- discriminator D ----------------------------------------------------------------------------
    # Output channels of D's stride-2 4x4 convolutions (DCGAN's 64-128-256-512); a final 3x3 convolution
    # maps to one logit per patch, so D returns (B, 1, H/16, W/16) for four stages.
    disc_channels: tuple = (64, 128, 256, 512)

    # ---- pose regressor -----------------------------------------------------------------------------
    # Output channels of the pose CNN's stride-2 convolutions (SfMLearner's pose net widths, one stage
    # narrower at 1/32 for speed); it reads a (target, source) pair stacked as 6 channels and ends in a
    # global average over space.
    pose_channels: tuple = (16, 32, 64, 128, 128, 256, 256)
    # Kernel sizes of the pose CNN's convolutions: 3x3 throughout (SfMLearner: 7, 5, then 3); the larger
    # stem kernels cost 20% of the pose net's time for no clear gain in the receptive field (255 px here).
    pose_kernels: tuple = (3, 3, 3, 3, 3, 3, 3)
    # Batch norm in the pose CNN (the paper uses BN in all layers but the outputs). With batch 4 and N = 3
    # the statistics come from 8 pairs x H x W positions per channel, which is enough; turn it off if
    # train/eval differences show up in pose.
    pose_batch_norm: bool = True
    # Hidden size of each of the two stacked LSTMs.
    lstm_hidden: int = 256
    # Temporal model over the N-1 pair features: "lstm" (the paper: two stacked LSTMs) or "none" (an
    # ablation, not GANVO: each pair's CNN feature goes straight to the linear output, SfMLearner's pose CNN).
    pose_temporal: str = "lstm"
    # What the pose CNN reads (issue 11 ablation): "pairs" = each (target, source) pair stacked as 6 channels,
    # one CNN pass per source, the N-1 pair features are the LSTMs' sequence (works for any N); "stacked" =
    # the whole snippet of pose_frames frames stacked as 3*pose_frames channels, one CNN pass per snippet
    # (SfMLearner's pose net input, one reading of the paper's "features from the input frame sequences"),
    # its feature fed to the LSTMs at each of the N-1 steps. "stacked" needs the LSTMs (their state tells the
    # steps apart) and reads only snippets of exactly pose_frames frames. Measured in the mini preset (seeds
    # 0-3, README "Pose"): ATE 0.0343 +- 0.0032 (pairs: 0.0340), yaw correlation 0.87 (0.92): not better.
    pose_input: str = "pairs"
    # How the pose CNN's last map becomes the LSTMs' input (issue 11 ablation): "mean" = a global average over
    # space (any image size, C features); "grid" = an adaptive average onto a pose_grid (h, w) grid, flattened
    # (C*h*w features), so the LSTMs see *where* the image moved (a turn and a sideways step move the left and
    # right halves alike and differently); at 64x208 the last map is 1x2, exactly the default grid. Measured
    # in the mini preset (seeds 0-3): ATE 0.0355 +- 0.0034 (mean: 0.0340), yaw correlation 0.94: not better.
    pose_pool: str = "mean"
    pose_grid: tuple = (1, 2)
    # Frames per snippet of a "stacked" pose net (the CNN's input is 3 * pose_frames channels); unused by "pairs".
    pose_frames: int = 3
    # The 3 translation outputs per source are multiplied by this, so training starts near identity motion
    # (translation ~1 cm-equivalent at init) instead of random large motions (SfMLearner: 0.01).
    pose_scale: float = 0.01
    # The same for the 3 rotation outputs (radians). 0.01 = SfMLearner's single scale. A separate value
    # is a deviation from the paper: see the pose module's docstring (issue 11) for why rotation must be
    # the cheaper explanation of sideways image motion than translation.
    pose_rot_scale: float = 0.01
    # The sideways translation output tx alone (None: pose_scale, as the other two). A deviation from the
    # paper (issue 11; the mini preset uses 0.0005): with one translation scale the net put part of each
    # turn into tx (its step direction turned 2.4x its own yaw, the truth's 0.4-0.6x); a smaller tx scale
    # makes that explanation dearer. Measured (scripts/ablation.py variants hflip_side_2e-3 / _5e-4,
    # seeds 0-3, before it entered the preset): 0.002 mixed (ATE 0.0374 +- 0.0053, yaw correlation 0.89);
    # 0.0005 ATE 0.0340 +- 0.0032 against 0.0390 +- 0.0019 with None, yaw correlation 0.92 (0.94); six
    # seeds with it in the preset: 0.0349 +- 0.0028, all below the straight prior. Its cost: on the real
    # KITTI 07 frames the synthetic-trained net's yaw correlation got worse (0.08-0.97, median 0.46 over 5
    # seeds, against 0.62-0.97 over 4 without; README "Pose").
    pose_side_scale: float | None = None

    # ---- all networks --------------------------------------------------------------------------------
    # Run the convolutions in channels-last (NHWC) memory layout: on CPU oneDNN is about 2x faster for
    # the narrow, high-resolution layers that dominate these networks; results are the same up to
    # float round-off. Only the layout of the inputs and weights changes, not the API.
    channels_last: bool = True

    # ---- presets and (de)serialisation ---------------------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> "ModelConfig":
        """The named preset: ``"kitti"`` (paper size) or ``"mini"`` (2-core CPU training)."""
        if name == "kitti":
            return cls()
        if name == "mini":
            return cls(
                enc_channels=(16, 16, 32, 64, 128, 128, 128),
                enc_convs=(1, 1, 2, 2, 2, 2, 2),  # narrow layers are cheap: spend them on depth
                dec_channels=(128, 128, 64, 32, 16, 16, 8),
                disc_channels=(16, 32, 64, 128),
                pose_channels=(8, 16, 32, 64, 128, 128, 128),
                lstm_hidden=128,
                # rotation outputs 10x the translation's (issue 11): measured on the miniature data, 1000
                # steps, seed 0, held-out 09/10 (mini-4): per-frame yaw correlation 0.92 / 0.93 and
                # yaw-spread ratio 0.67 / 0.68, against 0.84 / 0.91 and 0.28 / 0.32 for one scale 0.01
                # (the committed model) and 0.66 / 0.82 and 0.04 / 0.05 for one scale 0.1; 0.3 was worse
                # (0.63 / 0.84, ratio 0.51), and so was 0.1 / 1.0 (0.82 / 0.89, ratio 0.55)
                pose_rot_scale=0.1,
                # the sideways translation 20x smaller again (issue 11; measured in pose_side_scale's
                # comment): every one of 4 seeds' 5-frame ATE below the straight prior, mean 13 % lower
                pose_side_scale=5e-4,
            )
        raise ValueError(f"preset must be one of {PRESETS}, got {name!r}")

    def __post_init__(self):
        # tuples survive JSON/YAML as lists: normalise so equality and hashing work after from_dict()
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list):
                setattr(self, f.name, tuple(value))
        n = len(self.enc_channels)
        if not (len(self.enc_kernels) == len(self.enc_convs) == len(self.dec_channels) == n):
            raise ValueError(
                f"enc_channels, enc_kernels, enc_convs and dec_channels must have the same length, got "
                f"{len(self.enc_channels)}, {len(self.enc_kernels)}, {len(self.enc_convs)}, {len(self.dec_channels)}")
        if any(c not in (1, 2) for c in self.enc_convs):
            raise ValueError(f"enc_convs entries must be 1 or 2, got {self.enc_convs}")
        if not 1 <= self.num_scales <= n:
            raise ValueError(f"num_scales must be in [1, {n}], got {self.num_scales}")
        if not 0 < self.min_depth < self.max_depth:
            raise ValueError(f"need 0 < min_depth < max_depth, got {self.min_depth}, {self.max_depth}")
        if self.enc_activation not in ("leaky_relu", "relu"):
            raise ValueError(f"enc_activation must be 'leaky_relu' or 'relu', got {self.enc_activation!r}")
        if self.gen_upsample not in ("transposed", "nearest", "bilinear"):
            raise ValueError(f"gen_upsample must be 'transposed', 'nearest' or 'bilinear', got {self.gen_upsample!r}")
        if self.pose_temporal not in ("lstm", "none"):
            raise ValueError(f"pose_temporal must be 'lstm' or 'none', got {self.pose_temporal!r}")
        if self.pose_input not in ("pairs", "stacked"):
            raise ValueError(f"pose_input must be 'pairs' or 'stacked', got {self.pose_input!r}")
        if self.pose_pool not in ("mean", "grid"):
            raise ValueError(f"pose_pool must be 'mean' or 'grid', got {self.pose_pool!r}")
        if len(self.pose_grid) != 2 or min(self.pose_grid) < 1:
            raise ValueError(f"pose_grid must be two sizes >= 1, got {self.pose_grid}")
        if self.pose_frames < 3 or self.pose_frames % 2 == 0:
            raise ValueError(f"pose_frames must be odd and >= 3, got {self.pose_frames}")
        if self.pose_input == "stacked" and self.pose_temporal != "lstm":
            raise ValueError("pose_input='stacked' needs pose_temporal='lstm' (one feature per snippet: only the "
                             "LSTMs' state tells its N-1 output steps apart)")
        if not (self.pose_scale > 0 and self.pose_rot_scale > 0):
            raise ValueError(f"pose_scale and pose_rot_scale must be > 0, got {self.pose_scale}, {self.pose_rot_scale}")
        if self.pose_side_scale is not None and not self.pose_side_scale > 0:
            raise ValueError(f"pose_side_scale must be > 0 or None, got {self.pose_side_scale}")
        if len(self.pose_kernels) != len(self.pose_channels):
            raise ValueError(f"pose_kernels and pose_channels must have the same length, got "
                             f"{len(self.pose_kernels)}, {len(self.pose_channels)}")

    def to_dict(self) -> dict:
        """Plain dict (tuples as lists) for checkpoints and JSON."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"ModelConfig.from_dict: unknown keys {unknown}")
        return cls(**d)

    def replace(self, **changes) -> "ModelConfig":
        """A copy with some fields changed, e.g. ``cfg.replace(skips=False)``."""
        return replace(self, **changes)
