"""Procedural KITTI-like street scenes and a vectorised numpy ray caster (no GPU, no OpenGL).

The world (metres, right-handed) has ``x, y`` on the ground and ``z`` up; the road surface is the plane
``z = 0``. A scene is a road that follows a smooth centre-line path, textured ground (asphalt with lane
markings, sidewalks, gravel), a list of axis-aligned-in-yaw boxes (buildings, parked cars, poles, signs,
crates) and a sky at infinity.

Why it looks the way it does (the unsupervised losses only work if these hold):

- *Photometric consistency.* Every colour is a function of the world point alone: textures are anchored
  to the surfaces (world ``x, y`` on the ground, face coordinates on boxes), lighting is constant and
  Lambertian (one shade per face, never view-dependent), nothing moves. The sky depends only on the ray
  direction, which is what a surface at infinity looks like.
- *Texture richness.* Training collapses on bland images, so every surface carries high-contrast,
  multi-scale texture (noise octaves, bricks, tiles, windows, lane paint), times a large-scale
  modulation so that the tiles never repeat visibly.
- *No aliasing.* A moving camera sees aliased textures flicker, which breaks photometric consistency.
  Textures are sampled from mip pyramids with trilinear filtering at the pixel's footprint on the
  surface, and the lane markings are anti-aliased analytically.

Pixel convention: pixel ``(row r, column c)`` is the ray through ``K^-1 [c, r, 1]`` (integer pixel
coordinates are pixel centres, the convention of the library's ``pixel_grid``). The returned depth is
the camera ``z`` of that ray's first hit (not the ray length), ``inf`` for the sky.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .rotation import rx, ry, rz

__all__ = [
    "TEX_SIZE", "Materials", "TextureBank", "make_texture_bank", "Path2D", "Box", "Scene", "render_view",
    "camera_rays", "RoadStyle", "MovingCar", "make_movers", "SPECULAR_MATERIALS", "plan_drive", "make_scene",
]

TEX_SIZE = 256  # texels per side of every texture tile (a power of two: wrap-around with a bit mask)
_LEVELS = int(math.log2(TEX_SIZE)) + 1  # mip levels 256, 128, ..., 1


# ----------------------------------------------------------------------------------------------------
# textures
# ----------------------------------------------------------------------------------------------------
class Materials:
    """Indices of the textures in a :class:`TextureBank` (one tile each)."""

    MOD = 0  # grey large-scale modulation (multiplies every surface, breaks tile repetition)
    ASPHALT = 1
    SIDEWALK = 2
    VERGE = 3
    BRICK = 4
    PLASTER = 5
    PANEL = 6
    CAR_BODY = 7
    CAR_CABIN = 8
    TYRE = 9
    CRATE = 10
    METAL = 11
    SIGN = 12
    CLOUDS = 13
    ROOF = 14
    COUNT = 15


#: Texels per metre of each material (the tile covers TEX_SIZE / scale metres).
TEXELS_PER_METRE = np.array([
    TEX_SIZE / 61.0,   # MOD: one tile per 61 m (a period unrelated to every other tile)
    TEX_SIZE / 4.0,    # ASPHALT: 1.6 cm per texel
    TEX_SIZE / 4.0,    # SIDEWALK: 8 x 8 paving slabs of 0.5 m
    TEX_SIZE / 5.0,    # VERGE
    TEX_SIZE / 3.0,    # BRICK: one window bay (3 m) per tile, one floor (3 m) high
    TEX_SIZE / 3.0,    # PLASTER
    TEX_SIZE / 3.0,    # PANEL
    TEX_SIZE / 4.5,    # CAR_BODY
    TEX_SIZE / 4.5,    # CAR_CABIN
    TEX_SIZE / 2.0,    # TYRE
    TEX_SIZE / 2.0,    # CRATE
    TEX_SIZE / 2.0,    # METAL
    TEX_SIZE / 0.6,    # SIGN: the plate is 0.6 m wide
    TEX_SIZE / (2 * math.pi),  # CLOUDS: texels per radian of azimuth
    TEX_SIZE / 6.0,    # ROOF
])


def _noise(rng: np.random.Generator, size: int = TEX_SIZE, beta: float = 1.0, fmin: float = 1.0,
           fmax: float | None = None, aniso: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Periodic (tileable) band-limited noise ``(size, size)`` with zero mean and unit std.

    White noise is filtered in the Fourier domain by ``1 / f^beta`` between ``fmin`` and ``fmax`` cycles
    per tile; ``aniso`` stretches the frequencies (``(1, 6)`` gives streaks along x). Periodicity comes
    for free from the discrete Fourier transform, so the tile wraps without seams.
    """
    fmax = size / 2 if fmax is None else fmax
    f = np.fft.fftfreq(size) * size
    fx, fy = np.meshgrid(f * aniso[0], f * aniso[1])
    r = np.sqrt(fx**2 + fy**2)
    amp = np.where((r >= fmin) & (r <= fmax), np.maximum(r, 1e-6) ** -beta, 0.0)
    spec = (rng.standard_normal((size, size)) + 1j * rng.standard_normal((size, size))) * amp
    img = np.fft.ifft2(spec).real
    return (img - img.mean()) / (img.std() + 1e-12)


def _grid_lines(coord: np.ndarray, period: float, width: float) -> np.ndarray:
    """1 on lines of ``width`` texels every ``period`` texels along ``coord``, 0 elsewhere (soft edges)."""
    d = np.abs(((coord + period / 2) % period) - period / 2)
    return np.clip(width / 2 + 0.5 - d, 0.0, 1.0)


def _cells(rng: np.random.Generator, coord_x: np.ndarray, coord_y: np.ndarray, px: float, py: float,
           offset_rows: bool = False) -> np.ndarray:
    """Random value in [-1, 1] per rectangular cell (bricks, slabs); rows optionally offset by half."""
    row = np.floor(coord_y / py).astype(int)
    shift = (row % 2) * (px / 2) if offset_rows else 0.0
    col = np.floor((coord_x + shift) / px).astype(int)
    n_rows, n_cols = int(np.ceil(TEX_SIZE / py)) + 1, int(np.ceil(TEX_SIZE / px)) + 2
    values = rng.uniform(-1, 1, (n_rows, n_cols))
    return values[row % n_rows, col % n_cols]


def _windows(yy, xx, rng, glass, frame, x0, x1, y0, y1):
    """Paint one window (glass with a frame and a cross bar) into the bay tile; returns (rgb, mask)."""
    S = TEX_SIZE
    inside = (xx >= x0 * S) & (xx < x1 * S) & (yy >= y0 * S) & (yy < y1 * S)
    fw = 5
    inner = (xx >= x0 * S + fw) & (xx < x1 * S - fw) & (yy >= y0 * S + fw) & (yy < y1 * S - fw)
    bar = inner & ((np.abs(xx - (x0 + x1) * S / 2) < 2) | (np.abs(yy - (y0 + 0.4 * (y1 - y0)) * S) < 2))
    g = glass[None, None, :] * (1.0 + 0.25 * _noise(rng, beta=1.5, fmax=16)[..., None])
    # a vertical sky-reflection gradient baked into the glass (fixed on the surface, not view-dependent)
    g = g * (0.7 + 0.6 * (yy / S))[..., None]
    rgb = np.where(inner[..., None] & ~bar[..., None], g, frame[None, None, :])
    return rgb, inside


def _facade(rng, kind: int) -> np.ndarray:
    """One bay (3 m x 3 m, one floor) of a facade: wall material plus a window. Rows = height up."""
    S = TEX_SIZE
    yy, xx = np.mgrid[0:S, 0:S].astype(np.float64)
    if kind == Materials.BRICK:
        bw, bh = 24.0, 9.0  # ~0.28 m x 0.105 m bricks
        cell = _cells(rng, xx, yy, bw, bh, offset_rows=True)
        brick = 0.62 + 0.18 * cell[..., None] * np.array([1.0, 0.8, 0.7])
        brick = brick * np.array([1.0, 0.62, 0.48]) + 0.05 * _noise(rng, beta=0.6)[..., None]
        mortar = np.maximum(_grid_lines(yy, bh, 1.6), _grid_lines(xx + (np.floor(yy / bh) % 2) * bw / 2, bw, 1.6))
        wall = brick * (1 - mortar[..., None]) + 0.82 * mortar[..., None]
    elif kind == Materials.PLASTER:
        n = 0.10 * _noise(rng, beta=1.0, fmin=2) + 0.05 * _noise(rng, beta=0.3, fmin=16)
        stains = 0.12 * np.clip(_noise(rng, beta=2.0, fmax=8), -1, 2)
        wall = (0.80 + n - stains)[..., None] * np.ones(3)
        wall = wall - 0.25 * _grid_lines(yy, S, 3.0)[..., None]  # floor cornice
    else:  # PANEL: large concrete panels with dark joints
        n = 0.08 * _noise(rng, beta=0.8, fmin=2)
        cell = _cells(rng, xx, yy, S / 2, S / 2)
        wall = (0.66 + 0.08 * cell + n)[..., None] * np.ones(3)
        joints = np.maximum(_grid_lines(xx, S / 2, 2.5), _grid_lines(yy, S / 2, 2.5))
        wall = wall * (1 - 0.6 * joints[..., None])
    glass = rng.uniform(0.12, 0.3) * np.array([0.8, 0.95, 1.15])
    frame = rng.uniform(0.75, 0.95) * np.ones(3) if kind != Materials.PANEL else 0.25 * np.ones(3)
    win, mask = _windows(yy, xx, rng, glass, frame, 0.25, 0.75, 0.30, 0.82)
    out = np.where(mask[..., None], win, wall)
    sill = (xx >= 0.22 * S) & (xx < 0.78 * S) & (yy >= 0.27 * S) & (yy < 0.30 * S)
    out = np.where(sill[..., None], 0.95, out)
    return out


