"""Every knob of a training run in one place: ``Config(model, loss, train, data)``, all dataclasses.

``Config.preset("mini")`` is the CPU configuration the tests, the demo and the notebooks train
(64x208 snippets cut from the miniature dataset's 128x416 frames); ``Config.preset("kitti")`` is the
paper's set-up (128x416, batch 8, Adam 0.9/0.999). Every default below carries a comment saying why.

``to_dict()`` gives plain python values (dicts, lists, numbers, strings) — what a checkpoint stores so
that ``torch.load(weights_only=True)`` can read it back — and ``Config.from_dict`` rebuilds the config.
"""
from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

from .errors import ConfigError
from .models.config import ModelConfig

__all__ = ["LossConfig", "TrainConfig", "DataConfig", "Config", "PRESETS", "ConfigError", "parse_value"]

PRESETS = ("mini", "kitti")


@dataclass
class LossConfig:
    """Terms of L_final = L_g + beta * L_d (paper eq. 5) and the optional extras (all off by default)."""

    gan: bool = True                 # train D and add the adversarial term (False = plain SfMLearner-style L_g)
    beta: float | Literal["auto"] = "auto"  # weight of L_d; "auto" = running E[L_g]/E[L_d], the paper's rule (IV-E)
    beta_momentum: float = 0.99      # EMA momentum of the auto-beta means (~last 100 steps)
    beta_scale: float = 1.0          # multiplies the auto beta (1 = the paper's ratio; ablations may lower it)
    gan_start_step: int = 0          # steps of pure L_g before D and L_d switch on (0 = from the start, the paper)
    # --- issue 12: how beta is estimated and which D judges (the paper's form is the default) ---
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
    # constant-speed prior against the pose net's noisy step lengths (issue 11 ablation; not in the paper).
    # Measured in the mini preset, seeds 0-1: 0.002 worse (yaw correlation 0.87 against 0.92-0.93), 0.02 and 0.1
    # collapsed the depth (its scale-free gradient is large while the predicted steps are small)
    step_consistency_weight: float = 0.0
    min_reprojection: bool = False   # per-pixel min over sources instead of the sum (monodepth2 occlusion trick)
    automask: bool = False           # drop pixels better explained by the unwarped source (static scenes)
    multiscale: bool = True          # L_g at every depth-net output scale, upsampled to full res (monodepth2)


@dataclass
class TrainConfig:
    """Optimisation, logging, checkpointing, device and the collapse guard."""

    seed: int = 0                    # seeds python/numpy/torch, model init and the data order
    batch_size: int = 8              # paper: mini-batch size 8 (per process under torchrun)
    lr: float = 2e-4                 # E/G/pose Adam lr; the paper's printed "0.1" is a typo (1e-4..2e-4 elsewhere)
    lr_disc: float = 2e-4            # D's Adam lr (DCGAN's 2e-4)
    # the pose net's lr = lr x this (1 = one optimiser group for E, G and pose); 2 and 0.5 were both worse in
    # the mini preset (issue 11, seeds 0-1: yaw correlation 0.70-0.92 against 0.92-0.93)
    pose_lr_scale: float = 1.0
    # How the lrs change over the run (a pure function of the step, so resume stays exact):
    # "step" = multiply both lrs by lr_decay every lr_decay_every steps, or, when lr_decay_every_fraction > 0,
    # every that fraction of max_steps (so a longer run gets a proportionally longer schedule);
    # "cosine" = half a cosine from lr at step 0 to lr * lr_final_ratio at max_steps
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
    device: str = "auto"             # "auto" (cuda if available, else cpu), "cpu", "cuda", "cuda:1", ...
    amp: Literal["none", "bf16", "fp16"] = "none"  # mixed precision: "none", "bf16" (autocast) or "fp16" (autocast + GradScaler)
    num_workers: int = 0             # DataLoader worker processes (0 = load in the training process; exact resume)
    pin_memory: bool = False         # page-locked host batches for faster host->GPU copies
    threads: int = 0                 # torch CPU threads (0 = leave torch's default)
    collapse_spread: float = 0.3     # log-depth std below this = depth collapse (healthy runs: 0.44-1.2)
    collapse_warmup: int = 300       # steps before the collapse check starts (spread is small at init)
    collapse_patience: int = 3       # consecutive log rows below the threshold before acting
    collapse_action: Literal["stop", "warn"] = "stop"  # "stop" (raise DepthCollapseError) or "warn" (log and continue)


