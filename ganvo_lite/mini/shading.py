"""Shading of ray-cast pixels: textured, Lambertian boxes and ground (anti-aliased lane paint), a sky that
depends on the ray direction only, and the harder variant's view-dependent highlights and wet patches.

Each ``shade_*_pixels`` function takes the rays of one kind of pixel and returns their linear RGB
``(N, 3) float32`` (may exceed 1 before the camera's response).
"""
from __future__ import annotations

import math

import numpy as np

from .scene import Scene
from .textures import MIP_LEVELS, TEXELS_PER_METRE, Materials

__all__ = ["SPECULAR_MATERIALS", "shade_box_pixels", "shade_ground_pixels", "shade_sky_pixels"]


#: The modulation tile holds only frequencies below 24 cycles per tile, so its 64x64 level 2 is
#: already band-limited enough for every footprint met below ~200 m: one bilinear lookup suffices.
_MOD_LEVEL = 2
#: View-dependent (non-Lambertian) materials of the ``specular`` effect: (Blinn-Phong strength,
#: shininess, Fresnel reflection of the sky at grazing angles). Everything else stays Lambertian.
SPECULAR_MATERIALS = {
    Materials.CAR_BODY: (0.6, 8.0, 0.3),
    Materials.CAR_CABIN: (0.9, 30.0, 0.7),   # glass
    Materials.METAL: (0.45, 8.0, 0.2),
    Materials.SIGN: (0.35, 10.0, 0.1),
    Materials.PANEL: (0.5, 8.0, 0.5),        # glass-and-concrete panel facades
}


def _specular_boxes(faces, k, view, sun, sky) -> np.ndarray:
    """Additive view-dependent colour ``(N, 3)`` of box pixels of faces ``k (N,)`` seen along unit world
    directions ``view (N, 3)`` (from the surface towards the camera): a Blinn-Phong sun highlight plus
    a Fresnel-like sky reflection ``(1 - cos)^3``, for :data:`SPECULAR_MATERIALS` only."""
    mat = faces.face_mat[k]
    ks, shine, kr = (np.zeros(len(k)) for _ in range(3))
    for m, (a, b, c) in SPECULAR_MATERIALS.items():
        sel = mat == m
        ks[sel], shine[sel], kr[sel] = a, b, c
    n = faces.face_n[k]
    half = view + sun[None, :]
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    highlight = ks * np.clip(np.einsum("ij,ij->i", n, half), 0.0, 1.0) ** np.maximum(shine, 1.0)
    grazing = kr * (1.0 - np.clip(np.abs(np.einsum("ij,ij->i", n, view)), 0.0, 1.0)) ** 3
    return (highlight[:, None] * np.ones(3) + grazing[:, None] * np.asarray(sky)).astype(np.float32)


def _wet_patches(scene: Scene, xy: np.ndarray) -> np.ndarray:
    """Weight ``(N,)`` in [0, 1] of wet (mirror-like) patches at ground points ``xy (N, 2)``: a
    world-anchored blotch pattern (the modulation tile, another scale and offset) over ~15 % of the ground."""
    mscale = TEXELS_PER_METRE[Materials.MOD] * 2.3
    m = scene.textures.sample_level(Materials.MOD, (xy[:, 0] + 311.0) * mscale, (xy[:, 1] - 97.0) * mscale,
                                    _MOD_LEVEL)[:, 0]
    return np.clip((0.78 - m) / 0.06, 0.0, 1.0)  # the tile's dark blotches (it is clipped to <= 1 above)


def _coverage(dist: np.ndarray, half_width: float, footprint: np.ndarray) -> np.ndarray:
    """Share of a pixel's footprint (a box filter ``footprint`` metres wide, centred at signed distance
    ``dist`` from a band's middle) that falls on the band ``[-half_width, half_width]``: analytic
    anti-aliasing of paint lines."""
    fp = np.maximum(footprint, 1e-6)
    overlap = np.minimum(dist + fp / 2, half_width) - np.maximum(dist - fp / 2, -half_width)
    return np.clip(overlap, 0.0, None) / fp