def _material_tile(rng: np.random.Generator, m: int) -> np.ndarray:
    """RGB tile ``(S, S, 3)`` in [0, 1] of material ``m`` (colour tints are applied per object later)."""
    S = TEX_SIZE
    yy, xx = np.mgrid[0:S, 0:S].astype(np.float64)
    grey = np.ones(3)
    if m == Materials.MOD:
        v = 1.0 + 0.28 * np.clip(_noise(rng, beta=1.2, fmin=1, fmax=24), -2.5, 2.5)
        return v[..., None] * grey
    if m == Materials.ASPHALT:
        base = 0.36 + 0.10 * _noise(rng, beta=0.8, fmin=1) + 0.06 * _noise(rng, beta=0.0, fmin=40)
        stones = np.clip(_noise(rng, beta=0.2, fmin=30) - 1.6, 0, 1) * 0.5  # bright aggregate
        cracks = np.clip(0.06 - np.abs(_noise(rng, beta=1.6, fmin=2, fmax=24)), 0, 0.06) / 0.06
        patches = 0.10 * np.clip(_noise(rng, beta=2.0, fmax=6), -1.5, 1.5)
        v = (base + stones - patches) * (1 - 0.55 * cracks)
        return v[..., None] * np.array([1.0, 1.0, 1.03])
    if m == Materials.SIDEWALK:
        cell = _cells(rng, xx, yy, S / 8, S / 8)
        joints = np.maximum(_grid_lines(xx, S / 8, 2.0), _grid_lines(yy, S / 8, 2.0))
        v = 0.64 + 0.10 * cell + 0.08 * _noise(rng, beta=0.7, fmin=4)
        v = v * (1 - 0.45 * joints)
        return v[..., None] * np.array([1.0, 0.97, 0.92])
    if m == Materials.VERGE:
        n1, n2 = _noise(rng, beta=1.3, fmin=1), _noise(rng, beta=0.4, fmin=8)
        grass = np.clip(n1, -1, 1)[..., None] * 0.5 + 0.5
        green = np.array([0.30, 0.45, 0.18]) * (0.8 + 0.35 * n2[..., None])
        gravel = np.array([0.55, 0.50, 0.42]) * (0.8 + 0.3 * n2[..., None])
        return green * grass + gravel * (1 - grass)
    if m in (Materials.BRICK, Materials.PLASTER, Materials.PANEL):
        return _facade(rng, m)
    if m == Materials.CAR_BODY:
        v = 0.85 + 0.04 * _noise(rng, beta=1.0, fmin=2)
        seams = _grid_lines(xx, S / 4, 1.5) * (yy > 0.08 * S)  # door gaps every ~1.1 m
        v = v * (1 - 0.5 * seams)
        v = np.where(yy < 0.05 * S, 0.35, v)  # dark sill along the bottom
        stripe = (yy > 0.11 * S) & (yy < 0.125 * S)  # a chrome trim line
        v = np.where(stripe, 1.0, v)
        return v[..., None] * grey
    if m == Materials.CAR_CABIN:
        pillar = _grid_lines(xx, S / 4, 8.0)
        glass = (0.14 + 0.06 * (yy / S) + 0.03 * _noise(rng, beta=1.0, fmin=2))[..., None] * np.array([0.8, 0.9, 1.1])
        body = np.full((S, S, 3), 0.8)
        return glass * (1 - pillar[..., None]) + body * pillar[..., None]
    if m == Materials.TYRE:
        v = 0.12 + 0.05 * _noise(rng, beta=0.5, fmin=2)
        return v[..., None] * grey
    if m == Materials.CRATE:
        planks = _cells(rng, xx, yy, S, S / 8)
        grain = _noise(rng, beta=1.0, fmin=2, aniso=(0.15, 1.0))
        v = 0.7 + 0.12 * planks + 0.08 * grain
        gaps = _grid_lines(yy, S / 8, 2.0)
        return (v * (1 - 0.6 * gaps))[..., None] * grey
    if m == Materials.METAL:
        v = 0.62 + 0.10 * _noise(rng, beta=0.7, fmin=2, aniso=(1.0, 0.1)) + 0.1 * _grid_lines(yy, S / 2, 3)
        return v[..., None] * np.array([0.95, 0.97, 1.0])
    if m == Materials.SIGN:
        r = np.sqrt((xx - S / 2) ** 2 + (yy - S / 2) ** 2)
        ring = (r > 0.36 * S) & (r < 0.48 * S)
        v = np.where(ring[..., None], 1.0, 0.95 * grey * np.ones((S, S, 3)))
        v = np.where((r >= 0.48 * S)[..., None], 0.3, v)
        glyph = (np.abs(xx - S / 2) < 0.2 * S) & (np.abs(yy - S / 2) < 0.06 * S)
        return np.where(glyph[..., None], 0.1, v)
    if m == Materials.CLOUDS:
        v = 0.5 + 0.5 * np.clip(_noise(rng, beta=1.4, fmin=2, fmax=64, aniso=(1.0, 2.0)), -1.5, 1.5) / 1.5
        return v[..., None] * grey
    if m == Materials.ROOF:
        v = 0.4 + 0.1 * _noise(rng, beta=1.0, fmin=2)
        return v[..., None] * np.array([0.9, 0.85, 0.85])
    raise ValueError(f"unknown material {m}")


