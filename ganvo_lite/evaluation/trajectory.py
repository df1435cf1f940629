"""Building trajectories: pose-net vectors -> snippets -> chained full trajectories, and back.

Poses are 4x4 camera-to-world matrices (``T_w_cam``), the convention of KITTI ``poses/<NN>.txt``.
A snippet of N frames holds each frame's pose relative to the snippet's first frame.
"""
from __future__ import annotations

import numpy as np
import torch

from ..geometry import pose_vec_to_mat
from .arrays import as_array, as_poses, invert

__all__ = ["ATE_SNIPPET_LENGTH", "snippets_from_trajectory", "gt_snippet_positions", "snippets_for_ate",
           "snippet_poses_from_vectors", "snippet_positions_from_vectors", "integrate_relative_poses",
           "relative_poses", "trajectory_from_snippets", "path_length"]

ATE_SNIPPET_LENGTH = 5                #: frames per snippet in the ATE benchmark (Table I)


def gt_snippet_positions(gt_poses, snippet_length: int = ATE_SNIPPET_LENGTH) -> np.ndarray:
    """Ground-truth positions of every snippet of a sequence, each relative to its own first frame.

    Snippet k covers frames ``k .. k+N-1`` (k = 0 .. M-N: the targets ``N//2 .. M-1-N//2`` of the
    public protocol); position j is the translation of ``inv(P_k) @ P_{k+j}``.

    Args:
        gt_poses: ``(M, 4, 4)`` (or ``(M, 3, 4)``) camera-to-world poses of the sequence.
    Returns:
        ``(M-N+1, N, 3)``.
    """
    return snippets_from_trajectory(gt_poses, snippet_length, name="gt_poses")[..., :3, 3]


def snippets_from_trajectory(poses, snippet_length: int = ATE_SNIPPET_LENGTH, name: str = "poses") -> np.ndarray:
    """Cut a trajectory into its overlapping snippets: ``out[k, j] = inv(P_k) @ P_{k+j}``.

    Args:
        poses: ``(M, 4, 4)`` camera-to-world poses.
    Returns:
        ``(M-N+1, N, 4, 4)`` poses relative to each snippet's first frame.
    """
    P = as_poses(poses, name)
    N = int(snippet_length)
    if N < 2 or len(P) < N:
        raise ValueError(f"{name} has {len(P)} frames; need at least snippet_length={N} (>= 2)")
    S = len(P) - N + 1
    idx = np.arange(S)[:, None] + np.arange(N)[None, :]          # (S, N) frame indices
    return invert(P[:S])[:, None] @ P[idx]                           # (S, N, 4, 4)


def snippets_for_ate(net_snippets, snippet_length: int = ATE_SNIPPET_LENGTH) -> np.ndarray:
    """Predicted ATE snippets from the pose net's own snippets (every window of a sequence, in order).

    A net that sees ``snippet_length`` frames (SfMLearner's set-up) is evaluated on its own output:
    returned unchanged. A net trained on shorter windows (GANVO trains on 3 frames) gives the motion
    between consecutive frames (:func:`trajectory_from_snippets`), which is chained over every
    ``snippet_length``-frame window (:func:`snippets_from_trajectory`).

    Args:
        net_snippets: ``(M-L+1, L, 4, 4)`` from :func:`snippet_poses_from_vectors` (L = net window).
    Returns:
        ``(M-N+1, N, 4, 4)``, N = ``snippet_length``.
    """
    Q = as_array(net_snippets, "net_snippets")
    if Q.ndim != 4 or Q.shape[2:] != (4, 4):
        raise ValueError(f"net_snippets must be (S, L, 4, 4), got shape {Q.shape}")
    if Q.shape[1] == snippet_length:
        return Q
    return snippets_from_trajectory(trajectory_from_snippets(Q), snippet_length, name="trajectory")