def _shade_ground(scene: Scene, xy: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """Colour ``(N, 3)`` of ground points ``xy (N, 2)`` seen with pixel ``footprint (N,)`` metres."""
    tex = scene.textures
    n = len(xy)
    gx = xy[:, 0] + scene.tex_offset[0]
    gy = xy[:, 1] + scene.tex_offset[1]
    mscale = TEXELS_PER_METRE[Materials.MOD]
    mod = tex.sample_level(Materials.MOD, gx * mscale, gy * mscale, _MOD_LEVEL)
    if scene.path is None:
        sc = TEXELS_PER_METRE[Materials.ASPHALT]
        col = tex.sample(np.full(n, Materials.ASPHALT), gx * sc, gy * sc, np.log2(footprint * sc))
        return col * mod * scene.ground_shade
    road = scene.road
    s, d = scene.path.to_path_coords(xy)
    # material by lateral band: asphalt between the kerbs, sidewalk slabs (aligned with the road),
    # then gravel/grass; the kerb edges are blended over the pixel footprint
    mat = np.full(n, Materials.ASPHALT)
    on_walk = ((d > road.road_left) & (d < road.road_left + road.sidewalk)) | \
              ((d < road.road_right) & (d > road.road_right - road.sidewalk))
    mat[on_walk] = Materials.SIDEWALK
    mat[(d >= road.road_left + road.sidewalk) | (d <= road.road_right - road.sidewalk)] = Materials.VERGE
    sc = TEXELS_PER_METRE[mat]
    use_sd = mat == Materials.SIDEWALK
    u = np.where(use_sd, s, gx) * sc
    v = np.where(use_sd, d, gy) * sc
    col = tex.sample(mat, u, v, np.log2(footprint * sc))
    col = col * mod
    # lane paint: solid edge lines inside both kerbs and the dashed centre line
    hw = road.line_width / 2
    paint = _coverage(d - (road.road_right + 0.3), hw, footprint)
    paint = np.maximum(paint, _coverage(d - (road.road_left - 0.3), hw, footprint))
    along = (s % road.dash_period) - road.dash_length / 2
    dash = _coverage(along, road.dash_length / 2, footprint)
    paint = np.maximum(paint, _coverage(d - road.centre_line, hw, footprint) * dash)
    paint = (paint * (0.85 + 0.15 * mod[:, 0])).astype(np.float32)[:, None]  # worn paint
    col = col * (1 - paint) + np.asarray(road.paint, dtype=np.float32) * paint
    # kerb stones: a light band on the sidewalk side of each kerb
    kerb = np.maximum(_coverage(d - (road.road_left + 0.1), 0.1, footprint),
                      _coverage(d - (road.road_right - 0.1), 0.1, footprint)).astype(np.float32)[:, None]
    col = col * (1 - kerb) + 0.8 * kerb
    return col * scene.ground_shade


def _pixel_rays(mask: np.ndarray, rays: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(dirs (N, 3), ray_norm (N,))``: camera-frame rays ``(xn, yn, 1)`` of the pixels of ``mask (H, W)``."""
    rows, cols = np.nonzero(mask)
    dirs = np.stack([rays["xn"][cols], rays["yn"][rows], np.ones(len(rows))], axis=1)
    return dirs, rays["ray_norm"][mask]


def _focal(rays: dict) -> float:
    """Mean focal length in pixels (the pixel footprint's scale)."""
    K = rays["K"]
    return 0.5 * (K[0, 0] + K[1, 1])


def shade_box_pixels(scene: Scene, faces, mask: np.ndarray, zbuf: np.ndarray, abuf: np.ndarray, bbuf: np.ndarray,
                     fid: np.ndarray, rays: dict, specular: bool = False) -> np.ndarray:
    """Colour ``(N, 3) float32`` of the box pixels of ``mask (H, W)``: the face's material texture at the
    pixel's footprint (trilinear mip lookup), times a large-scale modulation anchored to the face, times the
    face's colour (Lambertian: one shade a face); ``specular`` adds the view-dependent highlight and sky
    reflection of :data:`SPECULAR_MATERIALS`. ``zbuf, abuf, bbuf, fid (H, W)``: depth, face coordinates and
    face index of the hit; ``rays``: ``K, R, xn, yn, ray_norm`` of the view."""
    R = rays["R"]
    k = fid[mask]
    t = zbuf[mask]
    dirs, ray_norm = _pixel_rays(mask, rays)
    n_cam = faces.face_n[k] @ R
    cos = np.abs(np.einsum("ij,ij->i", n_cam, dirs)) / ray_norm
    mat = faces.face_mat[k]
    scale = TEXELS_PER_METRE[mat]
    footprint = t * ray_norm / (_focal(rays) * np.sqrt(np.maximum(cos, 0.03)))  # metres per pixel
    u = (abuf[mask] + faces.face_uv0[k, 0]) * scale
    v = (bbuf[mask] + faces.face_uv0[k, 1]) * scale
    col = scene.textures.sample(mat, u, v, np.log2(footprint * scale))
    # large-scale modulation, anchored to the face (its world-fixed offsets)
    mscale = TEXELS_PER_METRE[Materials.MOD]
    mod = scene.textures.sample_level(Materials.MOD, (abuf[mask] + faces.face_uv0[k, 0] + 7.3 * k) * mscale,
                                      (bbuf[mask] + faces.face_uv0[k, 1]) * mscale, _MOD_LEVEL)
    rgb = (col * mod * faces.face_colour[k]).astype(np.float32)  # the image's precision before adding highlights
    if specular:
        sun = np.asarray(scene.sun, dtype=np.float64)
        view = -(dirs @ R.T) / ray_norm[:, None]  # unit, world, from the surface to the camera
        rgb += _specular_boxes(faces, k, view, sun / np.linalg.norm(sun), scene.sky_horizon)
    return rgb


def shade_ground_pixels(scene: Scene, mask: np.ndarray, zbuf: np.ndarray, dz: np.ndarray, rays: dict,
                        specular: bool = False) -> np.ndarray:
    """Colour ``(N, 3) float32`` of the ground pixels of ``mask (H, W)``: road, sidewalk and verge textures
    with anti-aliased paint (:func:`_shade_ground`) at the world point of the hit; ``specular`` darkens
    wet patches and mirrors the sky there by a Schlick-Fresnel factor. ``zbuf (H, W)``: depth; ``dz (H, W)``:
    world z of every ray; ``rays``: ``K, R, c, xn, yn, ray_norm`` of the view."""
    R, c = rays["R"], rays["c"]
    t = zbuf[mask]
    dirs, ray_norm = _pixel_rays(mask, rays)
    hit = c[None, :2] + t[:, None] * (dirs @ R[:2, :].T)  # world x, y of the hit
    cos = np.abs(dz[mask]) / ray_norm
    footprint = t * ray_norm / (_focal(rays) * np.sqrt(np.maximum(cos, 0.03)))
    rgb = _shade_ground(scene, hit, footprint).astype(np.float32)  # the image's precision before the wet patches
    if specular:
        # wet patches: darker, and mirror the sky by a Schlick-Fresnel factor of the viewing angle
        wet = _wet_patches(scene, hit)[:, None].astype(np.float32)
        fresnel = (0.02 + 0.98 * (1.0 - cos) ** 5)[:, None].astype(np.float32)
        sky = np.asarray(scene.sky_horizon, dtype=np.float32)
        rgb = rgb * (1 - 0.45 * wet) + wet * fresnel * sky
    return rgb


def shade_sky_pixels(scene: Scene, mask: np.ndarray, rays: dict) -> np.ndarray:
    """Colour ``(N, 3)`` of the sky pixels of ``mask (H, W)``: a gradient over elevation plus faint clouds, both
    functions of the ray's world direction only (what a surface at infinity looks like)."""
    dirs, _ = _pixel_rays(mask, rays)
    dirs = dirs @ rays["R"].T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    elev = np.arcsin(np.clip(dirs[:, 2], -1, 1))
    azim = np.arctan2(dirs[:, 1], dirs[:, 0])
    w = np.clip(elev / 0.6, 0, 1)[:, None] ** 0.7
    base = (1 - w) * np.asarray(scene.sky_horizon) + w * np.asarray(scene.sky_zenith)
    sc = TEXELS_PER_METRE[Materials.CLOUDS]
    level = int(np.clip(round(math.log2(sc / _focal(rays) * 3.0)), 0, MIP_LEVELS - 1))
    clouds = scene.textures.sample_level(Materials.CLOUDS, azim * sc, np.tan(np.clip(elev, 0.0, 1.2)) * sc * 3.0, level)
    return base * (0.92 + 0.16 * clouds)