class TextureBank:
    """All material tiles with their mip pyramids, packed into one atlas per mip level.

    ``levels[m][l]`` is level ``l`` of material ``m``: ``(S >> l, S >> l, 3) float32``, made by 2x2 box
    filtering (exact for periodic tiles). For lookups, level ``l`` of every material is stacked into one
    atlas (material ``m`` in rows ``m * (s + 2)`` onwards, ``s = S >> l``), each tile padded by one texel
    copied from its opposite edge, so that OpenCV's bilinear ``remap`` wraps around inside a tile and one
    call serves all materials. :meth:`sample` blends two levels (trilinear filtering).
    """

    def __init__(self, tiles: np.ndarray):
        if tiles.ndim != 4 or tiles.shape[1:] != (TEX_SIZE, TEX_SIZE, 3):
            raise ValueError(f"tiles must be (M, {TEX_SIZE}, {TEX_SIZE}, 3), got {tiles.shape}")
        self.count = len(tiles)
        self.levels = []
        for tile in tiles.astype(np.float64):
            pyramid = [tile]
            for _ in range(1, _LEVELS):
                t = pyramid[-1]
                pyramid.append(0.25 * (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2]))
            self.levels.append([np.ascontiguousarray(p, dtype=np.float32) for p in pyramid])
        self.atlas = [
            np.ascontiguousarray(np.concatenate(
                [np.pad(self.levels[m][l], ((1, 1), (1, 1), (0, 0)), mode="wrap") for m in range(self.count)]))
            for l in range(_LEVELS)
        ]

    def _lookup(self, level: int, material, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Bilinear lookup ``(N, 3)`` in mip ``level`` of ``material`` (int or ``(N,)``)."""
        size = TEX_SIZE >> level
        n = len(u)
        if n == 0:
            return np.zeros((0, 3), np.float32)
        # texel centres sit at half-integers; wrap into the tile, then shift past the padding row/column
        x = (np.mod(np.asarray(u, dtype=np.float64) / (1 << level) - 0.5, size) + 1.0).astype(np.float32)
        y = (np.mod(np.asarray(v, dtype=np.float64) / (1 << level) - 0.5, size) + 1.0
             + np.asarray(material, dtype=np.float64) * (size + 2)).astype(np.float32)
        cols = 1024  # remap wants maps of fewer than 32767 rows and columns: fold the list into a 2-D map
        rows = -(-n // cols)
        pad = rows * cols - n
        if pad:
            x = np.concatenate([x, np.ones(pad, np.float32)])
            y = np.concatenate([y, np.ones(pad, np.float32)])
        out = cv2.remap(self.atlas[level], x.reshape(rows, cols), y.reshape(rows, cols), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
        return out.reshape(-1, 3)[:n]

    def sample_level(self, material: int, u: np.ndarray, v: np.ndarray, level: int) -> np.ndarray:
        """Bilinear lookup ``(N, 3) float32`` of one material in one fixed mip ``level``.

        ``u, v`` are ``(N,)`` texel coordinates at level 0 (column, row; texel centres at half-integers),
        any real value: tiles repeat.
        """
        return self._lookup(level, material, u, v)

    def sample(self, material: np.ndarray, u: np.ndarray, v: np.ndarray, lod: np.ndarray) -> np.ndarray:
        """Trilinear (mip-mapped) lookup with wrap-around.

        Args:
            material: ``(N,)`` int material index per sample.
            u, v: ``(N,)`` texel coordinates at level 0 (column, row); any real value, tiles repeat.
            lod: ``(N,)`` level of detail, ``log2`` of the pixel footprint in level-0 texels.

        Returns:
            ``(N, 3) float32`` colour.
        """
        lod = np.clip(np.asarray(lod, dtype=np.float64), 0.0, _LEVELS - 1.0)
        l0 = np.minimum(np.floor(lod).astype(np.int64), _LEVELS - 2)
        frac = (lod - l0).astype(np.float32)[:, None]
        material = np.asarray(material, dtype=np.int64)
        order = np.argsort(l0, kind="stable")
        levels, starts = np.unique(l0[order], return_index=True)
        ends = np.r_[starts[1:], len(order)]
        out = np.empty((len(l0), 3), dtype=np.float32)
        for l, a, b in zip(levels, starts, ends):
            idx = order[a:b]
            c0 = self._lookup(int(l), material[idx], u[idx], v[idx])
            c1 = self._lookup(int(l) + 1, material[idx], u[idx], v[idx])
            out[idx] = c0 + (c1 - c0) * frac[idx]
        return out


def make_texture_bank(rng: np.random.Generator) -> TextureBank:
    """Generate every material tile from ``rng`` (deterministic) -> :class:`TextureBank`."""
    tiles = np.stack([_material_tile(rng, m) for m in range(Materials.COUNT)])
    return TextureBank(np.clip(tiles, 0.0, 1.0))


# ----------------------------------------------------------------------------------------------------
# the road centre line
# ----------------------------------------------------------------------------------------------------
class Path2D:
    """A smooth planar curve sampled densely by arc length: the road's centre line (the camera's lane).

    Args:
        s: ``(M,)`` increasing arc length (metres), uniformly spaced.
        xy: ``(M, 2)`` world positions; ``heading``: ``(M,)`` tangent angle (radians, from +x towards +y).

    Path coordinates of a world point: ``s`` (arc length of the closest centre-line point) and ``d``
    (signed lateral offset, positive to the left of the direction of travel).
    """

    def __init__(self, s: np.ndarray, xy: np.ndarray, heading: np.ndarray, grid_cell: float = 2.0,
                 grid_margin: float = 40.0):
        self.s = np.asarray(s, dtype=np.float64)
        self.xy = np.asarray(xy, dtype=np.float64)
        self.heading = np.asarray(heading, dtype=np.float64)
        self.heading_unwrapped = np.unwrap(self.heading)  # for interpolation (computed once: long paths)
        self.ds = float(self.s[1] - self.s[0])
        # A coarse world-anchored grid of starting guesses for the closest-point search. The guess
        # depends only on the grid cell (not on the camera), so path coordinates are a fixed function
        # of the world point and the ground texture does not flicker between frames.
        lo = self.xy.min(axis=0) - grid_margin
        hi = self.xy.max(axis=0) + grid_margin
        self.grid_lo = lo
        self.grid_cell = grid_cell
        nx, ny = (np.ceil((hi - lo) / grid_cell).astype(int) + 1)
        gx, gy = lo[0] + grid_cell * np.arange(nx), lo[1] + grid_cell * np.arange(ny)
        step = max(1, int(round(1.0 / self.ds)))  # search over 1 m samples, refined by Newton below
        coarse = self.xy[::step].astype(np.float32)
        coarse64 = coarse.astype(np.float64)
        best = np.empty((nx, ny), dtype=np.int64)
        # Nearest coarse sample of every cell, block by block (32 x 32 cells): only samples that can be
        # the nearest for some cell of the block are compared (the cost grows with the path's length,
        # not with its area times its length). Exactly the argmin over all samples, first index on ties.
        B = 8
        for bx in range(0, nx, B):
            for by in range(0, ny, B):
                cx = gx[bx:bx + B]
                cy = gy[by:by + B]
                centre = np.array([0.5 * (cx[0] + cx[-1]), 0.5 * (cy[0] + cy[-1])])
                r = 0.5 * math.hypot(cx[-1] - cx[0], cy[-1] - cy[0])
                dc = np.sqrt(((coarse64 - centre) ** 2).sum(-1))
                cand = np.nonzero(dc <= dc.min() + 2 * r + 0.01)[0]
                c = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2).astype(np.float32)
                d2 = ((c[:, None, :] - coarse[None, cand, :]) ** 2).sum(-1)
                best[bx:bx + B, by:by + B] = cand[np.argmin(d2, axis=1)].reshape(len(cx), len(cy))
        self.grid_s = self.s[::step][best]

    def at(self, s: np.ndarray):
        """Position ``(N, 2)`` and heading ``(N,)`` at arc lengths ``s`` (linear interpolation)."""
        s = np.asarray(s, dtype=np.float64)
        x = np.interp(s, self.s, self.xy[:, 0])
        y = np.interp(s, self.s, self.xy[:, 1])
        return np.stack([x, y], axis=-1), np.interp(s, self.s, self.heading_unwrapped)

    def to_path_coords(self, xy: np.ndarray, iterations: int = 5):
        """World points ``(N, 2)`` -> ``(s (N,), d (N,))``: closest-point arc length and signed offset."""
        xy = np.asarray(xy, dtype=np.float64)
        idx = np.floor((xy - self.grid_lo) / self.grid_cell + 0.5).astype(np.int64)
        ix = np.clip(idx[:, 0], 0, self.grid_s.shape[0] - 1)
        iy = np.clip(idx[:, 1], 0, self.grid_s.shape[1] - 1)
        s = self.grid_s[ix, iy]
        heading = self.heading_unwrapped
        for _ in range(iterations):  # Newton-like steps along the tangent; converge fast near the road
            px = np.interp(s, self.s, self.xy[:, 0])
            py = np.interp(s, self.s, self.xy[:, 1])
            h = np.interp(s, self.s, heading)
            s = np.clip(s + (xy[:, 0] - px) * np.cos(h) + (xy[:, 1] - py) * np.sin(h), self.s[0], self.s[-1])
        px = np.interp(s, self.s, self.xy[:, 0])
        py = np.interp(s, self.s, self.xy[:, 1])
        h = np.interp(s, self.s, heading)
        d = -(xy[:, 0] - px) * np.sin(h) + (xy[:, 1] - py) * np.cos(h)
        return s, d

    def min_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance ``(N,)`` from each point to the densely sampled centre line (brute force)."""
        xy = np.asarray(xy, dtype=np.float64)
        line = self.xy[::2]
        # only samples that can be the nearest for some point are compared (exactly the brute-force
        # minimum; the cost grows with the number of points, not with the path's length times it)
        centre = xy.mean(axis=0)
        radius = float(np.sqrt(((xy - centre) ** 2).sum(-1)).max()) if len(xy) else 0.0
        dc = np.sqrt(((line - centre) ** 2).sum(-1))
        line = line[dc <= dc.min() + 2 * radius + 1e-6]
        d2 = ((xy[:, None, :] - line[None, :, :]) ** 2).sum(-1)
        return np.sqrt(d2.min(axis=1))


@dataclass
class RoadStyle:
    """Lateral layout of the street in path coordinates ``d`` (metres, positive = left of travel).

    The camera drives on the centre line ``d = 0`` of its lane.
    """

    road_right: float = -4.0      # right kerb
    road_left: float = 6.0        # left kerb
    centre_line: float = 1.75     # dashed line between the two driving lanes
    line_width: float = 0.14
    dash_period: float = 9.0
    dash_length: float = 3.0
    sidewalk: float = 2.5         # sidewalk width beyond each kerb
    paint: tuple = (0.93, 0.93, 0.90)


# ----------------------------------------------------------------------------------------------------
# boxes
# ----------------------------------------------------------------------------------------------------
@dataclass
class Box:
    """A box standing on (or floating above) the ground, rotated about the vertical axis.

    ``center`` is the (x, y) centre of the footprint, ``z0`` the height of its bottom, ``yaw`` the
    direction of its local x axis, ``size = (length along local x, width along local y, height)``.
    ``material``/``top_material`` index :class:`Materials`; ``tint`` multiplies the texture colour.
    """

    center: tuple
    z0: float
    yaw: float
    size: tuple
    material: int
    top_material: int | None = None
    tint: tuple = (1.0, 1.0, 1.0)
    u_offset: float = 0.0


def _box_faces(box: Box):
    """The 5 visible-side faces (4 walls + top) of ``box`` as rows of plane parameters.

    Each face: origin ``o`` (a corner), in-plane unit axes ``e1`` (to the viewer's right when seen from
    outside) and ``e2`` (up for walls), extents ``w, h``, outward normal ``n``, and texture offsets
    ``(u0, v0)`` so that bricks run on around corners and window rows sit at fixed heights.
    """
    cx, cy = box.center
    L, Wd, H = box.size
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    ex, ey, ez = np.array([c, s, 0.0]), np.array([-s, c, 0.0]), np.array([0.0, 0.0, 1.0])
    ctr = np.array([cx, cy, box.z0])
    faces = []
    u = box.u_offset
    # walls in counter-clockwise order seen from above, each e1 pointing along the perimeter
    walls = [
        (ex, ctr + ex * L / 2 - ey * Wd / 2, ey, Wd),    # +x wall
        (ey, ctr + ey * Wd / 2 + ex * L / 2, -ex, L),    # +y wall
        (-ex, ctr - ex * L / 2 + ey * Wd / 2, -ey, Wd),  # -x wall
        (-ey, ctr - ey * Wd / 2 - ex * L / 2, ex, L),    # -y wall
    ]
    for n, o, e1, w in walls:
        faces.append((o, e1, ez, w, H, n, box.material, u, box.z0))
        u += w
    top = box.material if box.top_material is None else box.top_material
    faces.append((ctr + ez * H - ex * L / 2 - ey * Wd / 2, ex, ey, L, Wd, ez, top, box.u_offset, 0.0))
    return faces


