"""Pose regressor of GANVO: a CNN over (target, source) pairs followed by two stacked LSTMs (section IV-B).

For a snippet of N frames the target is the centre frame ``N // 2`` and the sources are the other frames in
temporal order (docs/design.md section 3). For each source the CNN reads the pair stacked as 6 channels, so one
set of weights serves every N; it ends in a global average over space (the default ``pose_pool``), which
gives a feature vector of the same length at any image size (the paper: "not limited to any specific image
size at test time"). The N-1
pair features form a sequence, in the sources' temporal order, that two stacked LSTMs read; at each step a
linear output layer gives the 6 numbers ``[tx, ty, tz, rx, ry, rz]`` of ``T_tgt_to_src`` (Euler angles,
radians), in total the paper's 6*(N-1) output channels. The translation outputs are scaled by
``pose_scale`` and the rotation outputs by ``pose_rot_scale`` so training starts near identity motion.

Why two scales (deviation from SfMLearner's single 0.01, measured on the miniature data): a yaw
``r`` and a sideways translation ``tx`` both shift the image sideways, by about ``f*r`` and ``f*tx/Z``. The
depth net starts at a mid-range disparity, Z ~ 0.2 depth units, so with one scale s a unit of the raw
translation output moves the image ``s/0.2 = 5x`` more than a unit of the raw rotation output: gradient
descent explains turns with the cheaper ``tx``. The committed model (one scale 0.01) shows exactly this on
the training drives (0003, 0016, 0027): its ``tx`` correlates 0.87 with the true yaw (the true ``tx`` and
yaw: -0.21) while its yaw reaches 0.21 of the truth (least-squares slope), and the photometric loss with
the model's own depth is 0.057 for the true pose (translation scaled to the model's) against 0.093 for
its own: the loss prefers the right rotation; the parameterisation steers away from it. A larger
``pose_rot_scale`` than ``pose_scale`` makes rotation the cheaper explanation. The mini preset uses 0.1
against 0.01 (1000 steps, held-out 09/10 of the mini-4 data, seeds 0/1/2): yaw-spread ratio 0.67/0.50/0.67
and pooled yaw correlation 0.92/0.73/0.92, against 0.23/0.47 and 0.83/0.94 for one scale 0.01 (seeds
0/1, same code) -- the distributions overlap, the mean ratio rises from 0.35 to 0.62;
on the training drives the yaw slope rises from 0.16 to 0.66 and the ``tx``-yaw correlation falls from
0.85 to 0.69 (seed 0). Larger ratios (0.3, or 0.1/1.0) were worse in one seed each.

``pose_side_scale`` gives the sideways output ``tx`` a scale of its own, a further deviation: even
with rotation 10x cheaper the net still put part of each turn into ``tx`` (its step direction turned 2.4x its
own yaw on the held-out routes, the truth's 0.4-0.6x). The mini preset uses 0.0005 (1/20 of ``ty``, ``tz``);
measured in the config's comment.

Two more ablations of the pose net (config switches, measured in docs/results.md, "Pose, 5"; neither in a preset):
``pose_input = "stacked"`` lets the CNN read the whole snippet stacked as 3N channels once (SfMLearner's pose
input; one reading of the paper's "features from the input frame sequences") and feeds that one feature to the
LSTMs at each of the N-1 steps; ``pose_pool = "grid"`` replaces the global average by an average onto a small
grid (``pose_grid``, 1x2 = the whole last map at 64x208), flattened, so the LSTMs see where the image moved.

``pose_temporal = "none"`` (an ablation, not GANVO) replaces the two LSTMs by nothing: each pair's CNN
feature goes straight through the linear output layer, as in SfMLearner's pose CNN.

The no-pooling/no-fully-connected rules are DCGAN's rules for the GAN (E, G, D); this network is a regressor
and uses both where they make it size-independent.
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig


class PoseRegressor(nn.Module):
    """``snippet (B, N, 3, H, W)`` in [0, 1], N odd >= 3 -> ``(B, N-1, 6)`` T_tgt_to_src pose vectors.

    >>> net = PoseRegressor(ModelConfig.preset("mini")).eval()
    >>> tuple(net(torch.rand(2, 5, 3, 64, 208)).shape)
    (2, 4, 6)
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        layers = []
        self.input_mode = cfg.pose_input
        self.frames = cfg.pose_frames
        # "pairs": target and source RGB stacked; "stacked": every frame of the snippet stacked
        c_in = 6 if self.input_mode == "pairs" else 3 * self.frames
        for c_out, k in zip(cfg.pose_channels, cfg.pose_kernels):
            layers.append(nn.Conv2d(c_in, c_out, k, stride=2, padding=k // 2, bias=not cfg.pose_batch_norm))
            if cfg.pose_batch_norm:
                layers.append(nn.BatchNorm2d(c_out))
            layers.append(nn.ReLU(inplace=True))
            c_in = c_out
        self.cnn = nn.Sequential(*layers)
        self.grid = tuple(cfg.pose_grid) if cfg.pose_pool == "grid" else None
        if self.grid is not None:
            c_in = c_in * self.grid[0] * self.grid[1]
        self.temporal = cfg.pose_temporal
        if self.temporal == "lstm":
            self.lstm1 = nn.LSTM(c_in, cfg.lstm_hidden, batch_first=True)
            self.lstm2 = nn.LSTM(cfg.lstm_hidden, cfg.lstm_hidden, batch_first=True)
            c_in = cfg.lstm_hidden
        self.out = nn.Linear(c_in, 6)
        # per-output scale [tx, ty, tz, r, r, r]: a buffer, so it moves with .to(device) (not a weight: not saved)
        side = cfg.pose_scale if cfg.pose_side_scale is None else cfg.pose_side_scale
        scale = torch.tensor([side] + [cfg.pose_scale] * 2 + [cfg.pose_rot_scale] * 3)
        self.register_buffer("output_scale", scale, persistent=False)
        self.channels_last = bool(cfg.channels_last)
        if self.channels_last:
            self.cnn.to(memory_format=torch.channels_last)

    def make_pairs(self, snippet: torch.Tensor) -> torch.Tensor:
        """``(B, N, 3, H, W)`` in [0, 1] -> ``(B*(N-1), 6, H, W)`` in [-1, 1]: row ``b*(N-1) + k`` stacks the
        target (centre frame) and the k-th source (temporal order) of snippet b.

        Written straight into the memory layout the CNN runs in (one copy of each frame, no
        intermediate tensors: at 128x416 the naive stack/cat/convert costs as much as two conv layers)."""
        B, N, _, H, W = snippet.shape
        t = N // 2
        frames = snippet.mul(2.0).sub_(1.0)  # [0, 1] -> [-1, 1], once per frame
        if self.channels_last:  # storage (B, N-1, H, W, 6), viewed as NCHW with channels-last strides
            buf = frames.new_empty(B, N - 1, H, W, 6)
            chan = lambda x: x.permute(0, 1, 3, 4, 2)  # noqa: E731  (B, n, 3, H, W) -> (B, n, H, W, 3)
            buf[..., :3] = chan(frames[:, t:t + 1])  # the target, broadcast over the N-1 pairs
            buf[:, :t, ..., 3:] = chan(frames[:, :t])  # sources before the target
            buf[:, t:, ..., 3:] = chan(frames[:, t + 1:])  # sources after it
            return buf.reshape(B * (N - 1), H, W, 6).permute(0, 3, 1, 2)
        buf = frames.new_empty(B, N - 1, 6, H, W)
        buf[:, :, :3] = frames[:, t:t + 1]
        buf[:, :t, 3:] = frames[:, :t]
        buf[:, t:, 3:] = frames[:, t + 1:]
        return buf.reshape(B * (N - 1), 6, H, W)

    def reads(self, num_frames: int) -> bool:
        """Whether the net reads snippets of ``num_frames`` frames (any odd N >= 3 for "pairs"; exactly
        ``pose_frames`` for "stacked", whose CNN input has 3 * pose_frames channels)."""
        ok = num_frames >= 3 and num_frames % 2 == 1
        return ok and (self.input_mode == "pairs" or num_frames == self.frames)

    def make_stack(self, snippet: torch.Tensor) -> torch.Tensor:
        """``(B, N, 3, H, W)`` in [0, 1] -> ``(B, 3N, H, W)`` in [-1, 1]: the frames stacked in temporal order
        (the "stacked" input), in the CNN's memory layout."""
        B, N, _, H, W = snippet.shape
        x = snippet.mul(2.0).sub_(1.0).reshape(B, 3 * N, H, W)
        return x.contiguous(memory_format=torch.channels_last) if self.channels_last else x

    def pair_features(self, snippet: torch.Tensor) -> torch.Tensor:
        """``(B, N, 3, H, W)`` -> CNN features of the (target, source) pairs ``(B, N-1, F)`` (:meth:`pool`)."""
        B, N = snippet.shape[:2]
        return self.pool(self.cnn(self.make_pairs(snippet))).reshape(B, N - 1, -1)

    def pool(self, x: torch.Tensor) -> torch.Tensor:
        """The CNN's last map ``(b, C, h, w)`` -> ``(b, F)``: a global average over space (F = C) or, with
        ``pose_pool="grid"``, an adaptive average onto the grid, flattened (F = C * grid h * grid w)."""
        if self.grid is None:
            return x.mean(dim=(2, 3))
        return nn.functional.adaptive_avg_pool2d(x, self.grid).flatten(1)

    def forward(self, snippet: torch.Tensor) -> torch.Tensor:
        if not isinstance(snippet, torch.Tensor) or snippet.dim() != 5 or snippet.shape[2] != 3:
            shape = tuple(snippet.shape) if isinstance(snippet, torch.Tensor) else type(snippet).__name__
            raise ValueError(f"snippet must be a (B, N, 3, H, W) tensor, got {shape}")
        if snippet.shape[1] < 3 or snippet.shape[1] % 2 == 0:
            raise ValueError(f"snippet must hold an odd number N >= 3 of frames (target = centre), "
                             f"got shape {tuple(snippet.shape)}")
        if self.input_mode == "stacked":
            B, N = snippet.shape[:2]
            if not self.reads(N):
                raise ValueError(f"this pose net reads stacked snippets of exactly {self.frames} frames "
                                 f"(pose_input='stacked', pose_frames={self.frames}), got shape {tuple(snippet.shape)}")
            feat = self.pool(self.cnn(self.make_stack(snippet)))  # (B, F)
            h = feat[:, None].expand(B, N - 1, feat.shape[1])  # the snippet's feature at every LSTM step
        else:
            h = self.pair_features(snippet)  # (B, N-1, C)
        if self.temporal == "lstm":
            h, _ = self.lstm1(h)  # (B, N-1, hidden)
            h, _ = self.lstm2(h)  # (B, N-1, hidden)
        return self.out(h).float() * self.output_scale  # (B, N-1, 6), float32 also under autocast
