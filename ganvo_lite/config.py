"""Every knob of a training run in one place: ``Config(model, loss, train, data)``, all dataclasses.

``Config.preset("mini")`` is the CPU configuration the tests, the demo and the notebooks train
(64x208 snippets cut from the miniature dataset's 128x416 frames); ``Config.preset("kitti")`` is the
paper's set-up (128x416, batch 8, Adam 0.9/0.999). Every default below carries a comment saying why.

This module imports neither torch nor the networks: the command line builds ``train --help`` from it,
and ``ganvo_lite.models`` imports :class:`ModelConfig` from here.

Every section checks its values where they enter: on construction (so ``Config.from_dict``, a
``config.json`` and the presets), in :meth:`Config.apply_overrides` (the CLI's ``--set``) and in
:meth:`Config.validate` (after code changed fields by hand). Each section lists the allowed range of its
numeric fields in ``RULES`` next to the fields; the types (and the choices of a ``Literal``) come from the
annotations. A bad value raises :class:`ConfigError` ``"section.field: problem; what to do"``.

``to_dict()`` gives plain python values (dicts, lists, numbers, strings) — what a checkpoint stores so
that ``torch.load(weights_only=True)`` can read it back — and ``Config.from_dict`` rebuilds the config.
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import json
import math
import re
import types
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from .errors import ConfigError

__all__ = ["ModelConfig", "LossConfig", "TrainConfig", "DataConfig", "Config", "ConfigSection", "PRESETS",
           "Range", "check_device", "POSITIVE", "NON_NEGATIVE", "COUNT", "SHARE", "MOMENTUM", "parse_value"]

#: the named starting configurations (``Config.preset``, ``ModelConfig.preset``)
PRESETS = ("mini", "kitti")


# ---------------------------------------------------------------------------------------------------------
# value checks
@dataclass(frozen=True)
class Range:
    """The allowed interval of a numeric field (of each item, for a tuple field); NaN and inf never pass."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False            # True: lo itself is not allowed (> lo instead of >= lo)
    hi_open: bool = False

    def holds(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        return self.hi is None or (x < self.hi if self.hi_open else x <= self.hi)

    def check(self, key: str, value: float) -> None:
        """Raise :class:`ConfigError` ``"KEY: <value> is out of range; use a value <range>"`` unless it holds
        (the commands check their own numeric options with it, e.g. ``COUNT.check("--batch-size", n)``)."""
        if not self.holds(value):
            raise ConfigError(f"{key}: {value!r} is out of range; use a value {self.text()}")

    def text(self) -> str:
        """``"> 0"``, ``">= 1"``, ``"in [0, 1)"``."""
        if self.hi is None:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo is None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"


#: the device names a run accepts: "auto" and what torch.device reads
DEVICE_PATTERN = r"auto|cpu|mps|(cuda|xpu)(:\d+)?"


def check_device(key: str, name: str) -> None:
    """Raise :class:`ConfigError` naming ``key`` unless ``name`` is auto, cpu, mps, cuda or cuda:N (xpu too)."""
    if not isinstance(name, str) or not re.fullmatch(DEVICE_PATTERN, name):
        raise ConfigError(f"{key}: {name!r} is not a device; use auto, cpu, cuda, cuda:N or mps")


POSITIVE = Range(0, lo_open=True)             # learning rates, scales, depths
NON_NEGATIVE = Range(0)                       # weights and "0 = off" settings
COUNT = Range(1)                              # steps between events, sizes, channels
SHARE = Range(0, 1)                           # probabilities, shares, fractions
MOMENTUM = Range(0, 1, hi_open=True)          # EMA / Adam momenta: 1 would never move


def _type_name(tp) -> str:
    if typing.get_origin(tp) is Literal:
        return " or ".join(repr(a) for a in typing.get_args(tp))
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if typing.get_origin(tp) in (list, tuple):
        return f"{typing.get_origin(tp).__name__} of {_type_name(typing.get_args(tp)[0])}"
    return "None" if tp is type(None) else getattr(tp, "__name__", str(tp))


def _has_type(value: Any, tp) -> bool:
    """Whether ``value`` is of the annotation ``tp`` (an int passes as a float, a bool never as a number)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return any(_has_type(value, a) for a in args)
    if origin is Literal:
        return any(value == a and type(value) is type(a) for a in args)
    if tp is type(None):
        return value is None
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if origin in (list, tuple):
        return isinstance(value, origin) and all(_has_type(v, args[0]) for v in value)
    return isinstance(value, tp)


def _normalise(value: Any, tp) -> Any:
    """JSON's forms of a value: a list for a tuple field becomes a tuple, an int for a float field a float."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    members = args if origin in (typing.Union, types.UnionType) else (tp,)
    if float in members and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if origin is tuple and isinstance(value, list):
        return tuple(value)
    return value


def _value_problem(value: Any, tp, rule: Range | None) -> str | None:
    """``"<value> ...; what to do"`` when ``value`` breaks the annotation ``tp`` or the range; else None."""
    if typing.get_origin(tp) is Literal and not _has_type(value, tp):
        return f"{value!r} is not a choice; use one of {', '.join(repr(a) for a in typing.get_args(tp))}"
    if not _has_type(value, tp):
        name = _type_name(tp)
        article = "an" if name[0] in "aeiou" else "a"
        return f"{value!r} ({type(value).__name__}) is not {article} {name}; use {article} {name}"
    if rule is None or value is None or isinstance(value, (str, bool)):
        return None
    if isinstance(value, (tuple, list)):
        if not all(rule.holds(v) for v in value):
            return f"{value!r} has items out of range; use items {rule.text()}"
        return None
    if not rule.holds(value):
        return f"{value!r} is out of range; use a value {rule.text()}"
    return None


@functools.lru_cache(maxsize=None)
def _hints(klass) -> dict:
    return typing.get_type_hints(klass)


class ConfigSection:
    """What every config section shares: the checks (``RULES`` + annotations) and the dict round trip."""

    SECTION: ClassVar[str] = ""
    #: field name -> allowed range (fields without an entry: only their type is checked)
    RULES: ClassVar[dict[str, Range]] = {}

    def __post_init__(self):
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            setattr(self, f.name, _normalise(getattr(self, f.name), hints[f.name]))
        self.validate()

    def check_field(self, name: str, value: Any, key: str | None = None) -> None:
        """Raise :class:`ConfigError` ``"KEY: problem; what to do"`` if ``value`` cannot go into field ``name``
        (KEY defaults to ``section.field``; the CLI passes its option's name)."""
        hint = _hints(type(self))[name]
        problem = _value_problem(_normalise(value, hint), hint, self.RULES.get(name))
        if problem:
            raise ConfigError(f"{key or self.SECTION + '.' + name}: {problem}")

    def check_together(self) -> None:
        """Checks that involve several fields (a section overrides this)."""

    def validate(self) -> None:
        """Check every field, then the fields together; raises :class:`ConfigError` naming ``section.field``."""
        for f in dataclasses.fields(self):
            self.check_field(f.name, getattr(self, f.name))
        self.check_together()

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (tuples as lists) for checkpoints and JSON."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        """Inverse of :meth:`to_dict`; unknown keys and bad values raise :class:`ConfigError`."""
        return _build(cls, d)

    def replace(self, **changes):
        """A copy with some fields changed (and checked), e.g. ``cfg.replace(skips=False)``."""
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------------------------------------------
# the sections
@dataclass
class ModelConfig(ConfigSection):
    """Architecture of the three networks (E + G = DepthNet, D, the LSTM pose regressor): section ``model``."""

    SECTION: ClassVar[str] = "model"

    # ---- depth: encoder E ---------------------------------------------------------------------------
    # Output channels of E's stages. Stage i (i = 1..7) halves the resolution with a stride-2 convolution
    # (DCGAN: strided convolutions instead of pooling), so the deepest map z is 1/128 of the input.
    # DispNet's widths (32-64-128-256) down to 1/16; the three deepest stages keep 256 instead of
    # DispNet's 512: their maps are 4x13 pixels and smaller at 128x416, so a 512-channel layer is almost all
    # weights (2.4 M each) and on CPU costs as much as a full-resolution layer while adding little.
    enc_channels: tuple[int, ...] = (32, 64, 128, 256, 256, 256, 256)
    # Kernel size of each stage's strided convolution. The stem (first conv) reads the full-resolution
    # image, so a 5x5 there adds context for little cost (3 input channels); 3x3 elsewhere (DispNet: 7, 5, 3).
    enc_kernels: tuple[int, ...] = (5, 3, 3, 3, 3, 3, 3)
    # Convolutions per stage: 1 = only the strided one (DCGAN's discriminator layout), 2 = strided + one
    # stride-1 3x3 (DispNet has 2 everywhere). The kitti preset uses 1 everywhere to meet the CPU
    # inference target (27 ms at 128x416 on 2 cores); seven strided 3x3/5x5 layers already give a
    # receptive field of 257 pixels, more than the 128-pixel image height.
    enc_convs: tuple[int, ...] = (1, 1, 1, 1, 1, 1, 1)
    # Activation in E: "leaky_relu" (DCGAN uses LeakyReLU in its image -> code network, D; E plays the same
    # role, and a leak keeps gradients flowing for every pixel) or "relu".
    enc_activation: Literal["leaky_relu", "relu"] = "leaky_relu"
    # Negative slope of every LeakyReLU (E and D): 0.2 as in DCGAN.
    leaky_slope: float = 0.2

    # ---- depth: generator G -------------------------------------------------------------------------
    # Output channels of G's stages from coarse to fine; stage j doubles the resolution with a
    # fractional-strided (transposed) 4x4 convolution, so there are as many stages as E has. The last
    # (full-resolution) stage is kept narrow: it runs on H*W pixels and dominates G's cost.
    dec_channels: tuple[int, ...] = (128, 128, 64, 32, 16, 16, 8)
    # How each G stage doubles the resolution: "transposed" = a fractional-strided 4x4 convolution (the
    # paper, DCGAN); "nearest" / "bilinear" = resize x2, then a 3x3 convolution (resize-convolution:
    # every output pixel gets the same taps, so no checkerboard texture from uneven kernel overlap).
    gen_upsample: Literal["transposed", "nearest", "bilinear"] = "transposed"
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
    disc_channels: tuple[int, ...] = (64, 128, 256, 512)

    # ---- pose regressor -----------------------------------------------------------------------------
    # Output channels of the pose CNN's stride-2 convolutions (SfMLearner's pose net widths, one stage
    # narrower at 1/32 for speed); it reads a (target, source) pair stacked as 6 channels and ends in a
    # global average over space.
    pose_channels: tuple[int, ...] = (16, 32, 64, 128, 128, 256, 256)
    # Kernel sizes of the pose CNN's convolutions: 3x3 throughout (SfMLearner: 7, 5, then 3); the larger
    # stem kernels cost 20% of the pose net's time for no clear gain in the receptive field (255 px here).
    pose_kernels: tuple[int, ...] = (3, 3, 3, 3, 3, 3, 3)
    # Batch norm in the pose CNN (the paper uses BN in all layers but the outputs). With batch 4 and N = 3
    # the statistics come from 8 pairs x H x W positions per channel, which is enough; turn it off if
    # train/eval differences show up in pose.
    pose_batch_norm: bool = True
    # Hidden size of each of the two stacked LSTMs.
    lstm_hidden: int = 256
    # Temporal model over the N-1 pair features: "lstm" (the paper: two stacked LSTMs) or "none" (an
    # ablation, not GANVO: each pair's CNN feature goes straight to the linear output, SfMLearner's pose CNN).
    pose_temporal: Literal["lstm", "none"] = "lstm"
    # What the pose CNN reads (an ablation): "pairs" = each (target, source) pair stacked as 6 channels,
    # one CNN pass per source, the N-1 pair features are the LSTMs' sequence (works for any N); "stacked" =
    # the whole snippet of pose_frames frames stacked as 3*pose_frames channels, one CNN pass per snippet
    # (SfMLearner's pose net input, one reading of the paper's "features from the input frame sequences"),
    # its feature fed to the LSTMs at each of the N-1 steps. "stacked" needs the LSTMs (their state tells the
    # steps apart) and reads only snippets of exactly pose_frames frames. Measured in the mini preset (seeds
    # 0-3, docs/results.md, "Pose, 5"): ATE 0.0343 +- 0.0032 (pairs: 0.0340), yaw correlation 0.87 (0.92): not better.
    pose_input: Literal["pairs", "stacked"] = "pairs"
    # How the pose CNN's last map becomes the LSTMs' input (an ablation): "mean" = a global average over
    # space (any image size, C features); "grid" = an adaptive average onto a pose_grid (h, w) grid, flattened
    # (C*h*w features), so the LSTMs see *where* the image moved (a turn and a sideways step move the left and
    # right halves alike and differently); at 64x208 the last map is 1x2, exactly the default grid. Measured
    # in the mini preset (seeds 0-3): ATE 0.0355 +- 0.0034 (mean: 0.0340), yaw correlation 0.94: not better.
    pose_pool: Literal["mean", "grid"] = "mean"
    pose_grid: tuple[int, ...] = (1, 2)
    # Frames per snippet of a "stacked" pose net (the CNN's input is 3 * pose_frames channels); unused by "pairs".
    pose_frames: int = 3
    # The 3 translation outputs per source are multiplied by this, so training starts near identity motion
    # (translation ~1 cm-equivalent at init) instead of random large motions (SfMLearner: 0.01).
    pose_scale: float = 0.01
    # The same for the 3 rotation outputs (radians). 0.01 = SfMLearner's single scale. A separate value
    # is a deviation from the paper: see the pose module's docstring for why rotation must be
    # the cheaper explanation of sideways image motion than translation.
    pose_rot_scale: float = 0.01
    # The sideways translation output tx alone (None: pose_scale, as the other two). A deviation from the
    # paper (the mini preset uses 0.0005): with one translation scale the net put part of each
    # turn into tx (its step direction turned 2.4x its own yaw, the truth's 0.4-0.6x); a smaller tx scale
    # makes that explanation dearer. Measured (the ablation script's variants hflip_side_2e-3 / _5e-4,
    # seeds 0-3, before it entered the preset): 0.002 mixed (ATE 0.0374 +- 0.0053, yaw correlation 0.89);
    # 0.0005 ATE 0.0340 +- 0.0032 against 0.0390 +- 0.0019 with None, yaw correlation 0.92 (0.94); six
    # seeds with it in the preset: 0.0349 +- 0.0028, all below the straight prior. Its cost: on the real
    # KITTI 07 frames the synthetic-trained net's yaw correlation got worse (0.08-0.97, median 0.46 over 5
    # seeds, against 0.62-0.97 over 4 without; docs/results.md, "Pose on real KITTI frames").
    pose_side_scale: float | None = None

    # ---- all networks --------------------------------------------------------------------------------
    # Run the convolutions in channels-last (NHWC) memory layout: on CPU oneDNN is about 2x faster for
    # the narrow, high-resolution layers that dominate these networks; results are the same up to
    # float round-off. Only the layout of the inputs and weights changes, not the API.
    channels_last: bool = True


    RULES: ClassVar[dict[str, Range]] = {
        "enc_channels": COUNT, "enc_kernels": COUNT, "enc_convs": Range(1, 2), "dec_channels": COUNT,
        "leaky_slope": SHARE, "num_scales": COUNT, "out_kernel": COUNT, "min_depth": POSITIVE,
        "max_depth": POSITIVE, "out_init_scale": NON_NEGATIVE, "disc_channels": COUNT, "pose_channels": COUNT,
        "pose_kernels": COUNT, "lstm_hidden": COUNT, "pose_grid": COUNT, "pose_frames": Range(3),
        "pose_scale": POSITIVE, "pose_rot_scale": POSITIVE, "pose_side_scale": POSITIVE,
    }

    def check_together(self) -> None:
        n = len(self.enc_channels)
        if not (len(self.enc_kernels) == len(self.enc_convs) == len(self.dec_channels) == n):
            raise ConfigError(
                f"model.enc_channels, enc_kernels, enc_convs and dec_channels must have the same length, got "
                f"{len(self.enc_channels)}, {len(self.enc_kernels)}, {len(self.enc_convs)}, "
                f"{len(self.dec_channels)}; give one entry per encoder stage in each")
        if self.num_scales > n:
            raise ConfigError(f"model.num_scales: {self.num_scales} is more than the {n} encoder stages; "
                              f"use a value in [1, {n}]")
        if not self.min_depth < self.max_depth:
            raise ConfigError(f"model.min_depth: need min_depth < max_depth, got {self.min_depth}, "
                              f"{self.max_depth}; lower min_depth or raise max_depth")
        if len(self.pose_grid) != 2:
            raise ConfigError(f"model.pose_grid: {self.pose_grid} is not two sizes; use (rows, columns), e.g. (1, 2)")
        if self.pose_frames % 2 == 0:
            raise ConfigError(f"model.pose_frames: {self.pose_frames} is even; use an odd number (the target is "
                              "the centre frame)")
        if self.pose_input == "stacked" and self.pose_temporal != "lstm":
            raise ConfigError("model.pose_input: 'stacked' needs pose_temporal='lstm' (one feature per snippet: "
                              "only the LSTMs' state tells its N-1 output steps apart); set model.pose_temporal=lstm")
        if len(self.pose_kernels) != len(self.pose_channels):
            raise ConfigError(f"model.pose_kernels: {len(self.pose_kernels)} kernels for {len(self.pose_channels)} "
                              "pose_channels; give one kernel size per pose CNN stage")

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
                # rotation outputs 10x the translation's: measured on the miniature data, 1000 steps, seed 0,
                # held-out 09/10 (mini-4): per-frame yaw correlation 0.92 / 0.93 and yaw-spread ratio
                # 0.67 / 0.68, against 0.84 / 0.91 and 0.28 / 0.32 for one scale 0.01 (the committed model)
                # and 0.66 / 0.82 and 0.04 / 0.05 for one scale 0.1; 0.3 was worse (0.63 / 0.84, ratio
                # 0.51), and so was 0.1 / 1.0 (0.82 / 0.89, ratio 0.55)
                pose_rot_scale=0.1,
                # the sideways translation 20x smaller again (measured in pose_side_scale's comment): every
                # one of 4 seeds' 5-frame ATE below the straight prior, mean 13 % lower
                pose_side_scale=5e-4,
            )
        raise ConfigError(f"preset: {name!r} is not a preset; use one of {', '.join(PRESETS)}")


@dataclass
class LossConfig(ConfigSection):
    """Terms of L_final = L_g + beta * L_d (paper eq. 5) and the optional extras (all off by default)."""

    SECTION: ClassVar[str] = "loss"

    gan: bool = True                 # train D and add the adversarial term (False = plain SfMLearner-style L_g)
    beta: float | Literal["auto"] = "auto"  # weight of L_d; "auto" = running E[L_g]/E[L_d], the paper's rule (IV-E)
    beta_momentum: float = 0.99      # EMA momentum of the auto-beta means (~last 100 steps)
    beta_scale: float = 1.0          # multiplies the auto beta (1 = the paper's ratio; ablations may lower it)
    gan_start_step: int = 0          # steps of pure L_g before D and L_d switch on (0 = from the start, the paper)
    # --- how beta is estimated and which D judges (the paper's form is the default) ---
    # beta="auto": "running" = EMA ratio re-estimated every step; "frozen" = the paper's reading: mean L_g /
    # mean L_d over beta_measure_steps from gan_start_step (D trains, adversarial weight 0 meanwhile), then fixed
    beta_rule: Literal["running", "frozen"] = "running"
    beta_measure_steps: int = 100    # length of the frozen rule's measuring phase (steps)
    # out-of-view pixels of a reconstruction: "filled" = the target pasted in; "masked" = zeroed in D's real
    # and fake inputs and out-of-view patches weigh 0 in both D losses (no signal, no shortcut)
    disc_input: Literal["filled", "masked"] = "filled"
    # "none" = the paper's unconditional D; "source" = D reads (source, target) vs (source, reconstruction)
    # pairs (pix2pix), so the unwarped source (zero motion) no longer passes as real
    disc_condition: Literal["none", "source"] = "none"
    disc_spectral_norm: bool = False  # spectral normalisation of D's convolutions (bounds D's slope)
    r1_weight: float = 0.0           # R1 penalty gamma/2 E||grad D(real)||^2 on D (0 = off; StyleGAN uses 1-10)
    feature_matching: bool = False   # generator's L_d = L1 between D's stage features of real and fake (not BCE)
    disc_downsample: int = 1         # D judges images average-pooled by this factor (D's cost ~1/factor^2)
    disc_every: int = 1              # D is updated every k-th GAN step (the generator's term every step)
    ssim_weight: float = 0.0         # share of (1-SSIM)/2 in the photometric error (0 = paper's L1; monodepth2 0.85)
    smoothness_weight: float = 0.0   # edge-aware disparity smoothness weight (0 = off; monodepth2 uses 1e-3)
    # weight of losses.step_length_consistency (0 = off): consecutive predicted steps of similar length, a
    # constant-speed prior against the pose net's noisy step lengths (an ablation; not in the paper).
    # Measured in the mini preset, seeds 0-1: 0.002 worse (yaw correlation 0.87 against 0.92-0.93), 0.02 and 0.1
    # collapsed the depth (its scale-free gradient is large while the predicted steps are small)
    step_consistency_weight: float = 0.0
    min_reprojection: bool = False   # per-pixel min over sources instead of the sum (monodepth2 occlusion trick)
    automask: bool = False           # drop pixels better explained by the unwarped source (static scenes)
    multiscale: bool = True          # L_g at every depth-net output scale, upsampled to full res (monodepth2)

    RULES: ClassVar[dict[str, Range]] = {
        "beta": NON_NEGATIVE, "beta_momentum": MOMENTUM, "beta_scale": NON_NEGATIVE, "gan_start_step": NON_NEGATIVE,
        "beta_measure_steps": COUNT, "r1_weight": NON_NEGATIVE, "disc_downsample": COUNT, "disc_every": COUNT,
        "ssim_weight": SHARE, "smoothness_weight": NON_NEGATIVE, "step_consistency_weight": NON_NEGATIVE,
    }


@dataclass
class TrainConfig(ConfigSection):
    """Optimisation, logging, checkpointing, device and the collapse guard."""

    SECTION: ClassVar[str] = "train"

    seed: int = 0                    # seeds python/numpy/torch, model init and the data order
    batch_size: int = 8              # paper: mini-batch size 8 (per process under torchrun)
    lr: float = 2e-4                 # E/G/pose Adam lr; the paper's printed "0.1" is a typo (1e-4..2e-4 elsewhere)
    lr_disc: float = 2e-4            # D's Adam lr (DCGAN's 2e-4)
    # the pose net's lr = lr x this (1 = one optimiser group for E, G and pose); 2 and 0.5 were both worse in
    # the mini preset (seeds 0-1: yaw correlation 0.70-0.92 against 0.92-0.93)
    pose_lr_scale: float = 1.0
    # How the lrs change over the run (a pure function of the step, so resume stays exact):
    # "step" = multiply both lrs by lr_decay every lr_decay_every steps, or, when lr_decay_every_fraction > 0,
    # every that fraction of max_steps (so a longer run gets a proportionally longer schedule);
    # "cosine" = half a cosine from lr at step 0 to lr * lr_final_ratio at max_steps. Both relative forms
    # read max_steps: a run resumed with another --max-steps continues on the new length's curve
    lr_schedule: Literal["step", "cosine"] = "step"
    lr_decay_every: int = 0          # "step": multiply both lrs by lr_decay every this many steps (0 = constant lr)
    lr_decay_every_fraction: float = 0.0  # "step": decay every this share of max_steps instead (0 = use lr_decay_every)
    lr_decay: float = 0.5            # step-decay factor
    lr_final_ratio: float = 0.0      # "cosine": lr at max_steps as a share of the starting lr
    adam_beta1: float = 0.9          # paper: beta1 = 0.9
    adam_beta2: float = 0.999        # paper: beta2 = 0.999
    weight_decay: float = 0.0        # none in the paper
    grad_clip: float = 0.0           # max global grad norm per optimiser (0 = no clipping)
    max_steps: int = 200_000         # optimiser steps (each = one D update + one E/G/pose update)
    max_minutes: float = 0.0         # stop after this much wall time (0 = no limit); checkpoints on exit
    log_every: int = 50              # steps between CSV log rows (and the progress-bar postfix)
    val_every: int = 2000            # steps between validations on the held-out sequences (0 = never)
    ckpt_every: int = 1000           # steps between checkpoints (always one at the end as well)
    keep_every: int = 0              # also keep a copy checkpoint_<step>.pt every this many steps (learning curves; 0 = none)
    # > 0: after training, `train` writes checkpoint_avg.pt, the mean of the weights of the last this many kept
    # copies (needs keep_every). Fine-tuning on a few real frames, the held-out pose swung from one kept
    # checkpoint to the next (yaw correlation 0.94 / 0.59 / 0.38 at steps 300 / 400 / 550); the mean of the
    # last 8 met the targets on every seed tried
    average_last: int = 0
    device: str = "auto"             # "auto" (cuda if available, else cpu), "cpu", "cuda", "cuda:1", ...
    amp: Literal["none", "bf16", "fp16"] = "none"  # mixed precision: "none", "bf16" (autocast) or "fp16" (autocast + GradScaler)
    num_workers: int = 0             # DataLoader worker processes (0 = load in the training process; exact resume)
    pin_memory: bool = False         # page-locked host batches for faster host->GPU copies
    threads: int = 0                 # torch CPU threads (0 = leave torch's default)
    collapse_spread: float = 0.3     # log-depth std below this = depth collapse (healthy runs: 0.44-1.2)
    collapse_warmup: int = 300       # steps before the collapse check starts (spread is small at init)
    collapse_patience: int = 3       # consecutive log rows below the threshold before acting
    collapse_action: Literal["stop", "warn"] = "stop"  # "stop" (raise DepthCollapseError) or "warn" (log and continue)
    # networks whose batch-norm layers stay in eval mode while training: normalised by their running statistics,
    # which stay fixed, while their weights still learn. For fine-tuning on a small set from another domain
    # (grey real frames after rendered colour ones): without it a depth net with a 100x lower lr still had its
    # BN statistics moved 7 % (median) towards the new frames, and its depth on colour frames got flatter
    frozen_bn: tuple[Literal["depth", "pose", "disc"], ...] = ()

    RULES: ClassVar[dict[str, Range]] = {
        "seed": NON_NEGATIVE, "batch_size": COUNT, "lr": POSITIVE, "lr_disc": POSITIVE, "pose_lr_scale": POSITIVE,
        "lr_decay_every": NON_NEGATIVE, "lr_decay_every_fraction": SHARE, "lr_decay": Range(0, 1, lo_open=True),
        "lr_final_ratio": SHARE, "adam_beta1": MOMENTUM, "adam_beta2": MOMENTUM, "weight_decay": NON_NEGATIVE,
        "grad_clip": NON_NEGATIVE, "max_steps": COUNT, "max_minutes": NON_NEGATIVE, "log_every": COUNT,
        "val_every": NON_NEGATIVE, "ckpt_every": COUNT, "keep_every": NON_NEGATIVE, "average_last": NON_NEGATIVE,
        "num_workers": NON_NEGATIVE,
        "threads": NON_NEGATIVE, "collapse_spread": NON_NEGATIVE, "collapse_warmup": NON_NEGATIVE,
        "collapse_patience": COUNT,
    }
    def check_together(self) -> None:
        check_device("train.device", self.device)
        if self.average_last > 0 and self.keep_every == 0:
            raise ConfigError(f"train.average_last: {self.average_last} needs kept checkpoints to average; set "
                              "train.keep_every too (e.g. 50)")


@dataclass
class DataConfig(ConfigSection):
    """Where snippets come from and how they are shaped."""

    SECTION: ClassVar[str] = "data"

    root: str = ""                    # dataset root with raw/, odometry/, splits/ ("" = the miniature dataset)
    val_root: str = ""                # root of the validation data when root is a prepared folder ("" = root)
    train_split: str = "splits/eigen_train_files.txt"  # raw-drive frame list used for training (under root)
    depth_split: str = "splits/eigen_test_files.txt"   # held-out frames with GT depth for abs_rel
    pose_sequences: list[str] = field(default_factory=lambda: ["09", "10"])  # held-out odometry sequences (ATE)
    height: int = 128                 # network input height (paper: 128)
    width: int = 416                  # network input width (paper: 416)
    snippet_length: int = 3           # frames per training snippet (paper: 3, target = centre)
    ate_length: int = 5               # frames per ATE snippet (SfMLearner protocol: 5)
    augment: bool = True              # random scale-crop + photometric jitter of training snippets
    # with augment: mirror half the training snippets left-right (yaw and sideways motion change sign), so
    # the net cannot keep a one-sided yaw / sideways bias; not in the paper (SfMLearner: none)
    hflip: bool = False
    # with augment: zoom up to 1 + max_scale, then crop back to (height, width) (SfMLearner: 0.15). The pose net
    # is not told the focal length, so the zoom also blurs how many pixels a degree of yaw moves; yet without it
    # (0) the mini preset did worse (seeds 0-3: ATE 0.0368 against 0.0340, yaw correlation 0.88 against 0.92)
    max_scale: float = 0.15
    # a second training root whose snippets are mixed into the same shuffled stream, as many as the first
    # root has, evenly spread over its training list ("mini" = the miniature dataset; "" = none). Fine-tuning
    # on ~120 real frames, pairing each real snippet with a rendered one kept the held-out pose from swinging
    mix_root: str = ""
    cache_frames: bool = False        # keep decoded training frames in memory (mini: ~130 MB, 4x faster items)
    val_max_frames: int = 0           # cap on validation snippets per set (0 = all); keeps validation cheap

    RULES: ClassVar[dict[str, Range]] = {
        "height": COUNT, "width": COUNT, "snippet_length": Range(3), "ate_length": Range(2), "max_scale": NON_NEGATIVE,
        "val_max_frames": NON_NEGATIVE,
    }

    def check_together(self) -> None:
        if self.snippet_length % 2 == 0:
            raise ConfigError(f"data.snippet_length: {self.snippet_length} is even; use an odd number (the target "
                              "is the centre frame)")


@dataclass
class Config:
    """A full run: ``model`` (networks), ``loss``, ``train``, ``data``."""

    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    data: DataConfig = field(default_factory=DataConfig)
    preset_name: str = "custom"       # which preset this started from (checked when loading checkpoints)

    @classmethod
    def preset(cls, name: str) -> "Config":
        """``"mini"``: CPU, 64x208, a few thousand steps; ``"kitti"``: the paper's 128x416, batch 8."""
        if name not in PRESETS:
            raise ConfigError(f"preset: {name!r} is not a preset; use one of {', '.join(PRESETS)}")
        cfg = cls(model=ModelConfig.preset(name), preset_name=name)
        if name == "mini":
            # 64x208 learns within minutes on 2 cores; 128x416 is 3.3x slower per step and, at the
            # same wall time, much worse.
            cfg.data.height, cfg.data.width = 64, 208
            cfg.train.batch_size = 4          # fits 2 CPU cores; the prototype learned at batch 4
            # measured on the miniature dataset (notebook 05): at 64x208 lr 1e-3 reaches a given abs_rel
            # ~2x sooner than 2e-4 but oscillates at a constant rate (0.19 at 1250 steps, 0.23 at 1500),
            # so it is halved, every 40 % of the run: at 1000 steps (the demo, the committed model's first
            # version, the learning test) every 400 steps. A fixed 400 froze longer runs (lr 1/32 of its
            # start at step 2000): 4000 steps with the decay every 1600 instead gave held-out abs_rel 0.168
            # against 0.213 and yaw correlation 0.98-0.99 against 0.92-0.94 (docs/results.md, learning curves)
            cfg.train.lr = 1e-3
            cfg.train.lr_decay_every_fraction = 0.4
            cfg.train.max_steps = 2000        # ~6 min on 2 idle cores
            cfg.train.log_every = 25
            cfg.train.val_every = 500
            cfg.train.ckpt_every = 500
            cfg.train.collapse_warmup = 400   # depth starts constant (spread ~0) and spreads within ~300 steps
            cfg.train.collapse_patience = 4   # 4 rows x 25 steps below the threshold
            cfg.train.threads = 2             # the course machines have 2 cores
            # The adversarial term is ON, in its measured-best form: D sees out-of-view pixels
            # masked (not filled with the target), beta = 0.02 x the running E[L_g]/E[L_d], from step 300.
            # Measured (1000 steps, 1 thread, seeds 0-2, docs/results.md, "The adversarial term"): held-out abs_rel
            # equal to GAN off within the seed spread on the clean and on the hard miniature data; no D
            # variant was better. The paper's literal form (filled D, frozen beta = the measured ratio, D
            # from step 0) degrades depth (abs_rel 0.50-1.24 at step 1000, worse than a constant depth map).
            # --no-gan gives the plain L_g baseline.
            cfg.loss.gan = True
            cfg.loss.disc_input = "masked"
            cfg.loss.beta_scale = 0.02
            cfg.loss.gan_start_step = 300
            cfg.loss.smoothness_weight = 1e-3  # edge-aware smoothness: 0.24 vs 0.28 abs_rel at 600 steps
            cfg.data.cache_frames = True      # the whole miniature dataset fits in memory
            # Left-right mirrored snippets. Without them the net kept a one-sided yaw bias
            # (-0.12 to -0.14 deg/frame on 09 / 10, ~-100 deg over a route) and a sideways lean of the
            # direction of travel. Measured (1000 steps, 1 thread, seeds 0-2, held-out 09 + 10): yaw corr
            # 0.91-0.97 (without: 0.77-0.91), 5-frame ATE 0.037-0.041 (0.040-0.072; straight prior 0.039),
            # worst heading drift 9-18 % (15-29 %), abs_rel 0.212-0.224 (0.210-0.237).
            cfg.data.hflip = True
        if name == "kitti":
            # D's cost: side by side in one process (batch 4, 128x416, 1 thread), a step with the
            # paper's full-resolution D took 5.1 s against 1.0 s without the GAN; D on the image average-pooled
            # by 2 and updated every 2nd step: 1.7 s (1.7x; `bench --sections training` measures it).
            cfg.loss.disc_downsample = 2
            cfg.loss.disc_every = 2
            # The paper's adversarial term from step 0 with the full running beta diverged on the miniature
            # data (300 steps at 128x416: abs_rel 1.19, L_g only 0.30); the GAN here is the mini preset's
            # measured form after a short L_g warm-up. Measured (miniature data, 128x416, batch 8): abs_rel
            # 0.475 / 0.374 / 0.302 at steps 100 / 200 / 300 (seed 0), 0.470 / 0.419 / 0.376 (seed 1);
            # constant depth 0.489 (lr 2e-4; with the lr below see there).
            cfg.loss.disc_input = "masked"
            cfg.loss.beta_scale = 0.02
            cfg.loss.gan_start_step = 100
            # lr 5e-4, not SfMLearner's 2e-4 (the paper's printed 0.1 is a typo, so its value is unknown).
            # Measured (miniature data, 128x416, batch 8, 300 steps, 1 thread, this GAN): abs_rel at steps
            # 100 / 200 / 300 with 2e-4: 0.475 / 0.374 / 0.302 (seed 0), 0.470 / 0.419 / 0.376 (seed 1);
            # with 5e-4: 0.423 / 0.320 / 0.307, 0.477 / 0.349 / 0.344, 0.427 / 0.312 / 0.246 (seeds 0-2);
            # 1e-3: 0.466 / 0.318 / 0.326 (seed 1, not decreasing). Untested on real KITTI over 200k
            # steps: --set train.lr=2e-4 gives SfMLearner's value.
            cfg.train.lr = 5e-4
        cfg.validate()
        return cfg

    # --- plain-python round trip (what checkpoints store) ---
    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Config":
        """Inverse of :meth:`to_dict`; an unknown key or a bad value raises :class:`ConfigError` naming it."""
        return _build(cls, d)

    def validate(self) -> "Config":
        """Check every field of every section (after code changed fields by hand); returns ``self``."""
        for name in _SECTIONS:
            getattr(self, name).validate()
        if self.preset_name not in (*PRESETS, "custom"):
            raise ConfigError(f"preset_name: {self.preset_name!r} is not a preset; use one of "
                              f"{', '.join(PRESETS)} or 'custom'")
        return self

    def replace(self, **sections) -> "Config":
        """Copy with some sections replaced, e.g. ``cfg.replace(loss=LossConfig(gan=False))``."""
        return dataclasses.replace(self, **sections)

    def apply_overrides(self, assignments: list[str]) -> "Config":
        """Apply ``"section.field=value"`` strings (the CLI's ``--set``) in place; returns ``self``.

        Each value is parsed to the field's declared type by :func:`parse_value` and checked against the
        field's range; an unknown section or field, a value that does not parse or is out of range, or a
        combination a section refuses (``check_together``) raises :class:`ConfigError` naming the key.
        All assignments are checked before any is applied.
        """
        trial = copy.deepcopy(self)
        touched = []
        for item in assignments:
            key, sep, raw = item.partition("=")
            section_name, dot, field_name = key.strip().partition(".")
            if not sep or not dot:
                raise ConfigError(f"--set expects SECTION.FIELD=VALUE (e.g. train.lr=1e-4), got {item!r}")
            section = getattr(trial, section_name, None) if section_name in _SECTIONS else None
            if section is None:
                raise ConfigError(f"--set {item}: unknown config section {section_name!r} "
                                  f"(one of {', '.join(_SECTIONS)})")
            hints = _hints(type(section))
            if field_name not in {f.name for f in dataclasses.fields(section)}:
                raise ConfigError(f"--set {item}: {section_name} has no field {field_name!r} "
                                  f"(fields: {', '.join(f.name for f in dataclasses.fields(section))})")
            try:
                value = parse_value(raw.strip(), hints[field_name], getattr(section, field_name))
            except ValueError as exc:
                hint = hints[field_name]
                what = ("use one of those" if typing.get_origin(hint) is Literal else f"use a {_type_name(hint)}")
                raise ConfigError(f"--set {section_name}.{field_name}: {exc}; {what}") from None
            section.check_field(field_name, value, key=f"--set {section_name}.{field_name}")
            setattr(section, field_name, _normalise(value, hints[field_name]))
            touched.append(section_name)
        for name in dict.fromkeys(touched):
            try:
                getattr(trial, name).check_together()
            except ConfigError as exc:
                raise ConfigError(f"--set {exc}") from None
        for name in dict.fromkeys(touched):   # into the sections themselves: references to them stay valid
            section, checked = getattr(self, name), getattr(trial, name)
            for f in dataclasses.fields(section):
                setattr(section, f.name, getattr(checked, f.name))
        return self


_SECTIONS = ("model", "loss", "train", "data")


_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


def parse_value(raw: str, tp, current: Any = None) -> Any:
    """Parse the text ``raw`` to the type ``tp`` (a dataclass field's annotation); ``ValueError`` if it
    does not parse.

    bool: true/false/1/0/yes/no/on/off (any case); int, float: python literals (``2e-4``, ``200_000``; an
    int field refuses ``1.5``); str: as written; ``Literal[...]``: one of the listed values; a union
    (``float | Literal["auto"]``): the first member that parses; list / tuple: a JSON list
    (``[64, 208]``) or comma-separated items (``09,10``), each item parsed like the items of ``current``
    (the field's present value) or the annotation's item type.
    """
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        members = [a for a in args if a is not type(None)]
        if type(None) in args and raw.lower() in ("none", "null"):
            return None
        # str last: it accepts anything and would hide a number
        for member in sorted(members, key=lambda a: a is str):
            try:
                return parse_value(raw, member, current)
            except ValueError:
                pass
        raise ValueError(f"{raw!r} is not a {_type_name(tp)}")
    if origin is Literal:
        for choice in args:
            if raw == str(choice):
                return choice
        raise ValueError(f"{raw!r} is not one of {', '.join(repr(a) for a in args)}")
    if tp is bool:
        if raw.lower() in _TRUE:
            return True
        if raw.lower() in _FALSE:
            return False
        raise ValueError(f"{raw!r} is not a bool (true/false, 1/0, yes/no)")
    if tp is int:
        try:
            return int(raw)
        except ValueError:
            raise ValueError(f"{raw!r} is not an int") from None
    if tp is float:
        try:
            return float(raw)
        except ValueError:
            raise ValueError(f"{raw!r} is not a float") from None
    if tp is str:
        return raw
    container = origin or tp
    if container in (list, tuple):
        text = raw.strip()
        if text.startswith("["):
            try:
                items = json.loads(text)
            except json.JSONDecodeError:
                raise ValueError(f"{raw!r} is not a JSON list") from None
            items = [i if isinstance(i, str) else json.dumps(i) for i in items]
        else:
            items = [i.strip() for i in text.split(",")] if text else []
        if container is list and args or container is tuple and len(args) == 2 and args[1] is Ellipsis:
            item_types = [args[0]] * len(items)      # list[X], tuple[X, ...]
        elif args:                                   # tuple[X, Y]: fixed length
            item_types = list(args)
            if len(item_types) != len(items):
                raise ValueError(f"{raw!r} has {len(items)} items, expected {len(item_types)}")
        elif current:                                # bare tuple: items like the present ones
            item_types = [type(current[0])] * len(items)
        else:
            item_types = [str] * len(items)
        values = [parse_value(i, t) for i, t in zip(items, item_types)]
        return tuple(values) if container is tuple else values
    raise ValueError(f"fields of type {_type_name(tp)} cannot be set from the command line")


def _plain(x: Any) -> Any:
    """Tuples become lists (and stay lists in the dict) so the result is JSON and weights_only safe."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def _build(klass, d: dict[str, Any]):
    """Rebuild dataclass ``klass`` from ``d``; unknown keys are an error, missing keys take defaults."""
    if not isinstance(d, dict):
        raise ConfigError(f"{getattr(klass, 'SECTION', '') or klass.__name__}: expected a dict, got "
                          f"{type(d).__name__}; give the section's fields as a JSON object")
    fields = {f.name: f for f in dataclasses.fields(klass)}
    unknown = sorted(set(d) - set(fields))
    if unknown:
        raise ConfigError(f"{getattr(klass, 'SECTION', '') or klass.__name__}: unknown field(s) {unknown}; "
                          f"remove them (fields: {', '.join(fields)})")
    default = klass()
    kwargs = {}
    for name, value in d.items():
        current = getattr(default, name)
        if dataclasses.is_dataclass(current):
            value = _build(type(current), value)
        elif isinstance(current, tuple) and isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    return klass(**kwargs)
