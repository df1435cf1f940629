"""Tests of ganvo_lite.geometry, kornia pattern: smoke, batch/shape, hand cases, gradcheck, round trips,
an independent numpy reference, device/dtype, and the ValueErrors of bad inputs.

The numpy reference below (``np_*``) is written from the equations (paper eq. 2-3), with its own Euler
and Rodrigues matrices and an explicit 4-neighbour bilinear interpolation; it shares no code with the
library.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ganvo_lite import geometry as g
from ganvo_lite.data import kitti, splits
from ganvo_lite.fileio import read_png

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
#: both implementations of the warp: every warp test below runs on each (they must agree)
WARPS = {"literal": g.inverse_warp, "fused": g.inverse_warp_fused}
warps = pytest.mark.parametrize("warp", list(WARPS.values()), ids=list(WARPS))
EPS_DEPTH = 1e-3      # the library's MIN_DEPTH, restated: points nearer than this are invalid
TOL_PX = 1e-3         # the library's INSIDE_TOLERANCE_PX, restated


# ----------------------------------------------------------------------------------------------
# independent numpy reference
# ----------------------------------------------------------------------------------------------
def np_rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=np.float64)


def np_ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.float64)


def np_rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64)


def np_euler(rx, ry, rz):
    return np_rx(rx) @ np_ry(ry) @ np_rz(rz)


def np_rodrigues(w):
    """R = cos t I + sin t [k]x + (1 - cos t) k k^T, k the unit axis (a different form from the library's)."""
    w = np.asarray(w, dtype=np.float64)
    t = np.linalg.norm(w)
    if t < 1e-12:
        return np.eye(3)
    k = w / t
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return math.cos(t) * np.eye(3) + math.sin(t) * kx + (1 - math.cos(t)) * np.outer(k, k)


def np_pose(vec, rotation="euler"):
    T = np.eye(4)
    T[:3, :3] = np_euler(*vec[3:]) if rotation == "euler" else np_rodrigues(vec[3:])
    T[:3, 3] = vec[:3]
    return T


def np_bilinear(img, u, v):
    """img (C, H, W); u, v (N,) pixel coordinates -> (C, N), zero outside, explicit 4 neighbours."""
    C, H, W = img.shape
    u0, v0 = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    out = np.zeros((C, u.size))
    for du in (0, 1):
        for dv in (0, 1):
            ui, vi = u0 + du, v0 + dv
            wgt = (1 - np.abs(u - ui)) * (1 - np.abs(v - vi))      # the eq. 3 proximity weights
            ok = (ui >= 0) & (ui < W) & (vi >= 0) & (vi < H)
            vals = np.zeros((C, u.size))
            vals[:, ok] = img[:, vi[ok], ui[ok]]
            out += wgt * vals
    return out


def np_inverse_warp(src, depth, T, K):
    """src (B,C,H,W), depth (B,1,H,W), T (B,4,4), K (B,3,3) numpy float64 -> warped, valid."""
    B, C, H, W = src.shape
    warped = np.zeros_like(src)
    valid = np.zeros((B, 1, H, W))
    vv, uu = np.mgrid[0:H, 0:W]
    p = np.stack([uu.ravel(), vv.ravel(), np.ones(H * W)])              # (3, HW)
    for b in range(B):
        X = np.linalg.inv(K[b]) @ p * depth[b, 0].ravel()               # target camera points
        Xs = T[b, :3, :3] @ X + T[b, :3, 3:4]                           # source camera points
        ps = K[b] @ Xs
        z = ps[2]
        zc = np.maximum(z, EPS_DEPTH)
        u, v = ps[0] / zc, ps[1] / zc
        warped[b] = np_bilinear(src[b], u, v).reshape(C, H, W)
        ok = (u >= -TOL_PX) & (u <= W - 1 + TOL_PX) & (v >= -TOL_PX) & (v <= H - 1 + TOL_PX) & (z >= EPS_DEPTH)
        valid[b, 0] = ok.reshape(H, W)
    return warped, valid


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def make_K(B, H, W, f=None, dtype=torch.float64, device="cpu"):
    f = f if f is not None else 0.9 * W
    K = torch.tensor([[f, 0.0, (W - 1) / 2 + 0.3], [0.0, 1.05 * f, (H - 1) / 2 - 0.2], [0.0, 0.0, 1.0]],
                     dtype=dtype, device=device)
    return K.repeat(B, 1, 1)


def random_problem(B=2, C=3, H=9, W=13, dtype=torch.float64, device="cpu", seed=0, scale=0.05):
    gen = torch.Generator().manual_seed(seed)
    src = torch.rand(B, C, H, W, generator=gen, dtype=dtype)
    depth = 2.0 + 6.0 * torch.rand(B, 1, H, W, generator=gen, dtype=dtype)
    vec = scale * torch.randn(B, 6, generator=gen, dtype=dtype)
    K = make_K(B, H, W, dtype=dtype)
    return src.to(device), depth.to(device), vec.to(device), K.to(device)


def random_rotations(n, seed=0):
    gen = torch.Generator().manual_seed(seed)
    w = torch.randn(n, 3, generator=gen, dtype=torch.float64)
    w = w / w.norm(dim=-1, keepdim=True) * (torch.rand(n, 1, generator=gen, dtype=torch.float64) * 3.0)
    return g.axis_angle_to_matrix(w)


# ----------------------------------------------------------------------------------------------
# smoke and shapes
# ----------------------------------------------------------------------------------------------
@warps
def test_smoke_inverse_warp(warp):
    src, depth, vec, K = random_problem(dtype=torch.float32)
    warped, valid = warp(src, depth, g.pose_vec_to_mat(vec), K)
    assert warped.shape == src.shape and warped.dtype == torch.float32
    assert valid.shape == (2, 1, 9, 13) and valid.dtype == torch.float32
    assert set(valid.unique().tolist()) <= {0.0, 1.0}
    assert torch.isfinite(warped).all()


@warps
@pytest.mark.parametrize("B,C,H,W", [(1, 1, 1, 1), (1, 3, 4, 7), (3, 2, 6, 5), (5, 3, 8, 8)])
def test_shapes_any_batch_and_size(B, C, H, W, warp):
    src, depth, vec, K = random_problem(B, C, H, W)
    T = g.pose_vec_to_mat(vec)
    warped, valid = warp(src, depth, T, K)
    assert warped.shape == (B, C, H, W) and valid.shape == (B, 1, H, W)
    assert g.pixel_grid(H, W).shape == (3, H, W)
    pts = g.depth_to_points(depth, torch.linalg.inv(K))
    assert pts.shape == (B, 3, H, W)
    pix, z = g.project(pts, K, T)
    assert pix.shape == (B, 2, H, W) and z.shape == (B, 1, H, W)
    out, inside = g.bilinear_sample(src, pix)
    assert out.shape == (B, C, H, W) and inside.shape == (B, 1, H, W)


@warps
def test_batch_items_are_independent(warp):
    src, depth, vec, K = random_problem(B=3)
    T = g.pose_vec_to_mat(vec)
    warped, valid = warp(src, depth, T, K)
    for b in range(3):
        wb, vb = warp(src[b:b + 1], depth[b:b + 1], T[b:b + 1], K[b:b + 1])
        torch.testing.assert_close(wb, warped[b:b + 1], rtol=0, atol=1e-12)
        torch.testing.assert_close(vb, valid[b:b + 1])


def test_pose_functions_accept_leading_dims():
    vec = 0.1 * torch.randn(2, 4, 6, dtype=torch.float64)   # the pose net's (B, N-1, 6)
    T = g.pose_vec_to_mat(vec)
    assert T.shape == (2, 4, 4, 4)
    torch.testing.assert_close(T[1, 2], g.pose_vec_to_mat(vec[1, 2:3])[0])
    assert g.pose_mat_to_vec(T).shape == (2, 4, 6)
    assert g.invert_pose(T).shape == (2, 4, 4, 4)
    assert g.euler_to_matrix(torch.zeros(5, 3)).shape == (5, 3, 3)


@warps
def test_shared_K_of_shape_3x3_broadcasts(warp):
    src, depth, vec, K = random_problem(B=2)
    T = g.pose_vec_to_mat(vec)
    a = warp(src, depth, T, K[0])
    b = warp(src, depth, T, K)
    torch.testing.assert_close(a[0], b[0])
    torch.testing.assert_close(a[1], b[1])


# ----------------------------------------------------------------------------------------------
# hand cases
# ----------------------------------------------------------------------------------------------
def test_pixel_grid_values():
    grid = g.pixel_grid(2, 3, dtype=torch.float64)
    expected_u = [[0, 1, 2], [0, 1, 2]]
    expected_v = [[0, 0, 0], [1, 1, 1]]
    assert grid[0].tolist() == expected_u and grid[1].tolist() == expected_v
    assert (grid[2] == 1).all()


def test_depth_to_points_hand_case():
    K = torch.tensor([[[100.0, 0.0, 2.0], [0.0, 50.0, 1.0], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    depth = torch.full((1, 1, 3, 5), 4.0, dtype=torch.float64)
    X = g.depth_to_points(depth, torch.linalg.inv(K))
    # pixel u=4, v=0: x = (4 - 2) / 100 * 4 = 0.08, y = (0 - 1) / 50 * 4 = -0.08, z = 4
    torch.testing.assert_close(X[0, :, 0, 4], torch.tensor([0.08, -0.08, 4.0], dtype=torch.float64))
    assert (X[:, 2] == 4.0).all()


def test_project_inverts_back_projection():
    _, depth, _, K = random_problem(B=2, H=6, W=7)
    pix, z = g.project(g.depth_to_points(depth, torch.linalg.inv(K)), K)
    grid = g.pixel_grid(6, 7, dtype=torch.float64)[:2].expand(2, 2, 6, 7)
    torch.testing.assert_close(pix, grid, rtol=0, atol=1e-10)
    torch.testing.assert_close(z, depth)


def test_bilinear_sample_hand_cases():
    img = torch.tensor([[[[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]]], dtype=torch.float64)   # (1, 1, 2, 3)
    pts = torch.tensor([[0.5, 0.5], [1.25, 0.0], [2.0, 1.0], [0.0, 0.75], [-1.0, 0.0], [2.5, 0.5]],
                       dtype=torch.float64)
    pix = pts.t().reshape(1, 2, 1, 6)
    out, inside = g.bilinear_sample(img, pix)
    expected = [2.0,                      # mean of the 4 neighbours 0, 1, 3, 4
                0.75 * 1.0 + 0.25 * 2.0,  # between columns 1 and 2 of row 0
                5.0,                      # exactly the last pixel
                0.25 * 0.0 + 0.75 * 3.0,  # between rows 0 and 1 of column 0
                0.0,                      # a whole pixel left of the image: only zero padding
                0.5 * (2.0 + 5.0) * 0.5]  # half a pixel right of the last column: half zero padding
    torch.testing.assert_close(out.flatten(), torch.tensor(expected, dtype=torch.float64))
    assert inside.flatten().tolist() == [1.0, 1.0, 1.0, 1.0, 0.0, 0.0]


@warps
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_identity_pose_reproduces_image(dtype, warp):
    src, depth, _, K = random_problem(B=2, H=10, W=16, dtype=dtype)
    T = torch.eye(4, dtype=dtype).repeat(2, 1, 1)
    warped, valid = warp(src, depth, T, K)
    torch.testing.assert_close(warped, src, rtol=0, atol=1e-4 if dtype == torch.float32 else 1e-10)
    assert (valid == 1).all()   # border pixels included: they land exactly on the border


@warps
def test_x_translation_of_a_fronto_parallel_plane_shifts_by_fx_t_over_z(warp):
    """T_tgt_to_src = [I | (t, 0, 0)] maps X_tgt to X_src = X_tgt + t, so u_s = u_t + fx t / Z:
    warped(u) = src(u + fx t / Z) -- the source content moves LEFT by fx t / Z pixels."""
    H, W, Z, fx, t = 6, 20, 4.0, 200.0, 0.06            # shift = 200 * 0.06 / 4 = 3 px
    shift = 3
    src = torch.rand(1, 2, H, W, dtype=torch.float64)
    K = torch.tensor([[[fx, 0.0, 9.3], [0.0, fx, 2.6], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    T = torch.eye(4, dtype=torch.float64)[None].clone()
    T[0, 0, 3] = t
    warped, valid = warp(src, torch.full((1, 1, H, W), Z, dtype=torch.float64), T, K)
    torch.testing.assert_close(warped[..., :W - shift], src[..., shift:], rtol=0, atol=1e-10)
    assert (valid[..., :W - shift] == 1).all() and (valid[..., W - shift:] == 0).all()


@warps
def test_relative_pose_from_world_poses_has_the_right_sign(warp):
    """Render a textured plane from two cameras; warping the source with inv(T_w_src) @ T_w_tgt gives the target.

    Plane z = Z (world), texture f(X) = 0.5 + 0.4 sin(0.7 X); target camera at the origin, source camera
    moved b metres along +x. Each image is rendered analytically, no warping involved.
    """
    H, W, Z, fx, cx, cy, b = 4, 40, 5.0, 50.0, 19.5, 1.5, 0.3
    K = torch.tensor([[[fx, 0.0, cx], [0.0, fx, cy], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    u = torch.arange(W, dtype=torch.float64)

    def render(cam_x):
        X_world = (u - cx) * Z / fx + cam_x                 # what pixel column u sees on the plane
        return (0.5 + 0.4 * torch.sin(0.7 * X_world)).expand(1, 1, H, W)

    T_w_tgt = torch.eye(4, dtype=torch.float64)[None]
    T_w_src = torch.eye(4, dtype=torch.float64)[None].clone()
    T_w_src[0, 0, 3] = b
    T_tgt_to_src = torch.linalg.inv(T_w_src) @ T_w_tgt
    warped, valid = warp(render(b), torch.full((1, 1, H, W), Z, dtype=torch.float64), T_tgt_to_src, K)
    m = valid.bool().expand_as(warped)
    assert m.sum() > 0.8 * m.numel()
    # the image is the texture sampled every 0.1 m; linear interpolation error of 0.4 sin(0.7 X) is < 1e-3
    assert (warped[m] - render(0.0)[m]).abs().max() < 2e-3
    # and the wrong sign is clearly wrong
    wrong, valid_w = warp(render(b), torch.full((1, 1, H, W), Z, dtype=torch.float64),
                                    torch.linalg.inv(T_tgt_to_src), K)
    mw = valid_w.bool()
    assert (wrong[mw] - render(0.0)[mw]).abs().mean() > 0.05


def test_rotation_about_optical_axis_rotates_pixels_about_principal_point():
    H, W, f, cx, cy, theta = 7, 11, 30.0, 4.7, 3.2, 0.3
    K = torch.tensor([[[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    T = g.pose_vec_to_mat(torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, theta]], dtype=torch.float64))
    depth = 1.0 + torch.rand(1, 1, H, W, dtype=torch.float64)   # any depth: a pure rotation ignores it
    pix, z = g.project(g.depth_to_points(depth, torch.linalg.inv(K)), K, T)
    vv, uu = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64),
                            indexing="ij")
    c, s = math.cos(theta), math.sin(theta)
    u_exp = cx + c * (uu - cx) - s * (vv - cy)
    v_exp = cy + s * (uu - cx) + c * (vv - cy)
    torch.testing.assert_close(pix[0, 0], u_exp, rtol=0, atol=1e-10)
    torch.testing.assert_close(pix[0, 1], v_exp, rtol=0, atol=1e-10)
    torch.testing.assert_close(z, depth)


@warps
def test_quarter_turn_about_optical_axis_is_rot90(warp):
    n = 9
    c = (n - 1) / 2
    K = torch.tensor([[[20.0, 0.0, c], [0.0, 20.0, c], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    T = g.pose_vec_to_mat(torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2]], dtype=torch.float64))
    src = torch.rand(1, 3, n, n, dtype=torch.float64)
    warped, valid = warp(src, torch.full((1, 1, n, n), 3.0, dtype=torch.float64), T, K)
    # u_s = W-1-v, v_s = u: warped[v, u] = src[u, W-1-v], which is numpy's counter-clockwise rot90
    expected = torch.empty_like(src)
    for v in range(n):
        for u in range(n):
            expected[..., v, u] = src[..., u, n - 1 - v]
    torch.testing.assert_close(warped, expected, rtol=0, atol=1e-10)
    torch.testing.assert_close(warped, torch.rot90(src, 1, dims=(2, 3)), rtol=0, atol=1e-10)
    assert (valid == 1).all()


@warps
def test_points_behind_the_source_camera_are_invalid(warp):
    H, W = 5, 6
    K = make_K(1, H, W)
    T = torch.eye(4, dtype=torch.float64)[None].clone()
    T[0, 2, 3] = -3.0                                   # source camera 3 m in front of the target one
    depth = torch.full((1, 1, H, W), 2.0, dtype=torch.float64)
    depth[..., :2, :] = 5.0                            # these rows stay in front of the source camera
    warped, valid = warp(torch.rand(1, 1, H, W, dtype=torch.float64), depth, T, K)
    _, z = g.project(g.depth_to_points(depth, torch.linalg.inv(K)), K, T)
    assert (z[..., 2:, :] < 0).all() and (valid[..., 2:, :] == 0).all()
    assert torch.isfinite(warped).all()


def test_intrinsics_for_resize_to_128x416():
    K = torch.tensor([[721.5377, 0.0, 609.5593], [0.0, 721.5377, 172.854], [0.0, 0.0, 1.0]], dtype=torch.float64)
    Ks = g.scale_intrinsics(K, 416 / 1242, 128 / 375)
    expected = torch.tensor([[721.5377 * 416 / 1242, 0.0, 609.5593 * 416 / 1242],
                             [0.0, 721.5377 * 128 / 375, 172.854 * 128 / 375], [0.0, 0.0, 1.0]], dtype=torch.float64)
    torch.testing.assert_close(Ks, expected)
    # a 3-D point lands at (u sx, v sy) in the resized image (the convention: pixel coordinates scale)
    X = torch.tensor([1.5, -0.7, 12.0], dtype=torch.float64)
    p, ps = K @ X, Ks @ X
    torch.testing.assert_close(ps[:2] / ps[2], (p[:2] / p[2]) * torch.tensor([416 / 1242, 128 / 375],
                                                                             dtype=torch.float64))
    # numpy in, numpy out; per-batch factors
    Kn = g.scale_intrinsics(K.numpy(), 0.5, 2.0)
    assert isinstance(Kn, np.ndarray) and np.allclose(Kn[0], [360.76885, 0.0, 304.77965])
    Kb = g.scale_intrinsics(K.repeat(2, 1, 1), torch.tensor([1.0, 0.5]), torch.tensor([1.0, 0.25]))
    torch.testing.assert_close(Kb[1, 1, 1], torch.tensor(721.5377 / 4, dtype=torch.float64))
    torch.testing.assert_close(Kb[0], K)


def test_intrinsics_for_crop():
    K = torch.tensor([[500.0, 0.0, 320.0], [0.0, 480.0, 240.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    Kc = g.crop_intrinsics(K, top=40, left=25)
    X = torch.tensor([0.3, 0.2, 4.0], dtype=torch.float64)
    p, pc = K @ X, Kc @ X
    torch.testing.assert_close(pc[:2] / pc[2], p[:2] / p[2] - torch.tensor([25.0, 40.0], dtype=torch.float64))
    assert Kc[0, 0] == 500.0 and Kc[1, 1] == 480.0 and Kc[0, 2] == 295.0 and Kc[1, 2] == 200.0
    assert isinstance(g.crop_intrinsics(K.numpy(), 1, 2), np.ndarray)


# ----------------------------------------------------------------------------------------------
# rotations, rigid transforms, round trips
# ----------------------------------------------------------------------------------------------
def test_euler_matches_numpy_rx_ry_rz_product():
    gen = torch.Generator().manual_seed(1)
    angles = (torch.rand(20, 3, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi
    R = g.euler_to_matrix(angles)
    for a, Ri in zip(angles.tolist(), R):
        np.testing.assert_allclose(Ri.numpy(), np_euler(*a), atol=1e-12)


def test_single_axis_euler_rotations_are_right_handed():
    q = math.pi / 2
    ex, ey, ez = torch.eye(3, dtype=torch.float64)
    Rz = g.euler_to_matrix(torch.tensor([0.0, 0.0, q], dtype=torch.float64))
    Rx = g.euler_to_matrix(torch.tensor([q, 0.0, 0.0], dtype=torch.float64))
    Ry = g.euler_to_matrix(torch.tensor([0.0, q, 0.0], dtype=torch.float64))
    torch.testing.assert_close(Rz @ ex, ey)     # z: x -> y
    torch.testing.assert_close(Rx @ ey, ez)     # x: y -> z
    torch.testing.assert_close(Ry @ ez, ex)     # y: z -> x


def test_axis_angle_matches_numpy_rodrigues():
    gen = torch.Generator().manual_seed(2)
    w = torch.randn(20, 3, generator=gen, dtype=torch.float64) * 1.2
    w[0] = 0.0
    w[1] = torch.tensor([1e-9, -2e-9, 0.5e-9])
    R = g.axis_angle_to_matrix(w)
    for wi, Ri in zip(w.numpy(), R):
        np.testing.assert_allclose(Ri.numpy(), np_rodrigues(wi), atol=1e-12)


def test_rotations_are_orthonormal():
    for R in (g.euler_to_matrix(torch.randn(10, 3, dtype=torch.float64)),
              g.axis_angle_to_matrix(torch.randn(10, 3, dtype=torch.float64))):
        torch.testing.assert_close(R @ R.transpose(-1, -2), torch.eye(3, dtype=torch.float64).expand(10, 3, 3))
        torch.testing.assert_close(torch.linalg.det(R), torch.ones(10, dtype=torch.float64))


def test_euler_round_trip():
    gen = torch.Generator().manual_seed(3)
    n = 200
    rx = (torch.rand(n, generator=gen, dtype=torch.float64) * 2 - 1) * (math.pi - 1e-3)
    ry = (torch.rand(n, generator=gen, dtype=torch.float64) * 2 - 1) * (math.pi / 2 - 1e-3)
    rz = (torch.rand(n, generator=gen, dtype=torch.float64) * 2 - 1) * (math.pi - 1e-3)
    angles = torch.stack([rx, ry, rz], -1)
    torch.testing.assert_close(g.matrix_to_euler(g.euler_to_matrix(angles)), angles, rtol=0, atol=1e-9)
    # matrix -> angles -> matrix for arbitrary rotations, gimbal lock included
    R = random_rotations(50)
    R = torch.cat([R, g.euler_to_matrix(torch.tensor([[0.4, math.pi / 2, -0.3], [-1.0, -math.pi / 2, 0.2]],
                                                     dtype=torch.float64))])
    torch.testing.assert_close(g.euler_to_matrix(g.matrix_to_euler(R)), R, rtol=0, atol=1e-7)


def test_axis_angle_round_trip_small_generic_and_near_pi():
    gen = torch.Generator().manual_seed(4)
    axis = torch.randn(60, 3, generator=gen, dtype=torch.float64)
    axis = axis / axis.norm(dim=-1, keepdim=True)
    angle = torch.cat([torch.tensor([0.0, 1e-10, 1e-6, 1e-3]),
                       torch.rand(50, generator=gen, dtype=torch.float64) * 3.1,
                       torch.tensor([math.pi - 1e-3, math.pi - 1e-6, 3.0, 2.5, 1.0, 0.5])])
    w = axis * angle[:, None]
    torch.testing.assert_close(g.matrix_to_axis_angle(g.axis_angle_to_matrix(w)), w, rtol=0, atol=1e-8)
    # exactly pi: the axis sign is arbitrary, the matrix is not
    w_pi = axis[:3] * math.pi
    R_pi = g.axis_angle_to_matrix(w_pi)
    torch.testing.assert_close(g.axis_angle_to_matrix(g.matrix_to_axis_angle(R_pi)), R_pi, rtol=0, atol=1e-10)


def test_axis_angle_gradient_is_finite_at_zero():
    w = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    g.axis_angle_to_matrix(w).sum().backward()
    assert torch.isfinite(w.grad).all()
    # d R / d w at 0 is the skew matrix: R ~ I + [w]_x
    w0 = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    J = torch.autograd.functional.jacobian(g.axis_angle_to_matrix, w0)
    expected = torch.zeros(3, 3, 3, dtype=torch.float64)
    expected[2, 1, 0], expected[1, 2, 0] = 1.0, -1.0
    expected[0, 2, 1], expected[2, 0, 1] = 1.0, -1.0
    expected[1, 0, 2], expected[0, 1, 2] = 1.0, -1.0
    torch.testing.assert_close(J, expected)


@pytest.mark.parametrize("rotation", ["euler", "axis_angle"])
def test_pose_vec_round_trip_and_numpy_reference(rotation):
    gen = torch.Generator().manual_seed(5)
    vec = torch.randn(30, 6, generator=gen, dtype=torch.float64) * 0.7
    T = g.pose_vec_to_mat(vec, rotation=rotation)
    for v, Ti in zip(vec.numpy(), T):
        np.testing.assert_allclose(Ti.numpy(), np_pose(v, rotation), atol=1e-12)
    torch.testing.assert_close(g.pose_mat_to_vec(T, rotation=rotation), vec, rtol=0, atol=1e-9)
    torch.testing.assert_close(g.pose_mat_to_vec(T[:, :3], rotation=rotation), vec, rtol=0, atol=1e-9)


def test_invert_and_compose():
    gen = torch.Generator().manual_seed(6)
    A, B_, C = (g.pose_vec_to_mat(torch.randn(4, 6, generator=gen, dtype=torch.float64)) for _ in range(3))
    eye = torch.eye(4, dtype=torch.float64).expand(4, 4, 4)
    torch.testing.assert_close(A @ g.invert_pose(A), eye)
    torch.testing.assert_close(g.invert_pose(A) @ A, eye)
    torch.testing.assert_close(g.invert_pose(A), torch.linalg.inv(A))
    torch.testing.assert_close(g.compose(g.compose(A, B_), C), g.compose(A, g.compose(B_, C)))
    torch.testing.assert_close(g.compose(A, B_, C), A @ B_ @ C)
    # compose(T_b_to_c, T_a_to_b) = T_a_to_c: applying it equals applying both in turn
    X = torch.cat([torch.randn(4, 3, 1, generator=gen, dtype=torch.float64), torch.ones(4, 1, 1,
                                                                                        dtype=torch.float64)], 1)
    torch.testing.assert_close(g.compose(B_, A) @ X, B_ @ (A @ X))
    torch.testing.assert_close(g.invert_pose(g.compose(A, B_)), g.compose(g.invert_pose(B_), g.invert_pose(A)))


# ----------------------------------------------------------------------------------------------
# numpy reference on random inputs
# ----------------------------------------------------------------------------------------------
@warps
@pytest.mark.parametrize("seed,scale", [(0, 0.03), (1, 0.08), (2, 0.15)])
def test_inverse_warp_matches_numpy_reference(seed, scale, warp):
    src, depth, vec, K = random_problem(B=3, C=2, H=11, W=17, seed=seed, scale=scale)
    T = g.pose_vec_to_mat(vec)
    warped, valid = warp(src, depth, T, K)
    w_ref, v_ref = np_inverse_warp(src.numpy(), depth.numpy(), T.numpy(), K.numpy())
    np.testing.assert_allclose(warped.numpy(), w_ref, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(valid.numpy(), v_ref)
    assert 0.2 < v_ref.mean() < 1           # not trivial: most pixels valid, some not
    # float32 agrees to float32 precision
    w32, v32 = warp(src.float(), depth.float(), T.float(), K.float())
    np.testing.assert_allclose(w32.numpy(), w_ref, rtol=0, atol=1e-3)
    assert (v32.numpy() != v_ref).mean() < 0.01


@warps
def test_large_motion_with_points_behind_camera_matches_numpy_reference(warp):
    src, depth, _, K = random_problem(B=2, C=1, H=8, W=10, seed=7)
    vec = torch.tensor([[0.5, -0.2, -4.0, 0.1, 1.2, -0.3], [0.0, 0.0, 0.0, 0.0, 2.0, 0.0]], dtype=torch.float64)
    T = g.pose_vec_to_mat(vec)
    warped, valid = warp(src, depth, T, K)
    w_ref, v_ref = np_inverse_warp(src.numpy(), depth.numpy(), T.numpy(), K.numpy())
    np.testing.assert_array_equal(valid.numpy(), v_ref)
    m = v_ref.astype(bool).repeat(1, axis=1)
    np.testing.assert_allclose(warped.numpy()[m], w_ref[m], rtol=0, atol=1e-10)
    assert v_ref.mean() < 0.5


@warps
def test_autograd_path_gives_the_same_result(warp):
    # inverse_warp updates its temporaries in place when no gradient is needed: both paths must agree
    src, depth, vec, K = random_problem(B=2, H=9, W=11, scale=0.1)
    T = g.pose_vec_to_mat(vec)
    with torch.no_grad():
        w0, v0 = warp(src, depth, T, K)
    for needs_grad in ("depth", "pose"):
        d = depth.clone().requires_grad_(needs_grad == "depth")
        Tg = T.clone().requires_grad_(needs_grad == "pose")
        w1, v1 = warp(src, d, Tg, K)
        assert w1.requires_grad
        torch.testing.assert_close(w1.detach(), w0, rtol=0, atol=1e-12)
        torch.testing.assert_close(v1, v0)


@warps
def test_inverse_warp_equals_its_composed_steps(warp):
    src, depth, vec, K = random_problem(B=2, H=7, W=9, scale=0.3)
    T = g.pose_vec_to_mat(vec)
    warped, valid = warp(src, depth, T, K)
    pix, z = g.project(g.depth_to_points(depth, torch.linalg.inv(K)), K, T)
    w2, inside = g.bilinear_sample(src, pix)
    torch.testing.assert_close(warped, w2, rtol=0, atol=1e-10)
    torch.testing.assert_close(valid, inside * (z >= EPS_DEPTH))


def test_bilinear_sample_matches_numpy_on_random_positions():
    gen = torch.Generator().manual_seed(8)
    img = torch.rand(2, 3, 6, 9, generator=gen, dtype=torch.float64)
    pix = torch.stack([torch.rand(2, 4, 5, generator=gen, dtype=torch.float64) * 11 - 1,
                       torch.rand(2, 4, 5, generator=gen, dtype=torch.float64) * 8 - 1], 1)   # (2, 2, 4, 5)
    out, inside = g.bilinear_sample(img, pix)
    for b in range(2):
        u, v = pix[b, 0].flatten().numpy(), pix[b, 1].flatten().numpy()
        ref = np_bilinear(img[b].numpy(), u, v).reshape(3, 4, 5)
        np.testing.assert_allclose(out[b].numpy(), ref, rtol=0, atol=1e-12)
        ok = (u >= -TOL_PX) & (u <= 8 + TOL_PX) & (v >= -TOL_PX) & (v <= 5 + TOL_PX)
        np.testing.assert_array_equal(inside[b, 0].flatten().numpy(), ok)


# ----------------------------------------------------------------------------------------------
# gradients
# ----------------------------------------------------------------------------------------------
@warps
@pytest.mark.parametrize("rotation", ["euler", "axis_angle"])
def test_gradcheck_inverse_warp_wrt_depth_and_pose(rotation, warp):
    src, depth, vec, K = random_problem(B=2, C=2, H=4, W=5, seed=9, scale=0.1)
    depth.requires_grad_(True)
    vec.requires_grad_(True)

    def fn(d, v):
        return warp(src, d, g.pose_vec_to_mat(v, rotation=rotation), K)[0]

    assert torch.autograd.gradcheck(fn, (depth, vec), eps=1e-6, atol=1e-6)


@warps
def test_gradients_flow_in_float32_under_no_grad_warmup(warp):
    # the cached pixel grid built under inference mode must not break a later autograd call
    src, depth, vec, K = random_problem(B=1, H=5, W=8, dtype=torch.float32, seed=10)
    with torch.inference_mode():
        warp(src, depth, g.pose_vec_to_mat(vec), K)
    vec.requires_grad_(True)
    depth.requires_grad_(True)
    warped, valid = warp(src, depth, g.pose_vec_to_mat(vec), K)
    (warped * valid).sum().backward()
    assert torch.isfinite(vec.grad).all() and vec.grad.abs().sum() > 0
    assert torch.isfinite(depth.grad).all()


# ----------------------------------------------------------------------------------------------
# devices and dtypes
# ----------------------------------------------------------------------------------------------
@warps
@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_device_and_dtype(device, dtype, warp):
    src, depth, vec, K = random_problem(B=2, H=12, W=20, seed=11)
    T = g.pose_vec_to_mat(vec)
    w_ref, v_ref = warp(src, depth, T, K)   # float64 on the CPU
    args = [x.to(device=device, dtype=dtype) for x in (src, depth, T, K)]
    warped, valid = warp(*args)
    assert warped.device.type == device and warped.dtype == dtype and valid.dtype == dtype
    atol = 1e-3 if dtype == torch.float32 else 1e-9
    torch.testing.assert_close(warped.cpu().double(), w_ref, rtol=0, atol=atol)
    assert (valid.cpu().double() != v_ref).float().mean() < 0.01
    # K and T in another dtype are cast to the depth's
    warped2, _ = warp(args[0], args[1], T.to(device), K.float().to(device))
    assert warped2.dtype == dtype
    Tm = g.pose_vec_to_mat(vec.to(device=device, dtype=dtype), rotation="axis_angle")
    assert Tm.device.type == device and Tm.dtype == dtype
    assert g.pixel_grid(3, 4, dtype=dtype, device=device).device.type == device


# ----------------------------------------------------------------------------------------------
# bad inputs
# ----------------------------------------------------------------------------------------------
@warps
def test_inverse_warp_bad_shapes_name_the_argument(warp):
    src, depth, vec, K = random_problem(B=2, H=5, W=6)
    T = g.pose_vec_to_mat(vec)
    with pytest.raises(ValueError, match=r"tgt_depth.*\(2, 5, 6\)"):
        warp(src, depth[:, 0], T, K)
    with pytest.raises(ValueError, match=r"tgt_depth.*\(2, 1, 5, 5\)"):
        warp(src, depth[..., :5], T, K)
    with pytest.raises(ValueError, match=r"tgt_depth.*\(1, 1, 5, 6\)"):
        warp(src, depth[:1], T, K)
    with pytest.raises(ValueError, match=r"src_img.*\(3, 5, 6\)"):
        warp(src[0], depth, T, K)
    with pytest.raises(ValueError, match=r"T_tgt_to_src.*\(2, 3, 3\)"):
        warp(src, depth, T[:, :3, :3], K)
    with pytest.raises(ValueError, match=r"T_tgt_to_src.*\(1, 4, 4\)"):
        warp(src, depth, T[:1], K)
    with pytest.raises(ValueError, match=r"K.*\(2, 4, 4\)"):
        warp(src, depth, T, T)
    with pytest.raises(ValueError, match=r"K.*\(3, 3, 3\)"):
        warp(src, depth, T, K.repeat(2, 1, 1)[:3])
    with pytest.raises(ValueError, match=r"tgt_depth.*floating"):
        warp(src, depth.long(), T, K)
    with pytest.raises(ValueError, match=r"src_img.*Tensor"):
        warp(src.numpy(), depth, T, K)


def test_other_functions_bad_shapes_name_the_argument():
    with pytest.raises(ValueError, match=r"vec.*\(2, 5\)"):
        g.pose_vec_to_mat(torch.zeros(2, 5))
    with pytest.raises(ValueError, match=r"rotation.*'quaternion'"):
        g.pose_vec_to_mat(torch.zeros(2, 6), rotation="quaternion")
    with pytest.raises(ValueError, match=r"rotation"):
        g.pose_mat_to_vec(torch.eye(4)[None], rotation="quat")
    with pytest.raises(ValueError, match=r"T.*\(2, 4, 3\)"):
        g.pose_mat_to_vec(torch.zeros(2, 4, 3))
    with pytest.raises(ValueError, match=r"angles.*\(4,\)"):
        g.euler_to_matrix(torch.zeros(4))
    with pytest.raises(ValueError, match=r"R.*\(3, 4\)"):
        g.matrix_to_euler(torch.zeros(3, 4))
    with pytest.raises(ValueError, match=r"R.*\(2, 2\)"):
        g.matrix_to_axis_angle(torch.zeros(2, 2))
    with pytest.raises(ValueError, match=r"axis_angle.*\(2, 4\)"):
        g.axis_angle_to_matrix(torch.zeros(2, 4))
    with pytest.raises(ValueError, match=r"T.*\(3, 3\)"):
        g.invert_pose(torch.eye(3))
    with pytest.raises(ValueError, match=r"transforms\[1\].*\(3, 3\)"):
        g.compose(torch.eye(4), torch.eye(3))
    with pytest.raises(ValueError, match=r"at least two"):
        g.compose(torch.eye(4))
    with pytest.raises(ValueError, match=r"H.*0"):
        g.pixel_grid(0, 4)
    with pytest.raises(ValueError, match=r"W.*2.5"):
        g.pixel_grid(3, 2.5)
    with pytest.raises(ValueError, match=r"depth.*\(1, 3, 4, 4\)"):
        g.depth_to_points(torch.ones(1, 3, 4, 4), torch.eye(3))
    with pytest.raises(ValueError, match=r"K_inv.*\(4, 4\)"):
        g.depth_to_points(torch.ones(1, 1, 4, 4), torch.eye(4))
    with pytest.raises(ValueError, match=r"points.*\(1, 4, 2, 2\)"):
        g.project(torch.ones(1, 4, 2, 2), torch.eye(3))
    with pytest.raises(ValueError, match=r"pix.*\(1, 3, 2, 2\)"):
        g.bilinear_sample(torch.ones(1, 1, 2, 2), torch.ones(1, 3, 2, 2))
    with pytest.raises(ValueError, match=r"pix.*\(2, 2, 2, 2\)"):
        g.bilinear_sample(torch.ones(1, 1, 2, 2), torch.ones(2, 2, 2, 2))
    with pytest.raises(ValueError, match=r"K.*\(3, 4\)"):
        g.scale_intrinsics(torch.zeros(3, 4), 1.0, 1.0)
    with pytest.raises(ValueError, match=r"K.*\(2, 2\)"):
        g.crop_intrinsics(np.zeros((2, 2)), 1, 1)


# ----------------------------------------------------------------------------------------------
# the literal warp and the fused warp agree
# ----------------------------------------------------------------------------------------------
def _in_band(pix, z, H, W):
    """Where the two warps may legitimately disagree on validity (see ``inverse_warp_fused``): p_s within
    INSIDE_TOLERANCE_PX of the border of the shorter axis but outside the fused warp's narrower box, or
    z at MIN_DEPTH up to rounding."""
    short, n_s, n_l = (pix[:, 1:2], H, W) if H <= W else (pix[:, 0:1], W, H)
    narrow = TOL_PX * (n_s - 1) / max(n_l - 1, 1)
    c = short
    band = ((c >= -TOL_PX - 1e-9) & (c <= -narrow + 1e-9)) | ((c >= n_s - 1 + narrow - 1e-9) & (c <= n_s - 1 + TOL_PX + 1e-9))
    return band | ((z - EPS_DEPTH).abs() < 1e-9)


@pytest.mark.parametrize("seed,scale,H,W", [(0, 0.05, 9, 13), (1, 0.2, 16, 12), (2, 0.3, 24, 40), (3, 0.15, 7, 30)])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_literal_and_fused_warps_agree_on_random_inputs(seed, scale, H, W, dtype):
    src, depth, vec, K = random_problem(B=3, C=3, H=H, W=W, seed=seed, scale=scale, dtype=dtype)
    T = g.pose_vec_to_mat(vec)
    w_lit, v_lit = g.inverse_warp(src, depth, T, K)
    w_fus, v_fus = g.inverse_warp_fused(src, depth, T, K)
    both = (v_lit * v_fus).bool().expand_as(w_lit)
    assert both.float().mean() > 0.05
    atol = 1e-5 if dtype == torch.float32 else 1e-10
    torch.testing.assert_close(w_fus[both], w_lit[both], rtol=0, atol=atol)
    differ = v_lit != v_fus
    if dtype == torch.float64:
        # in float64 a disagreement is only allowed inside the documented tolerance band
        pix, z = g.project(g.depth_to_points(depth, torch.linalg.inv(K)), K, T)
        assert not (differ & ~_in_band(pix, z, H, W)).any()
    else:
        assert differ.float().mean() < 0.01   # float32 rounding near the border (as against numpy above)


def test_validity_of_the_two_warps_differs_only_in_the_documented_band():
    """A shift of -0.0007 px along the shorter axis (rows): inside the literal warp's tolerance
    (0.001 px on both axes), outside the fused warp's (0.001 px * (H-1)/(W-1) = 0.0001 px on rows)."""
    H, W, Z, f = 5, 41, 4.0, 30.0
    K = torch.tensor([[[f, 0.0, 20.0], [0.0, f, 2.0], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    T = torch.eye(4, dtype=torch.float64)[None].clone()
    T[0, 1, 3] = -0.0007 * Z / f                      # v_s = v_t - 0.0007
    src = torch.rand(1, 1, H, W, dtype=torch.float64)
    depth = torch.full((1, 1, H, W), Z, dtype=torch.float64)
    _, v_lit = g.inverse_warp(src, depth, T, K)
    _, v_fus = g.inverse_warp_fused(src, depth, T, K)
    assert (v_lit == 1).all()
    assert (v_fus[..., 0, :] == 0).all() and (v_fus[..., 1:, :] == 1).all()
    # a shift of -0.00005 px is inside both boxes; -0.002 px is outside both
    for shift, row0 in ((-0.00005, 1.0), (-0.002, 0.0)):
        T[0, 1, 3] = shift * Z / f
        for warp in WARPS.values():
            valid = warp(src, depth, T, K)[1]
            assert (valid[..., 0, :] == row0).all() and (valid[..., 1:, :] == 1).all()


def test_literal_and_fused_warps_agree_on_the_miniature_dataset(mini_root):
    """Real files: test-drive frames, their ground-truth depth and the ground-truth relative pose."""
    entries = splits.read_split(mini_root / "splits" / "eigen_test_files.txt")
    drive_name = splits.drives_of(entries)[0]
    drive = kitti.RawDrive(mini_root / "raw", *drive_name.split("/"))
    poses = torch.from_numpy(drive.poses())
    K = torch.from_numpy(drive.K()).float()[None]
    targets = [i for i in range(1, len(drive) - 1) if drive.depth_path(i).is_file()][::25][:3]
    assert targets

    def image(i):
        return torch.from_numpy(read_png(drive.image_path(i))).permute(2, 0, 1).float().div(255.0)[None]

    for t in targets:
        depth = torch.from_numpy(drive.depth(t))[None, None].float().clamp(min=0.5)  # sky (0) as far-ish
        for s in (t - 1, t + 1):
            T = (torch.linalg.inv(poses[s]) @ poses[t]).float()[None]
            w_lit, v_lit = g.inverse_warp(image(s), depth, T, K)
            w_fus, v_fus = g.inverse_warp_fused(image(s), depth, T, K)
            both = (v_lit * v_fus).bool().expand_as(w_lit)
            assert both.float().mean() > 0.5
            torch.testing.assert_close(w_fus[both], w_lit[both], rtol=0, atol=1e-4)
            assert (v_lit != v_fus).float().mean() < 1e-3


def test_flip_intrinsics_makes_the_warp_mirror_equivariant():
    """Mirroring the images and depth, K by flip_intrinsics and the motion by S T S (S = diag(-1,1,1,1))
    gives the mirror of the original warp (a 1-pixel error in cx' would shift every sample)."""
    torch.manual_seed(0)
    B, H, W = 2, 12, 20
    src = torch.rand(B, 3, H, W, dtype=torch.float64)
    depth = 2.0 + 8.0 * torch.rand(B, 1, H, W, dtype=torch.float64)
    K = torch.tensor([[18.0, 0.0, 8.3], [0.0, 17.0, 5.6], [0.0, 0.0, 1.0]], dtype=torch.float64)
    T = g.pose_vec_to_mat(torch.tensor([[0.2, -0.05, 0.4, 0.01, 0.03, -0.02],
                                        [-0.1, 0.02, 0.5, -0.02, -0.04, 0.01]], dtype=torch.float64))
    S = torch.diag(torch.tensor([-1.0, 1.0, 1.0, 1.0], dtype=torch.float64))
    warped, valid = g.inverse_warp(src, depth, T, K)
    warped_m, valid_m = g.inverse_warp(src.flip(-1), depth.flip(-1), S @ T @ S, g.flip_intrinsics(K, W))
    assert 0.3 < valid.mean().item() < 1.0
    torch.testing.assert_close(valid_m, valid.flip(-1))
    torch.testing.assert_close(warped_m * valid_m, (warped * valid).flip(-1), atol=1e-10, rtol=0)
    np.testing.assert_allclose(g.flip_intrinsics(K.numpy(), W)[0], [18.0, 0.0, 19 - 8.3])
