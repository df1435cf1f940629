"""The road-roughness measure against analytic scenes: a flat road seen by a pinhole camera, a box on it, and
a 2x2 checkerboard added to the disparity (|Laplacian| = 8 eps exactly)."""
import numpy as np
import pytest

from ganvo_lite.evaluation import ground_plane_mask, laplacian_roughness, road_roughness

H, W, F, CY, CAM_H = 64, 208, 100.0, 30.5, 1.65


def road_scene(box=True):
    """Depth of a camera ``CAM_H`` above a flat road, optical axis parallel to it: ``Z = F h / (v - cy)``
    below the horizon; sky (0) above it; optionally a fronto-parallel box at 6 m on the right of the road.
    Returns ``(depth, road)``: the map and the analytic road pixels."""
    v = np.arange(H, dtype=np.float64)[:, None] * np.ones((1, W))
    road = v > CY + 2  # the last rows before the horizon are beyond 80 m anyway
    depth = np.where(road, F * CAM_H / np.maximum(v - CY, 1e-9), 0.0)
    if box:
        u = np.arange(W)[None, :] * np.ones((H, 1))
        in_box = (u >= 150) & (u < 190) & (v >= 20) & (v < 55) & ((depth > 6.0) | (depth == 0))
        depth[in_box] = 6.0
        road &= ~in_box
    return depth, road


def checkerboard(shape, eps):
    i, j = np.indices(shape)
    return eps * (-1.0) ** (i + j)


def inner_pixels(road):
    """Road pixels whose 4 neighbours are road too (where the Laplacian is taken), away from the border."""
    inner = np.zeros_like(road)
    inner[1:-1, 1:-1] = road[1:-1, 1:-1] & road[:-2, 1:-1] & road[2:, 1:-1] & road[1:-1, :-2] & road[1:-1, 2:]
    return inner


def test_road_of_the_analytic_scene_found_and_box_left_out():
    depth, road = road_scene()
    mask = ground_plane_mask(depth, search_rows=1.0)
    assert not (mask & ~road).any(), "box or sky pixels taken for road"
    assert (mask & road).sum() >= 0.95 * road.sum()


def test_true_road_has_no_roughness_and_checkerboard_gives_8_eps():
    depth, road = road_scene()
    assert laplacian_roughness(depth, road) < 1e-9
    eps = 1e-3
    disp = 1.0 / np.where(road, depth, 1.0) + checkerboard(depth.shape, eps)
    got = laplacian_roughness(1.0 / disp, road)
    # independent expectation: the inner road pixels (4 neighbours on the road), 8 eps over their mean disparity
    assert got == pytest.approx(8 * eps / disp[inner_pixels(road)].mean(), rel=1e-9)


def test_roughness_is_scale_free():
    depth, road = road_scene()
    noisy = depth * np.exp(0.01 * np.random.default_rng(0).standard_normal(depth.shape))
    assert laplacian_roughness(3.7 * noisy, road) == pytest.approx(laplacian_roughness(noisy, road), rel=1e-12)


def test_road_roughness_at_the_prediction_resolution():
    depth, road = road_scene()
    full = np.kron(depth, np.ones((2, 2)))  # the ground truth at twice the prediction's size
    flat = np.where(depth > 0, depth, 50.0)
    eps = 2e-3
    res = road_roughness([full, full], [flat, 1.0 / (1.0 / flat + checkerboard(flat.shape, eps))], search_rows=1.0)
    assert res["num_images"] == 2 and res["gt"] < 1e-6  # float32 resize
    assert res["per_image"][0][0] < 1e-9
    assert res["per_image"][1][0] == pytest.approx(8 * eps / (1.0 / flat[inner_pixels(road)]).mean(), rel=0.05)
    assert 0.2 < res["road_share"] < 0.6


def test_bad_inputs():
    depth, road = road_scene()
    with pytest.raises(ValueError, match="2 ground-truth maps but 1"):
        road_roughness([depth, depth], [depth])
    with pytest.raises(ValueError, match="no frame has a road"):
        road_roughness([np.zeros((H, W))], [np.ones((H, W))])
    with pytest.raises(ValueError, match="mask has shape"):
        laplacian_roughness(depth + 1, road[:-1])
    assert not ground_plane_mask(np.zeros((H, W))).any()