@dataclass
class DataConfig:
    """Where snippets come from and how they are shaped."""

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
    # the net cannot keep a one-sided yaw / sideways bias (issue 11); not in the paper (SfMLearner: none)
    hflip: bool = False
    # with augment: zoom up to 1 + max_scale, then crop back to (height, width) (SfMLearner: 0.15). The pose net
    # is not told the focal length, so the zoom also blurs how many pixels a degree of yaw moves; yet without it
    # (0) the mini preset did worse (seeds 0-3: ATE 0.0368 against 0.0340, yaw correlation 0.88 against 0.92)
    max_scale: float = 0.15
    cache_frames: bool = False        # keep decoded training frames in memory (mini: ~130 MB, 4x faster items)
    val_max_frames: int = 0           # cap on validation snippets per set (0 = all); keeps validation cheap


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
            raise ConfigError(f"preset must be one of {PRESETS}, got {name!r}")
        cfg = cls(model=ModelConfig.preset(name), preset_name=name)
        if name == "mini":
            # 64x208 learns within minutes on 2 cores; 128x416 is 3.3x slower per step and, at the
            # same wall time, much worse (design.md section 6).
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
            # The adversarial term is ON (issue 12), in its measured-best form: D sees out-of-view pixels
            # masked (not filled with the target), beta = 0.02 x the running E[L_g]/E[L_d], from step 300.
            # Measured (1000 steps, 1 thread, seeds 0-2, README "The adversarial term"): held-out abs_rel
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
            # Left-right mirrored snippets (issue 11). Without them the net kept a one-sided yaw bias
            # (-0.12 to -0.14 deg/frame on 09 / 10, ~-100 deg over a route) and a sideways lean of the
            # direction of travel. Measured (1000 steps, 1 thread, seeds 0-2, held-out 09 + 10): yaw corr
            # 0.91-0.97 (without: 0.77-0.91), 5-frame ATE 0.037-0.041 (0.040-0.072; straight prior 0.039),
            # worst heading drift 9-18 % (15-29 %), abs_rel 0.212-0.224 (0.210-0.237).
            cfg.data.hflip = True
        if name == "kitti":
            # D's cost (issue 12.5): side by side in one process (batch 4, 128x416, 1 thread), a step with the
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
        return cfg

    # --- plain-python round trip (what checkpoints store) ---
    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Config":
        return _build(cls, d)

    def replace(self, **sections) -> "Config":
        """Copy with some sections replaced, e.g. ``cfg.replace(loss=LossConfig(gan=False))``."""
        return dataclasses.replace(self, **sections)

    def apply_overrides(self, assignments: list[str]) -> "Config":
        """Apply ``"section.field=value"`` strings (the CLI's ``--set``) in place; returns ``self``.

        Each value is parsed to the field's declared type by :func:`parse_value`; an unknown section or
        field, or a value that does not parse, raises :class:`ConfigError` naming the key, the value and
        the expected type. All assignments are checked before any is applied.
        """
        parsed = []
        for item in assignments:
            key, sep, raw = item.partition("=")
            section_name, dot, field_name = key.strip().partition(".")
            if not sep or not dot:
                raise ConfigError(f"--set expects SECTION.FIELD=VALUE (e.g. train.lr=1e-4), got {item!r}")
            section = getattr(self, section_name, None) if section_name in _SECTIONS else None
            if section is None:
                raise ConfigError(f"--set {item}: unknown config section {section_name!r} "
                                  f"(one of {', '.join(_SECTIONS)})")
            hints = typing.get_type_hints(type(section))
            if field_name not in {f.name for f in dataclasses.fields(section)}:
                raise ConfigError(f"--set {item}: {section_name} has no field {field_name!r} "
                                  f"(fields: {', '.join(f.name for f in dataclasses.fields(section))})")
            current = getattr(section, field_name)
            try:
                value = parse_value(raw.strip(), hints[field_name], current)
            except ValueError as exc:
                raise ConfigError(f"--set {item}: {exc}") from None
            parsed.append((section, field_name, value))
        for section, field_name, value in parsed:
            setattr(section, field_name, value)
        return self


_SECTIONS = ("model", "loss", "train", "data")


_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


def _type_name(tp) -> str:
    if typing.get_origin(tp) is Literal:
        return " or ".join(repr(a) for a in typing.get_args(tp))
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    return getattr(tp, "__name__", str(tp))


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
        raise ConfigError(f"{klass.__name__}: expected a dict, got {type(d).__name__}")
    fields = {f.name: f for f in dataclasses.fields(klass)}
    unknown = sorted(set(d) - set(fields))
    if unknown:
        raise ConfigError(f"{klass.__name__}: unknown field(s) {unknown}")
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