def snippet_poses_from_vectors(pose_vecs, rotation: str = "euler") -> np.ndarray:
    """Camera poses of a snippet relative to its first frame, from the pose net's T_tgt_to_src vectors.

    The pose net returns, for a snippet of N frames with the target at the centre ``c = N//2``, one
    6-vector per source in temporal order (all frames but the target): ``T_tgt_to_src``, which maps
    target-camera points into the source camera, i.e. ``inv(P_src) @ P_tgt`` in camera-to-world
    terms. With ``T_j`` for every frame (``T_c = I``), frame j's pose in the first frame's
    coordinates is ``inv(P_0) @ P_j = T_0 @ inv(T_j)``.

    Args:
        pose_vecs: ``(N-1, 6)`` or ``(B, N-1, 6)`` ``[tx, ty, tz, rx, ry, rz]`` (R = Rx Ry Rz).
        rotation: passed to :func:`ganvo_lite.geometry.pose_vec_to_mat`.
    Returns:
        ``(N, 4, 4)`` or ``(B, N, 4, 4)`` float64; element 0 is the identity.
    """
    v = as_array(pose_vecs, "pose_vecs")
    single = v.ndim == 2
    if single:
        v = v[None]
    if v.ndim != 3 or v.shape[2] != 6 or v.shape[1] < 1:
        raise ValueError(f"pose_vecs must be (N-1, 6) or (B, N-1, 6), got shape {as_array(pose_vecs, 'pose_vecs').shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("pose_vecs contains NaN or inf")
    B, S = v.shape[:2]
    N, c = S + 1, (S + 1) // 2
    T_src = pose_vec_to_mat(torch.from_numpy(v.reshape(-1, 6)), rotation=rotation).double().numpy()
    T_src = T_src.reshape(B, S, 4, 4)
    T = np.empty((B, N, 4, 4))
    T[:, :c], T[:, c], T[:, c + 1:] = T_src[:, :c], np.eye(4), T_src[:, c:]
    # The pose net's rotations are exact matrices, but use the general inverse: it costs nothing here.
    poses = T[:, :1] @ np.linalg.inv(T)
    return poses[0] if single else poses


def snippet_positions_from_vectors(pose_vecs, rotation: str = "euler") -> np.ndarray:
    """``(N, 3)`` / ``(B, N, 3)`` camera positions relative to the first frame (see :func:`snippet_poses_from_vectors`)."""
    return snippet_poses_from_vectors(pose_vecs, rotation)[..., :3, 3]


def integrate_relative_poses(rel_poses, first_pose=None) -> np.ndarray:
    """Chain relative motions into a trajectory: ``P_0 = first_pose`` (identity), ``P_{i+1} = P_i @ rel[i]``.

    Args:
        rel_poses: ``(M-1, 4, 4)``; ``rel[i] = inv(P_i) @ P_{i+1}`` is frame i+1's pose in frame i
            (for a pose-net output ``T_tgt_to_src`` with tgt = i+1, src = i this is ``T`` itself; with
            tgt = i, src = i+1 it is ``inv(T)``).
    Returns:
        ``(M, 4, 4)`` camera-to-world poses.
    """
    rel = as_poses(rel_poses, "rel_poses")
    if len(rel) == 0:
        raise ValueError("rel_poses is empty: need at least one (4, 4) motion")
    P = np.empty((len(rel) + 1, 4, 4))
    P[0] = np.eye(4) if first_pose is None else as_poses(as_array(first_pose, "first_pose")[None], "first_pose")[0]
    for i, T in enumerate(rel):
        P[i + 1] = P[i] @ T
    return P


def relative_poses(poses, delta: int = 1) -> np.ndarray:
    """``(M-delta, 4, 4)`` motions ``inv(P_i) @ P_{i+delta}`` (the inverse of :func:`integrate_relative_poses`)."""
    P = as_poses(poses, "poses")
    if not 1 <= delta < len(P):
        raise ValueError(f"delta must be in [1, {len(P) - 1}] for {len(P)} poses, got {delta}")
    return invert(P[:-delta]) @ P[delta:]


def trajectory_from_snippets(snippet_poses) -> np.ndarray:
    """Full trajectory from the overlapping snippets of a sequence (snippet k = frames k..k+N-1).

    Each consecutive motion ``j -> j+1`` is taken from the snippet whose target (centre ``c``) is
    frame j, i.e. snippet ``k = j - c``, which sees the pair right next to its target; the first ``c``
    and last ``c`` motions come from the first and last snippet. The motions are then chained with
    :func:`integrate_relative_poses` (the scale stays arbitrary: align before comparing).

    Args:
        snippet_poses: ``(S, N, 4, 4)`` poses relative to each snippet's first frame
            (:func:`snippet_poses_from_vectors`).
    Returns:
        ``(S + N - 1, 4, 4)`` camera-to-world poses, frame 0 = identity.
    """
    Q = as_array(snippet_poses, "snippet_poses")
    if Q.ndim != 4 or Q.shape[2:] != (4, 4) or Q.shape[1] < 2 or len(Q) < 1:
        raise ValueError(f"snippet_poses must be (S, N, 4, 4) with N >= 2, got shape {Q.shape}")
    S, N = Q.shape[:2]
    c = N // 2
    rel = []
    for j in range(S + N - 2):
        k = min(max(j - c, 0), S - 1)
        a = j - k  # position of frame j inside snippet k
        rel.append(np.linalg.inv(Q[k, a]) @ Q[k, a + 1])
    return integrate_relative_poses(np.stack(rel))


def path_length(poses) -> np.ndarray:
    """``(M,)`` cumulative distance travelled along the positions (devkit ``trajectoryDistances``)."""
    t = as_poses(poses, "poses")[:, :3, 3]
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(t, axis=0), axis=1))])
