"""Pinhole camera, SE(3) transforms, back-projection, projection and the inverse warp (paper eq. 2-3).

Conventions (shared by the whole package, see ``docs/design.md`` section 3):

- Camera frame: x right, y down, z forward (the KITTI camera convention).
- Pixel coordinates ``(u, v)``: ``u`` is the column, ``v`` the row, and the *centre* of pixel
  ``[row, col]`` sits at ``(u, v) = (col, row)``. This is the convention of the KITTI calibration
  files (and OpenCV), so a K read from disk is used as it is.
- Intrinsics ``K (B, 3, 3)`` belong to the resolution of the tensor they travel with.
- Pose vectors ``[tx, ty, tz, rx, ry, rz]`` (translation in metres, angles in radians); the Euler
  rotation is ``R = Rx(rx) @ Ry(ry) @ Rz(rz)`` (the SfMLearner convention). A pose ``T_tgt_to_src``
  maps a point expressed in the target camera frame into the source camera frame:
  ``X_src = R @ X_tgt + t``.

The view synthesis of the paper, step by step (each step is a public function that can be checked):

1. :func:`pixel_grid` -- homogeneous pixel coordinates ``p_t`` of the target view;
2. :func:`depth_to_points` -- ``D_t(p_t) K^-1 p_t``, the target pixels lifted to 3-D;
3. :func:`project` -- ``p_s ~ K T_{t->s} (...)``, their position in the source view (eq. 2);
4. :func:`bilinear_sample` -- the source intensity at ``p_s`` from its 4 neighbours (eq. 3).

:func:`inverse_warp` is exactly these four steps, in this order (:func:`depth_to_points` builds the
grid itself): the teaching version, to be read beside the paper. :func:`inverse_warp_fused` computes
the same warp faster (the matrix products fused so that only one small ``(3 x 3)`` matrix and one
3-vector touch the ``H*W`` points, temporaries updated in place, per-size constants cached); training
uses it. The two are tested equal.
"""
from __future__ import annotations

import functools
import math
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F

__all__ = [
    "MIN_DEPTH",
    "INSIDE_TOLERANCE_PX",
    "pixel_grid",
    "depth_to_points",
    "euler_to_matrix",
    "matrix_to_euler",
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "pose_vec_to_mat",
    "pose_mat_to_vec",
    "invert_pose",
    "compose",
    "project",
    "pixel_to_normalized",
    "bilinear_sample",
    "inverse_warp",
    "inverse_warp_fused",
    "scale_intrinsics",
    "crop_intrinsics",
    "flip_intrinsics",
]

#: Points closer to the (source) camera than this, in metres, count as "behind the camera": their
#: projection is invalid, and the division by z uses this value instead so nothing becomes inf/NaN.
MIN_DEPTH = 1e-3

#: A projected pixel counts as inside the image when all four bilinear neighbours are real pixels,
#: i.e. ``0 <= u <= W-1`` and ``0 <= v <= H-1``, widened by this many pixels so that rounding in
#: float32 does not mark the border pixels of an identity warp invalid (:func:`bilinear_sample` and
#: :func:`inverse_warp` widen both axes by exactly this; :func:`inverse_warp_fused` the longer one, the
#: shorter one by ``INSIDE_TOLERANCE_PX * (n_short - 1) / (n_long - 1)``).
INSIDE_TOLERANCE_PX = 1e-3

ROTATIONS = ("euler", "axis_angle")


# ----------------------------------------------------------------------------------------------
# shape checks
# ----------------------------------------------------------------------------------------------
def _check_tensor(name: str, x, ndim: int | None = None, shape: Sequence[int | None] | None = None,
                  expect: str | None = None) -> None:
    """Raise ValueError naming ``name`` when ``x`` is not a tensor of the expected rank / trailing shape."""
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    ok = True
    if ndim is not None and x.dim() != ndim:
        ok = False
    if ok and shape is not None:
        if x.dim() < len(shape):
            ok = False
        else:
            tail = x.shape[x.dim() - len(shape):]
            ok = all(s is None or s == t for s, t in zip(shape, tail))
    if not ok:
        raise ValueError(f"{name} must have shape {expect}, got {tuple(x.shape)}")


def _check_floating(name: str, x: torch.Tensor) -> None:
    if not x.is_floating_point():
        raise ValueError(f"{name} must be a floating-point tensor, got dtype {x.dtype}")


def _check_intrinsics(name: str, K, batch: int, like: torch.Tensor) -> torch.Tensor:
    """K of shape (B, 3, 3) or (3, 3), returned as (B or 1, 3, 3) in ``like``'s dtype and device."""
    _check_tensor(name, K, shape=(3, 3), expect="(B, 3, 3) or (3, 3)")
    if K.dim() == 2:
        K = K.unsqueeze(0)
    if K.dim() != 3 or K.shape[0] not in (1, batch):
        raise ValueError(f"{name} must have shape ({batch}, 3, 3) or (3, 3), got {tuple(K.shape)}")
    return K.to(dtype=like.dtype, device=like.device)


def _check_pose(name: str, T, batch: int, like: torch.Tensor) -> torch.Tensor:
    """T of shape (B, 4, 4) or (B, 3, 4), returned in ``like``'s dtype and device."""
    _check_tensor(name, T, ndim=3, expect=f"({batch}, 4, 4) or ({batch}, 3, 4)")
    if T.shape[0] != batch or T.shape[1] not in (3, 4) or T.shape[2] != 4:
        raise ValueError(f"{name} must have shape ({batch}, 4, 4) or ({batch}, 3, 4), got {tuple(T.shape)}")
    return T.to(dtype=like.dtype, device=like.device)


