"""Textures of the miniature scenes: one procedural tile per material, sampled from mip pyramids.

Every surface carries high-contrast, multi-scale texture (noise octaves, bricks, tiles, windows), because
the unsupervised losses collapse on bland images; the tiles are sampled with trilinear filtering at the
pixel's footprint (:meth:`TextureBank.sample`), so that a moving camera sees no aliasing flicker.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["TEX_SIZE", "MIP_LEVELS", "Materials", "TEXELS_PER_METRE", "TextureBank", "make_texture_bank"]


TEX_SIZE = 256  # texels per side of every texture tile (a power of two: wrap-around with a bit mask)
MIP_LEVELS = int(math.log2(TEX_SIZE)) + 1  # mip levels 256, 128, ..., 1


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
            for _ in range(1, MIP_LEVELS):
                t = pyramid[-1]
                pyramid.append(0.25 * (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2]))
            self.levels.append([np.ascontiguousarray(p, dtype=np.float32) for p in pyramid])
        self.atlas = [
            np.ascontiguousarray(np.concatenate(
                [np.pad(self.levels[m][l], ((1, 1), (1, 1), (0, 0)), mode="wrap") for m in range(self.count)]))
            for l in range(MIP_LEVELS)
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
        lod = np.clip(np.asarray(lod, dtype=np.float64), 0.0, MIP_LEVELS - 1.0)
        l0 = np.minimum(np.floor(lod).astype(np.int64), MIP_LEVELS - 2)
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