@dataclass
class Scene:
    """Everything needed to render a view.

    ``path`` may be ``None`` (then the ground is plain asphalt everywhere, handy for tests).
    ``sun`` is a unit vector towards the sun (Lambertian shading, constant per face).
    """

    textures: TextureBank
    boxes: list = field(default_factory=list)
    path: Path2D | None = None
    road: RoadStyle = field(default_factory=RoadStyle)
    sun: tuple = (0.4, 0.3, 0.866)
    ambient: float = 0.62
    diffuse: float = 0.45
    sky_horizon: tuple = (0.86, 0.88, 0.9)
    sky_zenith: tuple = (0.38, 0.55, 0.85)
    tex_offset: tuple = (0.0, 0.0)  # shifts the ground textures (different drives, different asphalt)

    def __post_init__(self):
        self._build_faces()

    def face_table(self, boxes) -> dict:
        """Face arrays of ``boxes`` (5 faces each, in order), shaded with this scene's sun: ``face_o,
        face_e1, face_e2, face_n (F, 3)``, ``face_w, face_h (F,)``, ``face_mat (F,)``, ``face_uv0 (F, 2)``,
        ``face_colour (F, 3)`` (tint times the constant Lambertian shade) and ``face_corners (F, 4, 3)``."""
        rows = [f for b in boxes for f in _box_faces(b)]
        tints = [b.tint for b in boxes for _ in range(5)]
        n = len(rows)
        t = {
            "face_o": np.array([r[0] for r in rows], dtype=np.float64).reshape(n, 3),
            "face_e1": np.array([r[1] for r in rows], dtype=np.float64).reshape(n, 3),
            "face_e2": np.array([r[2] for r in rows], dtype=np.float64).reshape(n, 3),
            "face_w": np.array([r[3] for r in rows], dtype=np.float64),
            "face_h": np.array([r[4] for r in rows], dtype=np.float64),
            "face_n": np.array([r[5] for r in rows], dtype=np.float64).reshape(n, 3),
            "face_mat": np.array([r[6] for r in rows], dtype=np.int64),
            "face_uv0": np.array([(r[7], r[8]) for r in rows], dtype=np.float64).reshape(n, 2),
        }
        sun = np.asarray(self.sun, dtype=np.float64)
        sun = sun / np.linalg.norm(sun)
        shade = self.ambient + self.diffuse * np.clip(t["face_n"] @ sun, 0.0, None)
        t["face_colour"] = (np.array(tints, dtype=np.float64).reshape(n, 3) * shade[:, None]).astype(np.float32)
        # corners of every face (n, 4, 3) for culling
        o, a, b = t["face_o"], t["face_e1"] * t["face_w"][:, None], t["face_e2"] * t["face_h"][:, None]
        t["face_corners"] = np.stack([o, o + a, o + a + b, o + b], axis=1)
        return t

    def _build_faces(self):
        for key, value in self.face_table(self.boxes).items():
            setattr(self, key, value)
        n = len(self.face_w)
        sun = np.asarray(self.sun, dtype=np.float64)
        sun = sun / np.linalg.norm(sun)
        self.ground_shade = float(self.ambient + self.diffuse * max(sun[2], 0.0))
        # faces grouped by a coarse ground grid, each group with a bounding sphere of its corners, so that
        # a view tests a few hundred spheres before its faces (long drives have thousands of faces)
        if n:
            key = np.floor(self.face_corners.mean(axis=1)[:, :2] / _CULL_CELL).astype(np.int64)
            _, group = np.unique(key, axis=0, return_inverse=True)
            group = group.ravel()
            order = np.argsort(group, kind="stable")
            starts = np.r_[0, np.nonzero(np.diff(group[order]))[0] + 1]
            self.group_faces = np.split(order, starts[1:])
            self.group_centre = np.array([self.face_corners[f].reshape(-1, 3).mean(axis=0) for f in self.group_faces])
            self.group_radius = np.array([np.sqrt(((self.face_corners[f].reshape(-1, 3) - c) ** 2).sum(-1)).max()
                                          for f, c in zip(self.group_faces, self.group_centre)])
        else:
            self.group_faces, self.group_centre, self.group_radius = [], np.zeros((0, 3)), np.zeros(0)


# ----------------------------------------------------------------------------------------------------
# rendering
# ----------------------------------------------------------------------------------------------------
def camera_rays(K: np.ndarray, H: int, W: int):
    """Normalised image coordinates of pixel centres: ``xn (W,) = (c - cx)/fx``, ``yn (H,) = (r - cy)/fy``.

    The ray of pixel (r, c) in camera coordinates is ``(xn[c], yn[r], 1)`` (unit z, so the hit parameter
    along it *is* the depth).
    """
    K = np.asarray(K, dtype=np.float64)
    xn = (np.arange(W) - K[0, 2]) / K[0, 0]
    yn = (np.arange(H) - K[1, 2]) / K[1, 1]
    return xn, yn


_NEAR = 0.05
_CULL_CELL = 40.0  # metres: ground cells that group faces for a first, coarse view-frustum test
#: The modulation tile holds only frequencies below 24 cycles per tile, so its 64x64 level 2 is
#: already band-limited enough for every footprint met below ~200 m: one bilinear lookup suffices.
_MOD_LEVEL = 2


def _clip_near(corners: np.ndarray) -> np.ndarray:
    """Clip a convex polygon ``(k, 3)`` (camera coordinates) to ``z >= _NEAR`` (Sutherland-Hodgman)."""
    out = []
    k = len(corners)
    for i in range(k):
        p, q = corners[i], corners[(i + 1) % k]
        pin, qin = p[2] >= _NEAR, q[2] >= _NEAR
        if pin:
            out.append(p)
        if pin != qin:
            t = (_NEAR - p[2]) / (q[2] - p[2])
            out.append(p + t * (q - p))
    return np.array(out)


def _face_rects(corners_c: np.ndarray, K: np.ndarray, H: int, W: int) -> np.ndarray:
    """Screen rectangles ``(F, 4)`` = (r0, r1, c0, c1), half-open and clamped, around faces given by
    their camera-frame corners ``(F, 4, 3)``. Faces crossing the camera plane are clipped first."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    z = corners_c[..., 2]
    umin = np.empty(len(z))
    umax, vmin, vmax = np.empty_like(umin), np.empty_like(umin), np.empty_like(umin)
    front = z.min(axis=1) >= _NEAR
    with np.errstate(divide="ignore", invalid="ignore"):
        u = fx * corners_c[front, :, 0] / z[front] + cx
        v = fy * corners_c[front, :, 1] / z[front] + cy
    umin[front], umax[front], vmin[front], vmax[front] = u.min(1), u.max(1), v.min(1), v.max(1)
    for j in np.nonzero(~front)[0]:  # few faces: the ones beside and over the camera
        poly = _clip_near(corners_c[j])
        if len(poly) < 3:
            umin[j], umax[j], vmin[j], vmax[j] = 0, -1, 0, -1
            continue
        u = fx * poly[:, 0] / poly[:, 2] + cx
        v = fy * poly[:, 1] / poly[:, 2] + cy
        umin[j], umax[j], vmin[j], vmax[j] = u.min(), u.max(), v.min(), v.max()
    big = 1e6  # keep the float -> int conversion safe for faces that project far off screen
    c0 = np.clip(np.floor(np.clip(umin, -big, big)), 0, W).astype(np.int64)
    c1 = np.clip(np.ceil(np.clip(umax, -big, big)) + 1, 0, W).astype(np.int64)
    r0 = np.clip(np.floor(np.clip(vmin, -big, big)), 0, H).astype(np.int64)
    r1 = np.clip(np.ceil(np.clip(vmax, -big, big)) + 1, 0, H).astype(np.int64)
    return np.stack([r0, r1, c0, c1], axis=1)


def _cast_faces(faces, visible, corners_c, R, c, K, xn, yn, zbuf, fid, abuf, bbuf, batches: int = 3) -> None:
    """Intersect every pixel ray inside each visible face's screen rectangle with that face and keep
    the nearest hit per pixel in the buffers (a z-buffer; ties go to the lower face index, so the
    result does not depend on any processing order).

    All (face, pixel) candidates of a batch are one flat array. Batches go from near to far faces so
    that candidates already hidden behind nearer surfaces (or the road) are dropped before the
    intersection arithmetic: a speed-up only.
    """
    H, W = zbuf.shape
    rect = _face_rects(corners_c, K, H, W)
    h = np.maximum(rect[:, 1] - rect[:, 0], 0)
    w = np.maximum(rect[:, 3] - rect[:, 2], 0)
    keep = h * w > 0
    visible, rect, h, w, count, corners_c = visible[keep], rect[keep], h[keep], w[keep], (h * w)[keep], corners_c[keep]
    if not len(visible):
        return
    near_z = np.maximum(corners_c[..., 2].min(axis=1), _NEAR)  # no point of the face is nearer
    # face planes in camera coordinates
    o = (faces.face_o[visible] - c) @ R
    n = faces.face_n[visible] @ R
    e1 = faces.face_e1[visible] @ R
    e2 = faces.face_e2[visible] @ R
    n_o, e1_o, e2_o = np.einsum("ij,ij->i", n, o), np.einsum("ij,ij->i", e1, o), np.einsum("ij,ij->i", e2, o)
    zflat, fflat, aflat, bflat = zbuf.ravel(), fid.ravel(), abuf.ravel(), bbuf.ravel()
    order = np.argsort(near_z, kind="stable")
    for sel in np.array_split(order, min(batches, len(order))):
        cnt, hs, ws = count[sel], h[sel], w[sel]
        face = np.repeat(sel, cnt)  # candidate -> index into visible
        # row and column of every candidate: rows step every `w` candidates, columns wrap around
        rows_of = np.repeat(np.repeat(rect[sel, 0], hs) + _ranges(hs), np.repeat(ws, hs))
        cols_of = np.repeat(rect[sel, 2], cnt) + _ranges(np.repeat(ws, hs))
        pix = rows_of * W + cols_of
        front = zflat[pix] > near_z[face]  # otherwise already hidden
        face, pix, rows_of, cols_of = face[front], pix[front], rows_of[front], cols_of[front]
        if not len(face):
            continue
        xs, ys = xn[cols_of], yn[rows_of]
        den = n[face, 0] * xs + n[face, 1] * ys + n[face, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = n_o[face] / den
        a = t * (e1[face, 0] * xs + e1[face, 1] * ys + e1[face, 2]) - e1_o[face]
        b = t * (e2[face, 0] * xs + e2[face, 1] * ys + e2[face, 2]) - e2_o[face]
        k = visible[face]
        hit = (den < -1e-12) & (t > _NEAR) & (t < zflat[pix]) & (a >= 0) & (a <= faces.face_w[k]) \
            & (b >= 0) & (b <= faces.face_h[k])
        if not hit.any():
            continue
        pix, t, a, b, k = pix[hit], t[hit], a[hit], b[hit], k[hit]
        # z-buffer update: the nearest depth per pixel, exact ties to the lowest face index
        np.minimum.at(zflat, pix, t)
        win = t == zflat[pix]
        pix, a, b, k = pix[win], a[win], b[win], k[win]
        kbest = np.full(zflat.shape, np.iinfo(np.int64).max)
        np.minimum.at(kbest, pix, k)
        win = k == kbest[pix]
        pix = pix[win]
        fflat[pix] = k[win]
        aflat[pix] = a[win]
        bflat[pix] = b[win]


def _ranges(lengths: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(l)`` for every ``l`` in ``lengths`` (vectorised)."""
    total = int(lengths.sum())
    starts = np.cumsum(lengths) - lengths
    return np.arange(total) - np.repeat(starts, lengths)