# ----------------------------------------------------------------------------------------------
# pixel grid and back-projection
# ----------------------------------------------------------------------------------------------
def pixel_grid(H: int, W: int, dtype: torch.dtype = torch.float32,
               device: torch.device | str | None = None) -> torch.Tensor:
    """Homogeneous pixel coordinates of an ``H x W`` image.

    Args:
        H, W: image height and width (positive ints).
        dtype, device: of the returned tensor.

    Returns:
        ``(3, H, W)``: channel 0 is ``u`` (column index), channel 1 ``v`` (row index), channel 2 is 1.
        A fresh tensor on every call.

    Example:
        >>> g = pixel_grid(2, 3)
        >>> g[:, 1, 2].tolist()  # row 1, column 2
        [2.0, 1.0, 1.0]
    """
    for name, n in (("H", H), ("W", W)):
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ValueError(f"{name} must be a positive int, got {n!r}")
    v, u = torch.meshgrid(torch.arange(H, dtype=dtype, device=device),
                          torch.arange(W, dtype=dtype, device=device), indexing="ij")
    return torch.stack([u, v, torch.ones_like(u)], dim=0)


def depth_to_points(depth: torch.Tensor, K_inv: torch.Tensor) -> torch.Tensor:
    """Back-project a depth map to 3-D points in its camera frame: ``X = D(p) K^-1 p``.

    Args:
        depth: ``(B, 1, H, W)`` depth (z, metres) per pixel.
        K_inv: ``(B, 3, 3)`` (or ``(3, 3)``) inverse intrinsics for this resolution.

    Returns:
        ``(B, 3, H, W)`` points ``(X, Y, Z)`` with ``Z == depth``.

    Example:
        >>> K = torch.tensor([[[100., 0., 2.], [0., 100., 1.], [0., 0., 1.]]])
        >>> X = depth_to_points(torch.full((1, 1, 3, 5), 2.0), torch.linalg.inv(K))
        >>> X[0, :, 1, 4].tolist()  # pixel u=4, v=1 -> x = (4-2)/100*2
        [0.03999999910593033, 0.0, 2.0]
    """
    _check_tensor("depth", depth, ndim=4, shape=(1, None, None), expect="(B, 1, H, W)")
    _check_floating("depth", depth)
    B, _, H, W = depth.shape
    K_inv = _check_intrinsics("K_inv", K_inv, B, depth)
    rays = K_inv @ pixel_grid(H, W, depth.dtype, depth.device).reshape(3, H * W)  # (B or 1, 3, HW)
    return rays.reshape(-1, 3, H, W) * depth                                       # (B, 3, H, W)


