"""``training.validation.pose_metrics`` for both pose-net inputs: the same keys, and ``ate_direct`` NaN
exactly when the net cannot read 5-frame snippets (``pose_input="stacked"`` trained on 3 frames)."""
import math

import numpy as np
import torch

from ganvo_lite.models import ModelConfig, PoseRegressor
from ganvo_lite.training.validation import pose_metrics


def _straight_sequence(num_frames=12, step=0.8):
    """Random frames and a straight forward drive (camera z), ``step`` m per frame."""
    poses = np.tile(np.eye(4), (num_frames, 1, 1))
    poses[:, 2, 3] = step * np.arange(num_frames)
    g = torch.Generator().manual_seed(0)
    return {"name": "s", "poses": poses, "images": torch.rand(num_frames, 3, 64, 208, generator=g)}


def test_pose_metrics_of_pairs_and_stacked_nets():
    seq = [_straight_sequence()]
    torch.manual_seed(0)
    pairs = pose_metrics(PoseRegressor(ModelConfig.preset("mini")).eval(), seq)
    stacked = pose_metrics(PoseRegressor(ModelConfig.preset("mini").replace(pose_input="stacked")).eval(), seq)
    assert pairs.keys() == stacked.keys()
    assert math.isfinite(pairs["ate_direct"]) and math.isfinite(pairs["ate_direct_s"])
    assert math.isnan(stacked["ate_direct"]) and math.isnan(stacked["ate_direct_s"])
    for m in (pairs, stacked):
        assert math.isfinite(m["ate"]) and m["ate"] > 0


def test_unavailable_direct_ate_is_nan_and_serialisable():
    """``direct_snippets=False`` (what ``evaluate`` passes for a stacked net): ``ate_direct`` NaN over 0
    snippets, and the result dict is as JSON-writable as a measured one (``pose_results.json``)."""
    import json

    from ganvo_lite import evaluation as ev

    seq = _straight_sequence()
    vecs = np.zeros((len(seq["poses"]) - 2, 2, 6))
    vecs[:, 0, 2], vecs[:, 1, 2] = 0.8, -0.8  # T_tgt_to_src: the previous frame 0.8 ahead, the next behind
    m = ev.sequence_pose_measures(seq["poses"], ev.snippet_poses_from_vectors(vecs), False, 5)
    assert math.isnan(m["ate_direct"]) and m["details"]["ate_direct"]["num_snippets"] == 0
    assert m["ate"] < 1e-6  # the exact straight motion: an independent check that ate itself is still measured
    json.dumps(m["details"]["ate_direct"])