class _FaceSet:
    """The scene's static faces followed by extra ones (moving cars of one frame): the ``face_*``
    arrays of :meth:`Scene.face_table`, concatenated; static face indices are unchanged."""

    def __init__(self, scene: Scene, extra: dict):
        for key, value in extra.items():
            setattr(self, key, np.concatenate([getattr(scene, key), value]))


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


def render_view(scene: Scene, K: np.ndarray, T_w_cam: np.ndarray, H: int, W: int, *, movers=(),
                specular: bool = False) -> dict:
    """Ray-cast one view.

    Args:
        scene: the :class:`Scene`.
        K: ``(3,3)`` intrinsics; ``T_w_cam``: ``(4,4)`` camera-to-world pose (camera x right, y down,
            z forward); ``H, W``: image size.
        movers: extra :class:`Box` es of this view only (the moving cars of the harder variant); their
            faces get indices after the scene's.
        specular: add view-dependent shading (:data:`SPECULAR_MATERIALS`, wet road patches), which
            breaks the brightness constancy the photometric loss assumes (the harder variant).

    Returns:
        dict with ``rgb (H, W, 3) uint8``, ``rgb_linear (H, W, 3) float32`` (before rounding, may exceed
        1), ``depth (H, W) float32`` camera-z in metres (``inf`` = sky), ``face (H, W) int64`` (face
        index, -1 ground, -2 sky), ``luma (H, W) float32`` in [0, 1], ``moving (H, W) bool`` (pixels of
        ``movers``) and ``faces_tested`` (faces that passed the coarse cull: the per-view cost).
    """
    K = np.asarray(K, dtype=np.float64)
    T = np.asarray(T_w_cam, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be (3,3), got {K.shape}")
    if T.shape != (4, 4):
        raise ValueError(f"T_w_cam must be (4,4), got {T.shape}")
    R, c = T[:3, :3], T[:3, 3]
    f_mean = 0.5 * (K[0, 0] + K[1, 1])
    xn, yn = camera_rays(K, H, W)
    sun = np.asarray(scene.sun, dtype=np.float64)
    sun = sun / np.linalg.norm(sun)

    zbuf = np.full((H, W), np.inf)
    fid = np.full((H, W), -2, dtype=np.int64)
    abuf = np.zeros((H, W))
    bbuf = np.zeros((H, W))

    # --- ground plane z_w = 0: hit where the ray points downwards in the world ---
    dz = R[2, 0] * xn[None, :] + R[2, 1] * yn[:, None] + R[2, 2]  # world z of the ray (H, W)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(dz < -1e-12, -c[2] / dz, np.inf)
    ground = np.isfinite(tg) & (tg > 0)
    zbuf[ground] = tg[ground]
    fid[ground] = -1

    # --- boxes: cull faces, then intersect each face's plane inside its screen rectangle ---
    nf = len(scene.face_w)
    faces = _FaceSet(scene, scene.face_table(movers)) if len(movers) else scene
    n_all = len(faces.face_w)
    faces_tested = 0
    if n_all:
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        # groups whose bounding sphere lies wholly behind, beyond 400 m or outside one side of the view
        # hold only faces that the per-face test below would cull: skipped (the result is the same)
        sc = (scene.group_centre - c) @ R  # (G, 3) camera coordinates
        planes = np.array([[fx, 0, cx], [-fx, 0, (W - 1) - cx], [0, fy, cy], [0, -fy, (H - 1) - cy]])
        planes /= np.linalg.norm(planes, axis=1, keepdims=True)
        r = scene.group_radius
        out_g = (sc[:, 2] + r < _NEAR) | (sc[:, 2] - r > 400.0) | np.any(sc @ planes.T < -r[:, None], axis=1)
        cand = np.nonzero(~out_g)[0]
        cand = np.sort(np.concatenate([scene.group_faces[g] for g in cand])) if len(cand) else np.zeros(0, np.int64)
        cand = np.concatenate([cand, np.arange(nf, n_all)])  # the movers' faces are always tested
        faces_tested = len(cand)
        corners_c = (faces.face_corners[cand] - c) @ R  # (nc, 4, 3) in camera coordinates
        facing = np.einsum("ij,ij->i", faces.face_n[cand], c - faces.face_o[cand]) > 1e-9
        x, y, z = corners_c[..., 0], corners_c[..., 1], corners_c[..., 2]
        outside = (
            np.all(z < _NEAR, axis=1)
            | np.all(fx * x + cx * z < 0, axis=1)                      # left of column 0
            | np.all(fx * x + (cx - (W - 1)) * z > 0, axis=1)          # right of the last column
            | np.all(fy * y + cy * z < 0, axis=1)                      # above row 0
            | np.all(fy * y + (cy - (H - 1)) * z > 0, axis=1)          # below the last row
            | np.all(z > 400.0, axis=1)
        )
        keep = np.nonzero(facing & ~outside)[0]
        if len(keep):
            _cast_faces(faces, cand[keep], corners_c[keep], R, c, K, xn, yn, zbuf, fid, abuf, bbuf)

    rgb = np.zeros((H, W, 3), dtype=np.float32)
    ray_norm = np.sqrt(xn[None, :] ** 2 + yn[:, None] ** 2 + 1.0)  # |(xn, yn, 1)|

    # --- shade box pixels ---
    bm = fid >= 0
    if bm.any():
        k = fid[bm]
        t = zbuf[bm]
        rows, cols = np.nonzero(bm)
        dirs = np.stack([xn[cols], yn[rows], np.ones(len(rows))], axis=1)
        n_cam = faces.face_n[k] @ R
        cos = np.abs(np.einsum("ij,ij->i", n_cam, dirs)) / ray_norm[bm]
        mat = faces.face_mat[k]
        scale = TEXELS_PER_METRE[mat]
        footprint = t * ray_norm[bm] / (f_mean * np.sqrt(np.maximum(cos, 0.03)))  # metres per pixel
        u = (abuf[bm] + faces.face_uv0[k, 0]) * scale
        v = (bbuf[bm] + faces.face_uv0[k, 1]) * scale
        col = scene.textures.sample(mat, u, v, np.log2(footprint * scale))
        # large-scale modulation, anchored to the face (its world-fixed offsets)
        mscale = TEXELS_PER_METRE[Materials.MOD]
        mod = scene.textures.sample_level(Materials.MOD, (abuf[bm] + faces.face_uv0[k, 0] + 7.3 * k) * mscale,
                                          (bbuf[bm] + faces.face_uv0[k, 1]) * mscale, _MOD_LEVEL)
        rgb[bm] = col * mod * faces.face_colour[k]
        if specular:
            view = -(dirs @ R.T) / ray_norm[bm][:, None]  # unit, world, from the surface to the camera
            rgb[bm] += _specular_boxes(faces, k, view, sun, scene.sky_horizon)

    # --- shade ground pixels ---
    gm = fid == -1
    if gm.any():
        rows, cols = np.nonzero(gm)
        t = zbuf[gm]
        dirs = np.stack([xn[cols], yn[rows], np.ones(len(rows))], axis=1)
        hit = c[None, :2] + t[:, None] * (dirs @ R[:2, :].T)  # world x, y of the hit
        cos = np.abs(dz[gm]) / ray_norm[gm]
        footprint = t * ray_norm[gm] / (f_mean * np.sqrt(np.maximum(cos, 0.03)))
        rgb[gm] = _shade_ground(scene, hit, footprint)
        if specular:
            # wet patches: darker, and mirror the sky by a Schlick-Fresnel factor of the viewing angle
            wet = _wet_patches(scene, hit)[:, None].astype(np.float32)
            fresnel = (0.02 + 0.98 * (1.0 - cos) ** 5)[:, None].astype(np.float32)
            sky = np.asarray(scene.sky_horizon, dtype=np.float32)
            rgb[gm] = rgb[gm] * (1 - 0.45 * wet) + wet * fresnel * sky

    # --- sky: a gradient over elevation plus faint clouds, both functions of the ray direction only ---
    sm = fid == -2
    if sm.any():
        rows, cols = np.nonzero(sm)
        dirs = np.stack([xn[cols], yn[rows], np.ones(len(rows))], axis=1) @ R.T
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        elev = np.arcsin(np.clip(dirs[:, 2], -1, 1))
        azim = np.arctan2(dirs[:, 1], dirs[:, 0])
        w = np.clip(elev / 0.6, 0, 1)[:, None] ** 0.7
        base = (1 - w) * np.asarray(scene.sky_horizon) + w * np.asarray(scene.sky_zenith)
        sc = TEXELS_PER_METRE[Materials.CLOUDS]
        clouds = scene.textures.sample_level(Materials.CLOUDS, azim * sc, np.tan(np.clip(elev, 0.0, 1.2)) * sc * 3.0,
                                             int(np.clip(round(math.log2(sc / f_mean * 3.0)), 0, _LEVELS - 1)))
        rgb[sm] = base * (0.92 + 0.16 * clouds)

    rgb8 = np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8)
    luma = (rgb8.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)) / 255.0
    return {"rgb": rgb8, "rgb_linear": rgb, "depth": zbuf.astype(np.float32), "face": fid, "luma": luma,
            "moving": fid >= nf, "faces_tested": faces_tested}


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