# ----------------------------------------------------------------------------------------------
# rotations and rigid transforms
# ----------------------------------------------------------------------------------------------
def euler_to_matrix(angles: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``R = Rx(rx) @ Ry(ry) @ Rz(rz)`` from Euler angles (radians).

    Args:
        angles: ``(*, 3)`` ``[rx, ry, rz]``.

    Returns:
        ``(*, 3, 3)``.

    Example:
        >>> R = euler_to_matrix(torch.tensor([[0., 0., math.pi / 2]]))
        >>> torch.allclose(R[0] @ torch.tensor([1., 0., 0.]), torch.tensor([0., 1., 0.]), atol=1e-6)  # x -> y
        True
    """
    _check_tensor("angles", angles, shape=(3,), expect="(*, 3)")
    _check_floating("angles", angles)
    c, s = torch.cos(angles), torch.sin(angles)
    cx, cy, cz = c.unbind(-1)
    sx, sy, sz = s.unbind(-1)
    # the product Rx @ Ry @ Rz written out (saves two batched 3x3 products)
    rows = [
        cy * cz, -cy * sz, sy,
        cx * sz + sx * sy * cz, cx * cz - sx * sy * sz, -sx * cy,
        sx * sz - cx * sy * cz, sx * cz + cx * sy * sz, cx * cy,
    ]
    return torch.stack(rows, dim=-1).reshape(*angles.shape[:-1], 3, 3)


def matrix_to_euler(R: torch.Tensor) -> torch.Tensor:
    """Euler angles ``[rx, ry, rz]`` with ``R = Rx(rx) @ Ry(ry) @ Rz(rz)`` (inverse of :func:`euler_to_matrix`).

    The returned ``ry`` lies in ``[-pi/2, pi/2]`` and ``rx, rz`` in ``(-pi, pi]``. At gimbal lock
    (``|ry| = pi/2``) only ``rx + rz`` (or ``rx - rz``) is defined; ``rz = 0`` is returned there.

    Args:
        R: ``(*, 3, 3)`` rotation matrices.

    Returns:
        ``(*, 3)``.

    Example:
        >>> a = torch.tensor([[0.1, -0.2, 0.3]])
        >>> matrix_to_euler(euler_to_matrix(a)).allclose(a)
        True
    """
    _check_tensor("R", R, shape=(3, 3), expect="(*, 3, 3)")
    _check_floating("R", R)
    # R[0,2] = sin(ry); R[1,2] = -sin(rx)cos(ry); R[2,2] = cos(rx)cos(ry); R[0,1] = -cos(ry)sin(rz); R[0,0] = cos(ry)cos(rz)
    cos_y = torch.sqrt(R[..., 0, 0] ** 2 + R[..., 0, 1] ** 2)
    ry = torch.atan2(R[..., 0, 2], cos_y)
    locked = cos_y < 1e-6
    rx = torch.where(locked, torch.atan2(R[..., 2, 1], R[..., 1, 1]), torch.atan2(-R[..., 1, 2], R[..., 2, 2]))
    rz = torch.where(locked, torch.zeros_like(ry), torch.atan2(-R[..., 0, 1], R[..., 0, 0]))
    return torch.stack([rx, ry, rz], dim=-1)


def _skew(v: torch.Tensor) -> torch.Tensor:
    """``(*, 3)`` -> ``(*, 3, 3)`` cross-product matrix ``[v]_x`` (``[v]_x @ w == v x w``)."""
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(*v.shape[:-1], 3, 3)


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: rotation by ``|w|`` radians about the axis ``w / |w|``.

    ``R = I + sin(t)/t [w]_x + (1 - cos t)/t^2 [w]_x^2`` with ``t = |w|``; near ``t = 0`` the two
    coefficients use their Taylor series so the value and the gradient stay finite.

    Args:
        axis_angle: ``(*, 3)`` rotation vectors ``w``.

    Returns:
        ``(*, 3, 3)``.

    Example:
        >>> R = axis_angle_to_matrix(torch.tensor([[0., 0., math.pi / 2]]))
        >>> torch.allclose(R[0] @ torch.tensor([1., 0., 0.]), torch.tensor([0., 1., 0.]), atol=1e-6)
        True
    """
    _check_tensor("axis_angle", axis_angle, shape=(3,), expect="(*, 3)")
    _check_floating("axis_angle", axis_angle)
    t2 = (axis_angle * axis_angle).sum(-1, keepdim=True)[..., None]  # (*, 1, 1)
    small = t2 < 1e-8
    t2_safe = torch.where(small, torch.ones_like(t2), t2)  # keeps sqrt and the divisions away from 0
    t = torch.sqrt(t2_safe)
    a = torch.where(small, 1.0 - t2 / 6.0, torch.sin(t) / t)
    b = torch.where(small, 0.5 - t2 / 24.0, (1.0 - torch.cos(t)) / t2_safe)
    S = _skew(axis_angle)
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    return eye + a * S + b * (S @ S)


def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """Rotation vector ``w`` (axis times angle, angle in ``[0, pi]``) of rotation matrices.

    Goes through the unit quaternion, choosing per matrix the numerically largest of its four
    components first (Shepperd's method), so it is accurate near 0 and near pi.

    Args:
        R: ``(*, 3, 3)`` rotation matrices.

    Returns:
        ``(*, 3)``.

    Example:
        >>> w = torch.tensor([[0.3, -0.1, 0.2]])
        >>> matrix_to_axis_angle(axis_angle_to_matrix(w)).allclose(w, atol=1e-6)
        True
    """
    _check_tensor("R", R, shape=(3, 3), expect="(*, 3, 3)")
    _check_floating("R", R)
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r10, r11, r12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    r20, r21, r22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    # 4 * (square of each quaternion component); the largest one is divided by safely
    sq = torch.stack([1 + r00 + r11 + r22, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22, 1 - r00 - r11 + r22], -1)
    big = torch.sqrt(sq.clamp(min=1e-12))  # 2 * |component|, per candidate
    # each row: quaternion (w, x, y, z) * 2 * (that candidate's component), from the off-diagonal sums
    cand = torch.stack([
        torch.stack([sq[..., 0], r21 - r12, r02 - r20, r10 - r01], -1),
        torch.stack([r21 - r12, sq[..., 1], r01 + r10, r02 + r20], -1),
        torch.stack([r02 - r20, r01 + r10, sq[..., 2], r12 + r21], -1),
        torch.stack([r10 - r01, r02 + r20, r12 + r21, sq[..., 3]], -1),
    ], -2) / (2 * big[..., None])                                   # (*, 4, 4)
    best = sq.argmax(-1)[..., None, None].expand(*sq.shape[:-1], 1, 4)
    q = torch.gather(cand, -2, best).squeeze(-2)                      # (*, 4) = (w, x, y, z)
    q = q * torch.where(q[..., :1] < 0, -1.0, 1.0)                    # w >= 0: angle in [0, pi]
    w, xyz = q[..., :1], q[..., 1:]
    n = xyz.norm(dim=-1, keepdim=True)
    small = n < 1e-7
    n_safe = torch.where(small, torch.ones_like(n), n)
    # angle = 2 atan2(n, w); w = angle / n * xyz, with angle / n -> 2 / w for small n
    scale = torch.where(small, 2.0 / w.clamp(min=1e-12), 2.0 * torch.atan2(n, w) / n_safe)
    return xyz * scale


def _rotation_from(rot: torch.Tensor, rotation: str) -> torch.Tensor:
    if rotation == "euler":
        return euler_to_matrix(rot)
    if rotation == "axis_angle":
        return axis_angle_to_matrix(rot)
    raise ValueError(f"rotation must be one of {ROTATIONS}, got {rotation!r}")


def pose_vec_to_mat(vec: torch.Tensor, rotation: str = "euler") -> torch.Tensor:
    """6-DoF pose vectors ``[tx, ty, tz, r1, r2, r3]`` to 4x4 rigid transforms ``[[R, t], [0, 1]]``.

    Args:
        vec: ``(*, 6)``, e.g. ``(B, 6)`` or the pose net's ``(B, N-1, 6)``; translation in metres.
        rotation: ``"euler"`` (``[rx, ry, rz]``, ``R = Rx @ Ry @ Rz``, the default) or
            ``"axis_angle"`` (a rotation vector).

    Returns:
        ``(*, 4, 4)``; for the pose net's output this is ``T_tgt_to_src``.

    Example:
        >>> T = pose_vec_to_mat(torch.tensor([[1., 2., 3., 0., 0., 0.]]))
        >>> T[0, :3, 3].tolist(), T[0, 3].tolist()
        ([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    """
    _check_tensor("vec", vec, shape=(6,), expect="(*, 6)")
    _check_floating("vec", vec)
    R = _rotation_from(vec[..., 3:], rotation)
    t = vec[..., :3, None]
    bottom = torch.zeros(*vec.shape[:-1], 1, 4, dtype=vec.dtype, device=vec.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat([torch.cat([R, t], dim=-1), bottom], dim=-2)


def pose_mat_to_vec(T: torch.Tensor, rotation: str = "euler") -> torch.Tensor:
    """Inverse of :func:`pose_vec_to_mat`: ``(*, 4, 4)`` (or ``(*, 3, 4)``) -> ``(*, 6)`` ``[t, r]``.

    Example:
        >>> v = torch.tensor([[0.5, 0., -1., 0.1, 0.2, -0.3]])
        >>> pose_mat_to_vec(pose_vec_to_mat(v)).allclose(v)
        True
    """
    _check_tensor("T", T, shape=(None, 4), expect="(*, 4, 4) or (*, 3, 4)")
    if T.shape[-2] not in (3, 4):
        raise ValueError(f"T must have shape (*, 4, 4) or (*, 3, 4), got {tuple(T.shape)}")
    _check_floating("T", T)
    R, t = T[..., :3, :3], T[..., :3, 3]
    if rotation == "euler":
        r = matrix_to_euler(R)
    elif rotation == "axis_angle":
        r = matrix_to_axis_angle(R)
    else:
        raise ValueError(f"rotation must be one of {ROTATIONS}, got {rotation!r}")
    return torch.cat([t, r], dim=-1)


def invert_pose(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms: ``[[R, t], [0, 1]]^-1 = [[R^T, -R^T t], [0, 1]]``.

    Uses the rigid structure (no general matrix inverse), so ``invert_pose(T_a_to_b) = T_b_to_a``
    is exact up to rounding.

    Args:
        T: ``(*, 4, 4)``.

    Returns:
        ``(*, 4, 4)``.

    Example:
        >>> T = pose_vec_to_mat(torch.tensor([[1., 0., 0., 0., 0., 0.3]]))
        >>> (T @ invert_pose(T)).allclose(torch.eye(4), atol=1e-6)
        True
    """
    _check_tensor("T", T, shape=(4, 4), expect="(*, 4, 4)")
    _check_floating("T", T)
    Rt = T[..., :3, :3].transpose(-1, -2)
    t_inv = -(Rt @ T[..., :3, 3:])
    out = torch.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3:] = t_inv
    out[..., 3, 3] = 1.0
    return out


def compose(*transforms: torch.Tensor) -> torch.Tensor:
    """Product of rigid transforms, left to right: ``compose(T_b_to_c, T_a_to_b) = T_a_to_c``.

    Args:
        *transforms: two or more ``(*, 4, 4)`` tensors (leading dimensions broadcast).

    Returns:
        ``(*, 4, 4)`` = ``transforms[0] @ transforms[1] @ ...``.

    Example:
        >>> A = pose_vec_to_mat(torch.tensor([[1., 0., 0., 0., 0., 0.]]))
        >>> compose(A, A)[0, 0, 3].item()
        2.0
    """
    if len(transforms) < 2:
        raise ValueError(f"compose needs at least two transforms, got {len(transforms)}")
    for i, T in enumerate(transforms):
        _check_tensor(f"transforms[{i}]", T, shape=(4, 4), expect="(*, 4, 4)")
    out = transforms[0]
    for T in transforms[1:]:
        out = out @ T
    return out


# ----------------------------------------------------------------------------------------------
# projection and sampling
# ----------------------------------------------------------------------------------------------
def project(points: torch.Tensor, K: torch.Tensor, T: torch.Tensor | None = None
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel coordinates of 3-D points seen by a camera: ``p ~ K (R X + t)`` (paper eq. 2).

    Args:
        points: ``(B, 3, H, W)`` points in the frame ``T`` starts from (e.g. from :func:`depth_to_points`).
        K: ``(B, 3, 3)`` (or ``(3, 3)``) intrinsics of the camera the points are projected into.
        T: ``(B, 4, 4)`` (or ``(B, 3, 4)``) transform into that camera's frame, e.g. ``T_tgt_to_src``;
            ``None`` means the points are already in that frame.

    Returns:
        ``pix (B, 2, H, W)``: ``(u, v)`` pixel coordinates (pixel centres at integers). Points with
        ``z < MIN_DEPTH`` are divided by ``MIN_DEPTH`` instead (finite but meaningless values).
        ``z (B, 1, H, W)``: depth of the points in that camera (``<= 0``: behind it).

    Example:
        >>> K = torch.tensor([[[100., 0., 2.], [0., 100., 1.], [0., 0., 1.]]])
        >>> pix, z = project(torch.tensor([0.04, 0., 2.]).reshape(1, 3, 1, 1), K)
        >>> pix.flatten().tolist(), z.item()
        ([4.0, 1.0], 2.0)
    """
    _check_tensor("points", points, ndim=4, shape=(3, None, None), expect="(B, 3, H, W)")
    _check_floating("points", points)
    B, _, H, W = points.shape
    K = _check_intrinsics("K", K, B, points)
    X = points.reshape(B, 3, H * W)
    if T is not None:
        T = _check_pose("T", T, B, points)
        X = T[:, :3, :3] @ X + T[:, :3, 3:]
    p = K @ X                                                  # (B, 3, HW)
    z = p[:, 2:3]
    pix = p[:, :2] / z.clamp(min=MIN_DEPTH)
    return pix.reshape(B, 2, H, W), z.reshape(B, 1, H, W)


def pixel_to_normalized(pix: torch.Tensor, H: int, W: int) -> torch.Tensor:
    """Pixel coordinates ``(B, 2, h, w)`` -> the ``(B, h, w, 2)`` grid of ``F.grid_sample``.

    With ``align_corners=False`` grid_sample puts -1 and +1 at the outer *edges* of the image, so the
    centre of column ``u`` is at ``(2u + 1) / W - 1`` (and likewise for rows); this matches pixel
    centres at integer coordinates and works for ``W = 1``.
    """
    _check_tensor("pix", pix, ndim=4, shape=(2, None, None), expect="(B, 2, h, w)")
    scale = torch.tensor([2.0 / W, 2.0 / H], dtype=pix.dtype, device=pix.device)
    offset = torch.tensor([1.0 / W - 1.0, 1.0 / H - 1.0], dtype=pix.dtype, device=pix.device)
    return pix.permute(0, 2, 3, 1) * scale + offset


def _inside_limits(H: int, W: int) -> tuple[float, float]:
    """Half-widths of the 'inside' box in grid_sample coordinates: ``|x_n| <= lim_x``, ``|y_n| <= lim_y``."""
    tol = 2.0 * INSIDE_TOLERANCE_PX
    return 1.0 - (1.0 - tol) / W, 1.0 - (1.0 - tol) / H


def bilinear_sample(img: torch.Tensor, pix: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample ``img`` at real-valued pixel positions by bilinear interpolation of 4 neighbours (paper eq. 3).

    For ``p = (u, v)`` with ``u0 = floor(u)``, ``v0 = floor(v)``, ``a = u - u0``, ``b = v - v0``:
    ``I(p) = (1-a)(1-b) I[v0, u0] + a(1-b) I[v0, u0+1] + (1-a)b I[v0+1, u0] + ab I[v0+1, u0+1]``;
    the four weights sum to 1, and neighbours outside the image count as 0 (zero padding).

    Args:
        img: ``(B, C, H, W)`` image to sample from.
        pix: ``(B, 2, h, w)`` positions ``(u, v)`` in ``img``'s pixel coordinates.

    Returns:
        ``sampled (B, C, h, w)`` and ``inside (B, 1, h, w)`` (float 0/1): 1 where all four
        neighbours are real pixels (``0 <= u <= W-1``, ``0 <= v <= H-1``, up to
        :data:`INSIDE_TOLERANCE_PX`).

    Example:
        >>> img = torch.arange(6.).reshape(1, 1, 2, 3)
        >>> out, inside = bilinear_sample(img, torch.tensor([0.5, 0.5]).reshape(1, 2, 1, 1))
        >>> round(out.item(), 5), inside.item()  # mean of 0, 1, 3, 4
        (2.0, 1.0)
    """
    _check_tensor("img", img, ndim=4, expect="(B, C, H, W)")
    _check_floating("img", img)
    _check_tensor("pix", pix, ndim=4, shape=(2, None, None), expect="(B, 2, h, w)")
    if pix.shape[0] != img.shape[0]:
        raise ValueError(f"pix must have shape ({img.shape[0]}, 2, h, w) like img's batch, got {tuple(pix.shape)}")
    H, W = img.shape[-2:]
    grid = pixel_to_normalized(pix.to(img.dtype), H, W)
    lim_x, lim_y = _inside_limits(H, W)
    inside = (grid[..., 0].abs() <= lim_x) & (grid[..., 1].abs() <= lim_y)
    # far-away positions (e.g. points behind the camera) are clamped: still fully outside, never huge
    grid = grid.clamp(-2.0, 2.0)
    out = F.grid_sample(img, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out, inside.unsqueeze(1).to(img.dtype)


# ----------------------------------------------------------------------------------------------
# the inverse warp (paper eq. 2-3)
# ----------------------------------------------------------------------------------------------
def _check_warp_args(src_img, tgt_depth, T_tgt_to_src, K) -> tuple[torch.Tensor, torch.Tensor]:
    """Shape/dtype checks shared by both warps; returns ``(T, K)`` cast to ``tgt_depth``'s dtype/device."""
    _check_tensor("src_img", src_img, ndim=4, expect="(B, C, H, W)")
    _check_floating("src_img", src_img)
    _check_tensor("tgt_depth", tgt_depth, ndim=4, shape=(1, None, None), expect="(B, 1, H, W)")
    _check_floating("tgt_depth", tgt_depth)
    B, _, H, W = src_img.shape
    if tgt_depth.shape[0] != B or tgt_depth.shape[2:] != src_img.shape[2:]:
        raise ValueError(f"tgt_depth must have shape ({B}, 1, {H}, {W}) to match src_img, "
                         f"got {tuple(tgt_depth.shape)}")
    T = _check_pose("T_tgt_to_src", T_tgt_to_src, B, tgt_depth)
    K = _check_intrinsics("K", K, B, tgt_depth)
    return T, K


def inverse_warp(src_img: torch.Tensor, tgt_depth: torch.Tensor, T_tgt_to_src: torch.Tensor,
                 K: torch.Tensor, K_inv: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Synthesise the target view from a source image, the target depth and the relative pose.

    The four steps of the paper, literally: for every target pixel ``p_t``

    1. ``X_t = D_t(p_t) K^-1 p_t``        back-project with the target depth (:func:`depth_to_points`);
    2. ``X_s = T_{t->s} X_t``              move the points into the source camera;
    3. ``p_s ~ K X_s``                     project them into the source image (eq. 2; 2 and 3 are :func:`project`);
    4. ``warped(p_t) = I_s(p_s)``          bilinear interpolation of the 4 neighbours (eq. 3, :func:`bilinear_sample`,
       ``grid_sample`` with ``align_corners=False`` and pixel centres at integer coordinates).

    :func:`inverse_warp_fused` returns the same (tested) and is faster; training uses it.

    Args:
        src_img: ``(B, C, H, W)`` source image ``I_s``.
        tgt_depth: ``(B, 1, H, W)`` depth ``D_t`` of the target view in metres.
        T_tgt_to_src: ``(B, 4, 4)`` (or ``(B, 3, 4)``) target-camera to source-camera transform.
        K: ``(B, 3, 3)`` (or ``(3, 3)``) intrinsics for this resolution (same camera for both views).
        K_inv: optional precomputed inverse of ``K``.

    Returns:
        ``warped (B, C, H, W)``: the source resampled into the target view (zero padding outside);
        ``valid (B, 1, H, W)`` float 0/1: 1 where ``p_s`` is inside the source image (all four
        neighbours real, ``-tol <= u <= W-1+tol`` and ``-tol <= v <= H-1+tol`` with
        ``tol =`` :data:`INSIDE_TOLERANCE_PX`) and the point is in front of the source camera
        (``z >= MIN_DEPTH``). Values of ``warped`` where ``valid == 0`` are not meaningful: mask them.
        ``K`` and ``T_tgt_to_src`` are cast to ``tgt_depth``'s dtype and device.

    Example:
        >>> img = torch.rand(2, 3, 8, 10)
        >>> K = torch.tensor([[20., 0., 4.5], [0., 20., 3.5], [0., 0., 1.]])
        >>> warped, valid = inverse_warp(img, torch.ones(2, 1, 8, 10), torch.eye(4).repeat(2, 1, 1), K)
        >>> torch.allclose(warped, img, atol=1e-5), bool(valid.all())
        (True, True)
    """
    T, K = _check_warp_args(src_img, tgt_depth, T_tgt_to_src, K)
    if K_inv is None:
        K_inv = torch.linalg.inv(K)
    X_t = depth_to_points(tgt_depth, K_inv)                  # (B, 3, H, W)  1. D_t(p_t) K^-1 p_t
    p_s, z_s = project(X_t, K, T)                            # (B, 2, H, W)  2.-3. K T_{t->s} X_t, then / z
    warped, inside = bilinear_sample(src_img, p_s)           # (B, C, H, W)  4. 4-neighbour interpolation
    in_front = (z_s >= MIN_DEPTH).to(inside.dtype)           # (B, 1, H, W)
    return warped, inside * in_front


# ----------------------------------------------------------------------------------------------
# the inverse warp, fused (the same result, faster)
# ----------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=32)
def _warp_constants(H: int, W: int, dtype: torch.dtype, device: torch.device
                    ) -> tuple[torch.Tensor, torch.Tensor, float]:
    """Per-size constants of :func:`inverse_warp_fused`: ``N (3, 3)``, ``G (3, W + H)`` and ``thr``.

    ``N`` maps homogeneous pixel coordinates to ``grid_sample``'s ``align_corners=True`` coordinates,
    ``x = 2u / (W-1) - 1`` (so ``0 <= u <= W-1`` is exactly ``|x| <= 1``; likewise ``y``), all three rows
    scaled by ``c = 1 / (2 MIN_DEPTH thr)`` (a common factor: it cancels in ``x / z``). The scaled depth
    ``z' = c z`` then satisfies ``z >= MIN_DEPTH`` exactly when ``0 <= 1/z' <= 2 thr``, so one
    ``max(|x|, |y|, |1/z' - thr|) <= thr`` tests inside and in front together. ``thr = 1 + 2 tol / (n-1)``
    for the longer side ``n`` widens the image by ``tol = INSIDE_TOLERANCE_PX`` pixels along it (and by
    less along the shorter side). A 1-pixel axis uses ``x = u thr / tol`` (inside is ``|u| <= tol``).

    ``G`` holds ``[u; 0; 0]`` for the ``W`` columns and ``[0; v; 1]`` for the ``H`` rows, so that one
    small product ``M @ G`` gives the two factors of ``M @ [u, v, 1]^T = M[:, 0] u + (M[:, 1] v + M[:, 2])``,
    whose outer sum is the projection of every pixel.
    """
    tol = INSIDE_TOLERANCE_PX
    thr = 1.0 + 2.0 * tol / max(max(H, W) - 1, 1)

    def axis(n: int) -> tuple[float, float]:
        return (2.0 / (n - 1), -1.0) if n > 1 else (thr / tol, 0.0)

    (sx, ox), (sy, oy) = axis(W), axis(H)
    c = 1.0 / (2.0 * MIN_DEPTH * thr)
    with torch.inference_mode(False):  # constants first built under inference_mode must serve autograd later
        N = c * torch.tensor([[sx, 0.0, ox], [0.0, sy, oy], [0.0, 0.0, 1.0]], dtype=torch.float64)
        G = torch.zeros(3, W + H, dtype=torch.float64)
        G[0, :W] = torch.arange(W, dtype=torch.float64)
        G[1, W:] = torch.arange(H, dtype=torch.float64)
        G[2, W:] = 1.0
        return N.to(dtype=dtype, device=device), G.to(dtype=dtype, device=device), thr


def _valid_from_scaled(s: torch.Tensor, thr: float) -> torch.Tensor:
    """Validity of :func:`inverse_warp_fused` from ``s = [x, y, 1/z'] (B, 3, H, W)`` in its scaled coordinates.

    ``s`` is overwritten (it is the warp's own buffer when no gradient is needed). Returns ``(B, 1, H, W)``
    float 0/1. On the CPU comparisons, bool ops and bool-to-float conversions are the slow elementwise
    kernels, so the three tests are a single ``amax`` and one in-place comparison (NaN compares false).
    """
    s[:, 2:].sub_(thr)
    return s.abs_().amax(1, keepdim=True).le_(thr)


def inverse_warp_fused(src_img: torch.Tensor, tgt_depth: torch.Tensor, T_tgt_to_src: torch.Tensor,
                       K: torch.Tensor, K_inv: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`inverse_warp` computed faster; the one training calls. Same arguments and returns.

    How it differs from the literal four steps (the result does not, up to rounding -- tested):

    - ``K R K^-1``, ``K t`` and the pixel-to-``grid_sample`` scaling are fused into one 3x3 matrix ``M``
      and one 3-vector ``m`` per batch item (``M = N K R K^-1`` by one LU solve, no separate inverse),
      and ``M @ [u, v, 1]`` is the outer sum of a per-column and a per-row vector, so the per-pixel work
      is one addition, ``(.) * depth + m``, one reciprocal of the depth and the sampling;
    - it samples with ``grid_sample(..., align_corners=True)`` in coordinates ``x = 2u / (W-1) - 1``
      (the same positions as :func:`bilinear_sample`'s ``align_corners=False`` mapping, so the same
      values); a 1-pixel axis gets copies of the edge where the literal warp has zero padding
      (those pixels are invalid in both);
    - validity is one ``amax`` test in the scaled coordinates: inside and in front at once. Its inside
      box is widened by :data:`INSIDE_TOLERANCE_PX` along the *longer* image axis and by
      ``INSIDE_TOLERANCE_PX * (n_short - 1) / (n_long - 1)`` along the shorter one, so ``valid`` can
      differ from :func:`inverse_warp`'s only for ``p_s`` within ``INSIDE_TOLERANCE_PX`` of the border
      of the shorter axis (the documented tolerance band), and at rounding level at ``z = MIN_DEPTH``;
    - without autograd it updates its temporaries in place (fewer multi-MB buffers and page faults);
      the per-size constants ``N`` (``_warp_constants``; not the paper's N frames) and ``G`` (the pixel
      coordinates) are cached per (H, W, dtype, device).

    Example:
        >>> img = torch.rand(2, 3, 8, 10)
        >>> K = torch.tensor([[20., 0., 4.5], [0., 20., 3.5], [0., 0., 1.]])
        >>> warped, valid = inverse_warp_fused(img, torch.ones(2, 1, 8, 10), torch.eye(4).repeat(2, 1, 1), K)
        >>> torch.allclose(warped, img, atol=1e-5), bool(valid.all())
        (True, True)
    """
    T, K = _check_warp_args(src_img, tgt_depth, T_tgt_to_src, K)
    B, _, H, W = src_img.shape

    N, G, thr = _warp_constants(H, W, tgt_depth.dtype, tgt_depth.device)
    P = torch.matmul(N, K) @ T[:, :3, :]                         # (B, 3, 4) = [N K R | N K t]
    if K_inv is None:                                            # (B, 3, 3) M = N K R K^-1:
        M = torch.linalg.solve(K, P[:, :, :3], left=False)       # one LU solve, no separate inverse
    else:
        M = P[:, :, :3] @ _check_intrinsics("K_inv", K_inv, B, tgt_depth)
    m = P[:, :, 3:].unsqueeze(3)                                 # (B, 3, 1, 1) = N K t
    lines = torch.matmul(M, G)                                   # (B, 3, W + H)
    per_col = lines[:, :, :W].unsqueeze(2)                       # (B, 3, 1, W): M[:, 0] u
    per_row = lines[:, :, W:].unsqueeze(3)                       # (B, 3, H, 1): M[:, 1] v + M[:, 2]
    # Without autograd the temporaries are updated in place: fewer fresh multi-MB buffers, which on the
    # CPU also avoids the page faults that such buffers cost (about 130 per call, measured).
    in_place = not (torch.is_grad_enabled()
                    and (tgt_depth.requires_grad or P.requires_grad or src_img.requires_grad))
    # points in the source camera in scaled grid_sample coordinates: depth * (M @ p) + m
    if in_place:
        cam = torch.add(per_col, per_row)                        # (B, 3, H, W)
        cam = torch.addcmul(m, cam, tgt_depth, out=cam)
    else:
        cam = torch.addcmul(m, per_col + per_row, tgt_depth)
    # 1 / z' per pixel, clamped to +-L (L beyond the valid range [0, 2 thr]): finite for every z, exact
    # where z >= MIN_DEPTH, still invalid where it was clamped
    L = 2.0 * thr + 1.0
    if in_place:
        r = cam[:, 2:].reciprocal_().clamp_(-L, L)              # (B, 1, H, W), a view into cam
        xy = cam[:, :2].mul_(r).clamp_(-2.0, 2.0)                # (B, 2, H, W), a view into cam
    else:
        r = cam[:, 2:].reciprocal().clamp(-L, L)
        xy = (cam[:, :2] * r).clamp(-2.0, 2.0)
    # (the clamp to +-2 keeps far-away positions fully outside but never huge)
    # grid_sample reads the (B, H, W, 2) grid through its strides: the permuted view needs no copy
    warped = F.grid_sample(src_img, xy.permute(0, 2, 3, 1).to(src_img.dtype), mode="bilinear",
                           padding_mode="zeros", align_corners=True)
    with torch.no_grad():
        # after the sampling, so that the in-place path may overwrite cam (the grid) here
        valid = _valid_from_scaled(cam if in_place else torch.cat([xy, r], 1), thr)
    return warped, valid.to(src_img.dtype)


# ----------------------------------------------------------------------------------------------
# intrinsics for resized / cropped images
# ----------------------------------------------------------------------------------------------
def _as_tensor_K(K, name: str):
    was_numpy = isinstance(K, np.ndarray)
    Kt = torch.from_numpy(np.asarray(K, dtype=np.float64)) if was_numpy else K
    _check_tensor(name, Kt, shape=(3, 3), expect="(*, 3, 3)")
    _check_floating(name, Kt)
    return Kt, was_numpy


def _per_item(x, like: torch.Tensor) -> torch.Tensor:
    """A scalar or a per-batch ``(*,)`` factor as a tensor broadcastable against ``like[..., 0, 0]``."""
    return torch.as_tensor(x, dtype=like.dtype, device=like.device)


def scale_intrinsics(K, sx, sy):
    """Intrinsics after resizing the image by ``sx`` horizontally and ``sy`` vertically.

    Row 0 of K (``fx``, skew, ``cx``) is multiplied by ``sx`` and row 1 (``fy``, ``cy``) by ``sy``:
    resizing a ``W x H`` image to ``416 x 128`` uses ``sx = 416 / W``, ``sy = 128 / H``. This is
    the convention of the KITTI depth/odometry literature; the exact value for pixel centres under
    ``align_corners=False`` resizing would be ``cx' = (cx + 0.5) sx - 0.5``, a sub-pixel difference.

    Args:
        K: ``(*, 3, 3)`` tensor or numpy array (the same type comes back).
        sx, sy: floats, or tensors of shape ``(*,)`` for per-item factors.

    Returns:
        ``(*, 3, 3)``.

    Example:
        >>> K = torch.tensor([[721.5, 0., 609.6], [0., 721.5, 172.9], [0., 0., 1.]], dtype=torch.float64)
        >>> scale_intrinsics(K, 416 / 1242, 128 / 375).round(decimals=2).tolist()[:2]
        [[241.66, 0.0, 204.18], [0.0, 246.27, 59.02]]
    """
    Kt, was_numpy = _as_tensor_K(K, "K")
    sx, sy = _per_item(sx, Kt), _per_item(sy, Kt)
    out = Kt.clone()
    out[..., 0, :] = Kt[..., 0, :] * sx[..., None]
    out[..., 1, :] = Kt[..., 1, :] * sy[..., None]
    return out.numpy() if was_numpy else out


def crop_intrinsics(K, top, left):
    """Intrinsics after cropping ``top`` rows and ``left`` columns off the image: ``cx -= left``, ``cy -= top``.

    (The crop's height and width do not change K.)

    Args:
        K: ``(*, 3, 3)`` tensor or numpy array (the same type comes back).
        top, left: numbers of pixels removed (floats or ``(*,)`` tensors).

    Returns:
        ``(*, 3, 3)``.

    Example:
        >>> K = torch.tensor([[100., 0., 50.], [0., 100., 40.], [0., 0., 1.]])
        >>> crop_intrinsics(K, top=10, left=5)[:2, 2].tolist()
        [45.0, 30.0]
    """
    Kt, was_numpy = _as_tensor_K(K, "K")
    top, left = _per_item(top, Kt), _per_item(left, Kt)
    out = Kt.clone()
    # the third row of a pinhole K is [0, 0, 1], so shifting the origin subtracts from the last column
    out[..., 0, 2] = Kt[..., 0, 2] - left * Kt[..., 2, 2]
    out[..., 1, 2] = Kt[..., 1, 2] - top * Kt[..., 2, 2]
    return out.numpy() if was_numpy else out


def flip_intrinsics(K, width):
    """Intrinsics after mirroring the image left-right: ``cx -> (W - 1) - cx`` and the skew negated.

    Pixel centres sit at integer coordinates (:func:`pixel_grid`), so column ``u`` of the mirrored image
    is column ``W - 1 - u`` of the original: ``u' = W - 1 - (fx X / Z + cx) = fx (-X) / Z + (W - 1 - cx)``,
    the original camera looking at the world mirrored in its own ``x = 0`` plane. A motion ``T`` of the
    original snippet is ``S T S`` with ``S = diag(-1, 1, 1, 1)`` in the mirrored one (yaw and sideways
    translation change sign).

    Args:
        K: ``(*, 3, 3)`` tensor or numpy array (the same type comes back).
        width: image width W in pixels.

    Returns:
        ``(*, 3, 3)``.

    Example:
        >>> K = torch.tensor([[100., 0., 50.], [0., 100., 40.], [0., 0., 1.]])
        >>> flip_intrinsics(K, width=208)[0, [0, 2]].tolist()
        [100.0, 157.0]
    """
    Kt, was_numpy = _as_tensor_K(K, "K")
    out = Kt.clone()
    out[..., 0, 1] = -Kt[..., 0, 1]
    out[..., 0, 2] = (float(width) - 1.0) * Kt[..., 2, 2] - Kt[..., 0, 2]
    return out.numpy() if was_numpy else out
