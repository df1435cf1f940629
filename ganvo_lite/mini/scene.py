"""A miniature street scene: the road's centre line, boxes (buildings, cars, poles, signs, crates), their
faces, and the random street layout along a planned drive.

The world (metres, right-handed) has ``x, y`` on the ground and ``z`` up; the road surface is the plane
``z = 0``; boxes are axis-aligned in yaw. Colours are functions of the world point alone (textures anchored
to the surfaces, constant Lambertian light), which is what makes the photometric loss a fair judge.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .textures import Materials, TextureBank, make_texture_bank

__all__ = ["Path2D", "RoadStyle", "Box", "Scene", "make_layout", "MovingCar", "make_movers", "make_scene"]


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


_CULL_CELL = 40.0  # metres: ground cells that group faces for a first, coarse view-frustum test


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