# ----------------------------------------------------------------------------------------------------
# trajectories
# ----------------------------------------------------------------------------------------------------
def _smooth_interp(n: int, idx: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Values at ``0..n-1`` through control points ``(idx, values)`` with cosine easing in between."""
    t = np.arange(n, dtype=np.float64)
    k = np.clip(np.searchsorted(idx, t, side="right") - 1, 0, len(idx) - 2)
    a = np.clip((t - idx[k]) / (idx[k + 1] - idx[k]), 0, 1)
    w = 0.5 - 0.5 * np.cos(np.pi * a)
    return values[k] * (1 - w) + values[k + 1] * w


def _turn_profile(s: np.ndarray, centre: float, angle: float, length: float, ramp: float = 0.3) -> np.ndarray:
    """Curvature (1/m) of a turn by ``angle`` radians over ``length`` metres of arc centred at ``centre``.

    Trapezoidal in arc length (ramps of ``ramp * length`` at both ends, like a clothoid entry), so the
    heading changes smoothly and the integral is exactly ``angle``.
    """
    x = (s - (centre - length / 2)) / length  # 0..1 across the turn
    r = ramp
    shape = np.clip(np.minimum(x / r, (1 - x) / r), 0, 1)
    area = 1 - r  # integral of the trapezoid over x in [0, 1]
    return shape * angle / (length * area)


@dataclass
class DrivePlan:
    """Random choices for one drive (see :func:`plan_drive`).

    ``frame_s (N,)`` arc length of each frame along ``path``; ``T_w_cam (N,4,4)`` camera-2-to-world poses;
    ``speeds (N-1,)`` metres between consecutive frames; ``turns`` list of (centre s, angle rad, length m).
    """

    path: Path2D
    frame_s: np.ndarray
    T_w_cam: np.ndarray
    speeds: np.ndarray
    turns: list
    s_range: tuple


def _integrate_path(s: np.ndarray, kappa: np.ndarray, heading0: float, i0: int):
    """Positions ``(M, 2)`` and heading ``(M,)`` from curvature ``kappa (M,)`` on the uniform arc-length
    grid ``s (M,)`` (trapezoidal rule); grid point ``i0`` (s = 0, the first frame) sits at the origin
    with heading ``heading0``."""
    ds = float(s[1] - s[0])
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
    heading = heading - heading[i0] + heading0
    step = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (step[1:] + step[:-1]) * ds, axis=0)])
    return xy - xy[i0], heading


def _plan_train_route(rng: np.random.Generator, steps: int, kind: str):
    """Speeds ``(steps,)``, turns and curvature of a short train/val drive (or a short test drive):
    gentle curves, 0-2 turns of 30-90 deg (test: one 65-90 deg turn plus a milder one back), a
    near-static stop in most train drives. -> ``(v, turns, s, kappa, s_lo, s_hi)``."""
    # --- speed profile (metres per frame at 10 Hz) ---
    for _ in range(100):
        n_ctrl = max(2, steps // 14 + 2)
        idx = np.linspace(0, steps - 1, n_ctrl) + np.r_[0, rng.uniform(-3, 3, n_ctrl - 2), 0]
        idx = np.sort(np.clip(idx, 0, steps - 1))
        idx[-1] = max(idx[-1], idx[-2] + 1)
        vals = rng.uniform(0.3, 1.5, n_ctrl)
        v = _smooth_interp(steps, idx, vals)
        if kind != "test" or (v.max() - v.min() > 0.8 and v.min() < 0.55):
            break
    if kind != "test" and rng.random() < 0.75 and steps > 30:
        # a near-static stop (waiting at a crossing): the car almost halts for 6-10 frames
        start = int(rng.integers(8, steps - 20))
        length = int(rng.integers(6, 11))
        ramp = 4
        t = np.arange(steps)
        w = np.clip(np.minimum((t - start + ramp) / ramp, (start + length + ramp - t) / ramp), 0, 1)
        v = v * (1 - w) + rng.uniform(0.0, 0.04) * w
    total = float(np.sum(v))

    # --- curvature along the arc length ---
    s_lo, s_hi = -45.0, total + 110.0
    ds = 0.25
    s = np.arange(s_lo, s_hi + ds, ds)
    amp = rng.uniform(0.0, 1.0 / 250.0)
    kappa = amp * np.sin(2 * np.pi * s / rng.uniform(60, 160) + rng.uniform(0, 2 * np.pi))
    turns = []
    if kind == "test":
        sign = rng.choice([-1.0, 1.0])
        length = rng.uniform(32, 40)
        centre = rng.uniform(0.4, 0.6) * total
        turns.append((centre, sign * np.deg2rad(rng.uniform(65, 90)), length))
        # a milder turn the other way, away from the first (either earlier or later)
        centre2 = centre + rng.choice([-1, 1]) * (length / 2 + rng.uniform(20, 30))
        if centre2 < 10 or centre2 > total + 30:
            centre2 = centre - np.sign(centre2 - centre) * (length / 2 + 25)
        turns.append((centre2, -sign * np.deg2rad(rng.uniform(25, 45)), rng.uniform(25, 32)))
    else:
        n_turns = int(rng.choice([0, 1, 1, 2]))
        for _ in range(n_turns):
            for _try in range(20):
                length = rng.uniform(25, 42)
                centre = rng.uniform(0.1, 1.0) * total
                if all(abs(centre - c) > (length + L) / 2 + 5 for c, _, L in turns):
                    turns.append((centre, rng.choice([-1.0, 1.0]) * np.deg2rad(rng.uniform(30, 90)), length))
                    break
    for centre, angle, length in turns:
        kappa = kappa + _turn_profile(s, centre, angle, length)
    return v, turns, s, kappa, s_lo, s_hi


#: Long test drives (the odometry sequences) keep the per-frame heading change below this by slowing
#: down in turns, as a driver does (3.5 deg at 10 Hz; KITTI's sequences stay mostly below ~4 deg).
_MAX_YAW_PER_FRAME = np.deg2rad(3.5)
#: Frames from which a test drive is long: it gets a route of many turns (both ways, an S-bend),
#: slow stretches and a path length long enough for the KITTI devkit's 100..800 m segments.
LONG_DRIVE_FRAMES = 300
#: Parts of a long route more than this arc length apart stay this far from each other (metres), so the
#: street of one part never runs through the buildings of another (the layout has no junctions).
_ROUTE_SEPARATION = (150.0, 75.0)


def _route_turns(rng: np.random.Generator, length: float) -> list:
    """Turns ``(centre s, angle rad, arc length m)`` of a long route of about ``length`` metres:
    junction turns of 45-95 deg and S-bends (two 25-50 deg turns the opposite ways, 4-15 m apart),
    straights of 45-130 m in between; turn directions switch with probability 0.65. At least one
    S-bend, and single turns both ways."""
    turns, events = [], []
    s = rng.uniform(30, 60)
    sign = rng.choice([-1.0, 1.0])
    while s < length - 40:
        if rng.random() < 0.65:
            sign = -sign
        if rng.random() < 0.3:
            a1, a2 = np.deg2rad(rng.uniform(25, 50, 2))
            l1, l2 = rng.uniform(18, 28, 2)
            gap = rng.uniform(4, 15)
            events.append(("s", [(s + l1 / 2, sign * a1, l1), (s + l1 + gap + l2 / 2, -sign * a2, l2)]))
            s += l1 + gap + l2
        else:
            L = rng.uniform(22, 40)
            events.append(("j", [(s + L / 2, sign * np.deg2rad(rng.uniform(45, 95)), L)]))
            s += L
        s += rng.uniform(45, 130)
    if len(events) >= 3:
        kinds = [k for k, _ in events]
        if "s" not in kinds:  # make the middle junction turn an S-bend of the same extent
            k = len(events) // 2
            c, a, L = events[k][1][0]
            h = L / 2
            events[k] = ("s", [(c - h / 2 - 2, a * 0.5, h), (c + h / 2 + 2, -a * 0.5, h)])
        singles = [t[0][1] for k, t in events if k == "j"]
        if singles and (min(singles) > 0 or max(singles) < 0):  # all junction turns one way: flip one
            k = [i for i, (kind, _) in enumerate(events) if kind == "j"][len(singles) // 2]
            c, a, L = events[k][1][0]
            events[k] = ("j", [(c, -a, L)])
    for _, ts in events:
        turns.extend(ts)
    return turns


def _plan_long_route(rng: np.random.Generator, steps: int):
    """Speeds ``(steps,)``, turns and curvature of a long test drive -> ``(v, turns, s, kappa, s_lo, s_hi)``.

    The route (turns on an arc-length grid) is drawn first and redrawn until no two parts of it come
    closer than :data:`_ROUTE_SEPARATION`; then the speed: a random cruise profile (0.9-1.75 m/frame
    control points every 12-20 frames), one or two slow stretches (0.35-0.6 m/frame, "traffic"), and
    a limit that keeps the heading change per frame below :data:`_MAX_YAW_PER_FRAME` (the car slows
    down from 12 m before a bend), smoothed over 7 frames.
    """
    expected = 1.12 * steps  # metres; turns are placed over this, the path runs straight beyond it
    s_lo, s_hi = -45.0, 1.9 * steps + 110.0  # speeds are capped at 1.75 m/frame < 1.9
    ds = 0.25
    s = np.arange(s_lo, s_hi + ds, ds)
    i0 = int(round(-s_lo / ds))
    amp = rng.uniform(0.0, 1.0 / 400.0)
    base_kappa = amp * np.sin(2 * np.pi * s / rng.uniform(80, 200) + rng.uniform(0, 2 * np.pi))
    min_sep, sep = _ROUTE_SEPARATION
    for _ in range(200):
        turns = _route_turns(rng, expected)
        kappa = base_kappa.copy()
        for centre, angle, length in turns:
            kappa = kappa + _turn_profile(s, centre, angle, length)
        xy = _integrate_path(s, kappa, 0.0, i0)[0][::20]  # every 5 m (distances do not depend on the heading)
        far = np.abs(s[::20][:, None] - s[::20][None, :]) > min_sep
        d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
        if not np.any(far & (d2 < sep ** 2)):
            break
    else:  # pragma: no cover - the draw above succeeds within a few tries
        raise RuntimeError("could not draw a long route that keeps clear of itself")

    # speed limit from the curvature ahead (12 m) and behind (4 m): yaw per frame = v * |kappa|
    win = int(16 / ds) + 1
    padded = np.pad(np.abs(kappa), (int(4 / ds), int(12 / ds)), mode="edge")
    ahead = np.lib.stride_tricks.sliding_window_view(padded, win)
    v_limit = _MAX_YAW_PER_FRAME / np.maximum(ahead.max(axis=1), 1e-9)
    t = np.arange(steps)
    for attempt in range(100):
        n_ctrl = max(2, steps // int(rng.integers(12, 21)) + 2)
        idx = np.linspace(0, steps - 1, n_ctrl) + np.r_[0, rng.uniform(-3, 3, n_ctrl - 2), 0]
        idx = np.sort(np.clip(idx, 0, steps - 1))
        idx[-1] = max(idx[-1], idx[-2] + 1)
        cruise = _smooth_interp(steps, idx, rng.uniform(0.9, 1.75, n_ctrl))
        for _slow in range(int(rng.integers(1, 3))):
            start, length, ramp = int(rng.integers(20, steps - 80)), int(rng.integers(25, 50)), 8
            w = np.clip(np.minimum((t - start + ramp) / ramp, (start + length + ramp - t) / ramp), 0, 1)
            cruise = cruise * (1 - w) + rng.uniform(0.35, 0.6) * w
        v = np.empty(steps)
        pos = 0.0
        for i in range(steps):  # forward integration: the limit depends on where the car is
            v[i] = min(cruise[i], float(np.interp(pos, s, v_limit)))
            pos += v[i]
        v = np.convolve(np.pad(v, 3, mode="edge"), np.array([1, 2, 3, 4, 3, 2, 1]) / 16.0, mode="valid")
        if float(v.sum()) >= 0.95 * expected and v.min() < 0.6 and v.max() > 1.3:
            break
    return v, turns, s, kappa, s_lo, s_hi


def plan_drive(rng: np.random.Generator, n_frames: int, kind: str, camera_height: float = 1.65) -> DrivePlan:
    """Draw a camera trajectory: speed profile, curving path with turns, small pitch/roll/yaw jitter.

    ``kind``: ``"train"``/``"val"`` (gentle curves, 0-2 turns of 30-90 deg, usually a near-static stop) or
    ``"test"``. A test drive of at least :data:`LONG_DRIVE_FRAMES` frames is a long route (see
    :func:`_plan_long_route`: many turns both ways, an S-bend, slow stretches, ~1.1 m/frame on
    average); a shorter one has one 65-90 deg turn over ~30-40 m plus a milder one back, speeds 0.3-1.5
    m/frame.
    """
    if n_frames < 4:
        raise ValueError(f"n_frames must be >= 4, got {n_frames}")
    steps = n_frames - 1
    if kind == "test" and n_frames >= LONG_DRIVE_FRAMES:
        v, turns, s, kappa, s_lo, s_hi = _plan_long_route(rng, steps)
    else:
        v, turns, s, kappa, s_lo, s_hi = _plan_train_route(rng, steps, kind)
    frame_s = np.concatenate([[0.0], np.cumsum(v)])
    heading0 = rng.uniform(-np.pi, np.pi)
    # integrate heading and position from s = 0 (the first frame sits at the origin)
    path = Path2D(s, *_integrate_path(s, kappa, heading0, int(round(-s_lo / (s[1] - s[0])))))

    # --- camera poses: on the lane with a slow lateral drift, jitter as functions of arc length ---
    def wobble(amplitude, wavelengths):
        out = np.zeros_like(frame_s)
        for lam in wavelengths:
            out += np.sin(2 * np.pi * frame_s / lam + rng.uniform(0, 2 * np.pi))
        return amplitude * out / len(wavelengths)

    lateral = wobble(0.25, rng.uniform(30, 80, 2))
    pitch = wobble(np.deg2rad(0.6), rng.uniform(4, 20, 3))
    roll = wobble(np.deg2rad(0.4), rng.uniform(5, 25, 3))
    yaw = wobble(np.deg2rad(0.5), rng.uniform(10, 40, 2))
    height = camera_height + wobble(0.01, rng.uniform(3, 10, 2))
    pos, psi = path.at(frame_s)
    T = np.zeros((n_frames, 4, 4))
    for i in range(n_frames):
        f = np.array([math.cos(psi[i]), math.sin(psi[i]), 0.0])
        left = np.array([-math.sin(psi[i]), math.cos(psi[i]), 0.0])
        R0 = np.stack([-left, np.array([0.0, 0.0, -1.0]), f], axis=1)  # columns: camera x, y, z in world
        R = R0 @ rx(pitch[i]) @ ry(yaw[i]) @ rz(roll[i])
        T[i, :3, :3] = R
        T[i, :3, 3] = [pos[i, 0] + lateral[i] * left[0], pos[i, 1] + lateral[i] * left[1], height[i]]
        T[i, 3, 3] = 1.0
    return DrivePlan(path=path, frame_s=frame_s, T_w_cam=T, speeds=v, turns=turns, s_range=(s_lo, s_hi))


# ----------------------------------------------------------------------------------------------------
# street layout
# ----------------------------------------------------------------------------------------------------
_FACADE_TINTS = {
    Materials.BRICK: [(1.0, 1.0, 1.0), (0.9, 0.95, 1.0), (1.05, 0.95, 0.85), (0.8, 0.8, 0.8)],
    Materials.PLASTER: [(1.0, 0.95, 0.8), (0.95, 0.8, 0.75), (0.8, 0.9, 1.0), (1.0, 1.0, 1.0), (0.85, 0.95, 0.8)],
    Materials.PANEL: [(1.0, 1.0, 1.0), (0.85, 0.85, 0.9), (1.0, 0.95, 0.85)],
}
_CAR_COLOURS = [(0.85, 0.1, 0.1), (0.1, 0.2, 0.7), (0.95, 0.95, 0.95), (0.15, 0.15, 0.15), (0.7, 0.72, 0.75),
                (0.1, 0.45, 0.2), (0.9, 0.75, 0.1), (0.45, 0.2, 0.1)]
_CRATE_COLOURS = [(0.75, 0.55, 0.3), (0.2, 0.5, 0.25), (0.2, 0.35, 0.7), (0.55, 0.55, 0.55), (0.8, 0.4, 0.1)]
_SIGN_COLOURS = [(0.9, 0.1, 0.1), (0.1, 0.3, 0.85), (0.95, 0.8, 0.1)]


def _footprint_points(center, yaw, L, W, step=1.0):
    """Points ``(M, 2)`` along the outline of a rotated rectangle (corners included)."""
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.array([(-L / 2, -W / 2), (L / 2, -W / 2), (L / 2, W / 2), (-L / 2, W / 2)])
    pts = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(a + np.linspace(0, 1, n)[:-1, None] * (b - a))
    p = np.concatenate(pts)
    return np.asarray(center) + np.stack([p[:, 0] * c - p[:, 1] * s, p[:, 0] * s + p[:, 1] * c], axis=1)


def _place(path: Path2D, s_c: float, d_c: float, yaw_offset: float = 0.0):
    """World centre and yaw of an object at path coordinates ``(s_c, d_c)``, aligned with the road."""
    p, h = path.at(np.array([s_c]))
    h = float(h[0])
    centre = p[0] + d_c * np.array([-math.sin(h), math.cos(h)])
    return (float(centre[0]), float(centre[1])), h + yaw_offset


def _clear(path: Path2D, centre, yaw, L, W, side: int, d_min: float) -> bool:
    """True if the footprint stays on its side of the road at least ``d_min`` from the centre line."""
    pts = _footprint_points(centre, yaw, L, W)
    if path.min_distance(pts).min() < d_min:
        return False
    _, d = path.to_path_coords(pts)
    return bool(np.all(side * d >= d_min - 0.05))


def make_layout(rng: np.random.Generator, plan: DrivePlan, road: RoadStyle) -> list:
    """Buildings, parked cars, poles with signs and crates along ``plan.path`` -> list of :class:`Box`."""
    path = plan.path
    s_lo, s_hi = plan.s_range
    boxes: list[Box] = []
    kappa_at = lambda s: abs(np.interp(s + 0.5, path.s, path.heading_unwrapped) -
                             np.interp(s - 0.5, path.s, path.heading_unwrapped))

    for side, kerb in ((-1, road.road_right), (1, road.road_left)):
        walk_out = abs(kerb) + road.sidewalk
        # --- front row of buildings ---
        s = s_lo
        while s < s_hi:
            length = rng.uniform(6, 20)
            setback = rng.uniform(0.3, 5.0) if rng.random() > 0.15 else rng.uniform(6, 12)
            depth = rng.uniform(8, 14)
            height = rng.uniform(4.5, 16)
            mat = int(rng.choice([Materials.BRICK, Materials.PLASTER, Materials.PANEL]))
            tints = _FACADE_TINTS[mat]
            tint = np.array(tints[rng.integers(len(tints))]) * rng.uniform(0.85, 1.1)
            d_front = walk_out + setback
            centre, yaw = _place(path, s + length / 2, side * (d_front + depth / 2))
            for _try in range(3):  # on the inside of a turn, shorten the building until it fits
                if _clear(path, centre, yaw, length, depth, side, walk_out + 0.2):
                    boxes.append(Box(centre, 0.0, yaw, (length, depth, height), mat, Materials.ROOF,
                                     tuple(tint), u_offset=rng.uniform(0, 3)))
                    break
                length *= 0.6
                centre, yaw = _place(path, s + length / 2, side * (d_front + depth / 2))
            gap = rng.uniform(0.0, 2.5) if rng.random() > 0.12 else rng.uniform(6, 12)
            s += length + gap
        # --- back row: tall blocks that fill the gaps so that side streets show facades, not void ---
        s = s_lo
        while s < s_hi:
            length = rng.uniform(12, 30)
            d_front = walk_out + rng.uniform(18, 30)
            depth = rng.uniform(10, 20)
            mat = int(rng.choice([Materials.PLASTER, Materials.PANEL, Materials.BRICK]))
            tints = _FACADE_TINTS[mat]
            tint = np.array(tints[rng.integers(len(tints))]) * rng.uniform(0.8, 1.0)
            centre, yaw = _place(path, s + length / 2, side * (d_front + depth / 2))
            if _clear(path, centre, yaw, length, depth, side, walk_out + 6):
                boxes.append(Box(centre, 0.0, yaw, (length, depth, rng.uniform(10, 24)), mat, Materials.ROOF,
                                 tuple(tint), u_offset=rng.uniform(0, 3)))
            s += length + rng.uniform(0, 3)
        # --- parked cars in the parking strip along the kerb ---
        d_car = kerb - side * 1.0
        s = s_lo + rng.uniform(0, 8)
        while s < s_hi:
            L, Wd = rng.uniform(3.8, 4.8), rng.uniform(1.7, 1.9)
            if rng.random() < 0.6 and kappa_at(s) < 0.012:
                centre, yaw = _place(path, s + L / 2, d_car, rng.uniform(-0.04, 0.04))
                if _clear(path, centre, yaw, L, Wd, side, 1.8):
                    colour = np.array(_CAR_COLOURS[rng.integers(len(_CAR_COLOURS))])
                    h_body = rng.uniform(0.65, 0.85)
                    boxes.append(Box(centre, 0.12, yaw, (L - 0.3, Wd - 0.1, 0.3), Materials.TYRE))
                    boxes.append(Box(centre, 0.35, yaw, (L, Wd, h_body), Materials.CAR_BODY, Materials.CAR_BODY,
                                     tuple(colour), u_offset=rng.uniform(0, 4.5)))
                    cab_shift = rng.uniform(-0.4, 0.1) * L / 4
                    c, sn = math.cos(yaw), math.sin(yaw)
                    cab_centre = (centre[0] + cab_shift * c, centre[1] + cab_shift * sn)
                    boxes.append(Box(cab_centre, 0.35 + h_body, yaw, (L * rng.uniform(0.45, 0.6), Wd - 0.2,
                                     rng.uniform(0.45, 0.6)), Materials.CAR_CABIN, Materials.CAR_BODY,
                                     tuple(0.5 + 0.5 * colour), u_offset=rng.uniform(0, 4.5)))
            s += L + rng.uniform(0.8, 5.0)
        # --- poles (street lights) with occasional traffic signs, on the sidewalk ---
        d_pole = kerb + side * 0.5
        s = s_lo + rng.uniform(0, 10)
        while s < s_hi:
            centre, yaw = _place(path, s, d_pole)
            h = rng.uniform(4.0, 7.0)
            boxes.append(Box(centre, 0.0, yaw, (0.18, 0.18, h), Materials.METAL, Materials.METAL, (0.8, 0.82, 0.85)))
            if rng.random() < 0.5:
                # a plate facing oncoming traffic (its -x face looks back along the road)
                colour = _SIGN_COLOURS[rng.integers(len(_SIGN_COLOURS))]
                boxes.append(Box(centre, rng.uniform(2.0, 2.6), yaw, (0.04, 0.6, 0.6), Materials.SIGN,
                                 Materials.METAL, colour))
            s += rng.uniform(12, 30)
        # --- crates and bins on the sidewalk ---
        s = s_lo + rng.uniform(0, 10)
        while s < s_hi:
            size = rng.uniform(0.5, 1.2)
            d_box = kerb + side * rng.uniform(0.9, road.sidewalk - 0.4)
            centre, yaw = _place(path, s, d_box, rng.uniform(-0.5, 0.5))
            if _clear(path, centre, yaw, size, size, side, abs(kerb)):
                colour = _CRATE_COLOURS[rng.integers(len(_CRATE_COLOURS))]
                boxes.append(Box(centre, 0.0, yaw, (size, size * rng.uniform(0.7, 1.2), size * rng.uniform(0.6, 1.3)),
                                 Materials.CRATE, Materials.CRATE, colour, u_offset=rng.uniform(0, 2)))
            s += rng.uniform(6, 25)
    return boxes


@dataclass
class MovingCar:
    """A car driving along the road (the harder variant): it breaks the static-scene assumption.

    ``s (N,)``: arc length of its centre at each frame (``nan``: not there); ``d``: lateral offset in
    path coordinates; ``oncoming``: drives against the camera's direction. The body is the parked
    cars' three boxes (tyres, body, cabin), textured in its own face coordinates (rigid motion).
    """

    s: np.ndarray
    d: float
    oncoming: bool
    length: float
    width: float
    h_body: float
    cab_length: float
    cab_height: float
    cab_shift: float
    colour: tuple
    u_offset: float

    def boxes(self, path: Path2D, i: int) -> list:
        """Its boxes at frame ``i`` (empty when it is not there)."""
        s = float(self.s[i])
        if not math.isfinite(s):
            return []
        centre, yaw = _place(path, s, self.d, math.pi if self.oncoming else 0.0)
        colour = np.asarray(self.colour)
        c, sn = math.cos(yaw), math.sin(yaw)
        cab = (centre[0] + self.cab_shift * c, centre[1] + self.cab_shift * sn)
        return [
            Box(centre, 0.12, yaw, (self.length - 0.3, self.width - 0.1, 0.3), Materials.TYRE),
            Box(centre, 0.35, yaw, (self.length, self.width, self.h_body), Materials.CAR_BODY, Materials.CAR_BODY,
                tuple(colour), u_offset=self.u_offset),
            Box(cab, 0.35 + self.h_body, yaw, (self.cab_length, self.width - 0.2, self.cab_height),
                Materials.CAR_CABIN, Materials.CAR_BODY, tuple(0.5 + 0.5 * colour), u_offset=self.u_offset),
        ]


def make_movers(rng: np.random.Generator, plan: DrivePlan, road: RoadStyle | None = None) -> list:
    """A few :class:`MovingCar` s for ``plan`` (about one per 40 frames, at least one).

    Two kinds, drawn 40/60: a car ahead in the camera's lane whose gap follows the camera (8-35 m,
    changing smoothly, so it never collides and moves little in the image: the classic "infinite
    depth" case), and oncoming cars in the other lane (0.6-1.4 m/frame towards the camera), each for a
    window of 30-120 frames.
    """
    road = RoadStyle() if road is None else road
    n = len(plan.frame_s)
    d_oncoming = 0.5 * (road.centre_line + road.road_left) + 0.25  # between the centre line and parked cars
    movers = []
    for _ in range(max(1, int(round(n / 40)))):
        L, Wd = rng.uniform(3.8, 4.8), rng.uniform(1.7, 1.9)
        start = int(rng.integers(0, max(1, n - 10)))
        window = int(rng.integers(30, 121))
        frames = np.arange(n)
        active = (frames >= start) & (frames < start + window)
        if rng.random() < 0.4:
            phase, period = rng.uniform(0, 2 * np.pi), rng.uniform(30, 90)
            gap = 21.5 + 13.5 * np.sin(2 * np.pi * frames / period + phase)
            s, d, oncoming = plan.frame_s + gap, 0.0, False
        else:
            speed = rng.uniform(0.6, 1.4)
            s0 = plan.frame_s[min(start, n - 1)] + rng.uniform(40, 90)
            s, d, oncoming = s0 - speed * (frames - start), d_oncoming, True
        s = np.where(active & (s > plan.s_range[0] + 5) & (s < plan.s_range[1] - 5), s, np.nan)
        movers.append(MovingCar(s=s, d=d, oncoming=oncoming, length=L, width=Wd, h_body=rng.uniform(0.65, 0.85),
                                cab_length=L * rng.uniform(0.45, 0.6), cab_height=rng.uniform(0.45, 0.6),
                                cab_shift=rng.uniform(-0.4, 0.1) * L / 4,
                                colour=tuple(_CAR_COLOURS[rng.integers(len(_CAR_COLOURS))]),
                                u_offset=rng.uniform(0, 4.5)))
    return movers


def make_scene(rng: np.random.Generator, plan: DrivePlan, road: RoadStyle | None = None) -> Scene:
    """A full street scene around ``plan``: textures, layout, sun and sky colours drawn from ``rng``."""
    road = RoadStyle() if road is None else road
    textures = make_texture_bank(rng)
    boxes = make_layout(rng, plan, road)
    az, el = rng.uniform(0, 2 * np.pi), np.deg2rad(rng.uniform(30, 65))
    sun = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    return Scene(textures=textures, boxes=boxes, path=plan.path, road=road, sun=sun,
                 tex_offset=tuple(rng.uniform(0, 1000, 2)))
