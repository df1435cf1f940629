"""Photometric pose refinement (``ganvo_lite.refinement``) on views rendered analytically (no warp code involved).

The scene is a textured slanted plane; target and source images are ray-cast from the plane equation and a
smooth 3D texture, so the true relative poses are known exactly and the images do not come from the warp
being tested.
"""
import numpy as np
import pytest
import torch

from ganvo_lite import refinement
from ganvo_lite.geometry import euler_to_matrix, pose_vec_to_mat

H, W, F = 32, 64, 48.0
K = torch.tensor([[F, 0.0, (W - 1) / 2], [0.0, F, (H - 1) / 2], [0.0, 0.0, 1.0]], dtype=torch.float64)
N_PLANE = torch.tensor([0.25, -0.45, 1.0], dtype=torch.float64)  # slanted: depth varies over the image
D_PLANE = 6.0


def texture(X):
    """Smooth RGB texture of 3D points ``(..., 3)`` -> ``(..., 3)`` in [0, 1]."""
    x, y, z = X[..., 0], X[..., 1], X[..., 2]
    base = 0.5 + 0.2 * torch.sin(2.1 * x + 0.7 * z) + 0.2 * torch.cos(1.7 * y - 0.9 * z + 0.3 * x)
    return torch.stack([base, 0.5 + 0.4 * (base - 0.5) * torch.cos(0.5 * x), 1.0 - base], -1).clamp(0, 1)


def rays():
    v, u = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij")
    pix = torch.stack([u, v, torch.ones_like(u)], -1)  # (H, W, 3)
    return pix @ torch.linalg.inv(K).T


def render(T_tgt_to_src=None):
    """Image ``(3, H, W)`` of the plane seen by the target camera (None) or by a source camera, and the depth."""
    r = rays()
    if T_tgt_to_src is None:
        X = r * (D_PLANE / (r @ N_PLANE))[..., None]
        return texture(X).permute(2, 0, 1), X[..., 2][None]
    R, t = T_tgt_to_src[:3, :3], T_tgt_to_src[:3, 3]
    n_s = R @ N_PLANE                        # the plane in source coordinates: n_s . X_s = d_s
    d_s = D_PLANE + n_s @ t
    X_s = r * (d_s / (r @ n_s))[..., None]
    X = (X_s - t) @ R                        # back to target coordinates: R^T (X_s - t)
    return texture(X).permute(2, 0, 1), None


def true_vectors():
    # previous frame: 0.5 m behind and turned -1 deg; next: 0.5 m ahead, +1 deg (T_tgt_to_src convention)
    return torch.tensor([[[0.02, 0.0, 0.5, 0.0, np.radians(-1.0), 0.0],
                          [-0.02, 0.0, -0.5, 0.0, np.radians(1.0), 0.0]]], dtype=torch.float64)


def test_refinement_moves_a_perturbed_pose_back_to_the_rendered_truth():
    vec_true = true_vectors()
    target, depth = render()
    sources = [render(pose_vec_to_mat(vec_true[0, j]))[0] for j in range(2)]
    perturb = torch.tensor([[[0.03, 0.0, 0.1, 0.0, np.radians(0.6), 0.0],
                             [0.0, 0.0, -0.08, 0.0, np.radians(-0.5), 0.0]]], dtype=torch.float64)
    v0 = (vec_true + perturb).float()
    args = (target[None].float(), [s[None].float() for s in sources], depth[None].float())
    err0 = refinement.window_photometric_error(*args, v0, K.float())
    err_true = refinement.window_photometric_error(*args, vec_true.float(), K.float())
    assert err_true < 0.2 * err0  # the rendered truth explains the images (the texture is resolved)
    v = refinement.refine_window_poses(*args, v0, K.float(), steps=150, lr_trans=0.01, lr_rot=5e-4).double()
    t_err0 = (v0.double() - vec_true)[..., :3].norm(dim=-1)
    t_err = (v - vec_true)[..., :3].norm(dim=-1)
    yaw_err0 = (v0.double() - vec_true)[..., 4].abs()
    yaw_err = (v - vec_true)[..., 4].abs()
    assert (t_err < 0.35 * t_err0).all(), (t_err, t_err0)
    assert (yaw_err < 0.25 * yaw_err0).all(), (np.degrees(yaw_err), np.degrees(yaw_err0))
    assert refinement.window_photometric_error(*args, v.float(), K.float()) < 0.5 * err0


def test_refine_pose_vectors_runs_every_window_and_checks_its_input():
    class ConstantDepth(torch.nn.Module):  # a stand-in depth net: the plane's depth for every frame
        def __init__(self):
            super().__init__()
            self.p = torch.nn.Parameter(torch.zeros(()))

        def forward(self, img):
            return [render()[1][None].float().expand(img.shape[0], 1, H, W) + 0 * self.p]

    vec_true = true_vectors()
    target = render()[0]
    prev, nxt = (render(pose_vec_to_mat(vec_true[0, j]))[0] for j in range(2))
    frames = torch.stack([prev, target, nxt]).float()  # one 3-frame window, target in the middle
    v0 = vec_true.numpy() + np.array([0.0, 0.0, 0.08, 0.0, np.radians(0.5), 0.0])
    out = refinement.refine_pose_vectors(ConstantDepth(), frames, v0, K.numpy(), steps=120)
    assert out.shape == v0.shape and out.dtype == np.float64
    assert np.abs(out[..., 4] - vec_true.numpy()[..., 4]).max() < 0.4 * np.radians(0.5)
    assert np.array_equal(refinement.refine_pose_vectors(ConstantDepth(), frames, v0, K.numpy(), steps=0), v0)
    with pytest.raises(ValueError, match="frames do not match"):
        refinement.refine_pose_vectors(ConstantDepth(), frames[:2], v0, K.numpy())
    with pytest.raises(ValueError, match="vecs must be"):
        refinement.refine_pose_vectors(ConstantDepth(), frames, v0[:, :1], K.numpy())


def test_rendered_source_is_the_target_for_the_identity_pose():
    # guards the renderer itself: with T = I the source camera is the target camera
    target, _ = render()
    same, _ = render(torch.eye(4, dtype=torch.float64))
    assert torch.allclose(target, same, atol=1e-12)
    R = euler_to_matrix(torch.tensor([[0.0, 0.1, 0.0]], dtype=torch.float64))[0]
    assert not torch.allclose(target, render(torch.block_diag(R, torch.ones(1, dtype=torch.float64)))[0], atol=1e-3)


def test_downsample_views_keeps_the_principal_point_at_the_image_centre():
    # a centred principal point ((W-1)/2, (H-1)/2) must stay centred at half size: (31.5+0.5)/2-0.5 = 15.5 = (32-1)/2
    imgs = [torch.rand(2, 3, H, W)]
    small, depth, K2 = refinement.downsample_views(imgs, torch.ones(2, 1, H, W), K.float(), 2)
    assert small[0].shape == (2, 3, H // 2, W // 2) and depth.shape == (2, 1, H // 2, W // 2)
    assert K2[0, 2].item() == pytest.approx((W // 2 - 1) / 2) and K2[1, 2].item() == pytest.approx((H // 2 - 1) / 2)
    assert K2[0, 0].item() == pytest.approx(F / 2) and K2[1, 1].item() == pytest.approx(F / 2)
    # area averaging: each output pixel is the mean of its 2x2 block
    assert torch.allclose(small[0][0, 0, 0, 0], imgs[0][0, 0, :2, :2].mean())
    same = refinement.downsample_views(imgs, depth, K.float(), 1)
    assert same[0] is imgs and same[2] is not None
