"""Drive planning: the road's curvature and the car's speed along it -> the camera poses of every frame.

Training drives are short stretches with gentle turns and some near-static frames; the held-out test
drives are long routes (~1 km) with several turns, so that the KITTI devkit's 100..800 m segments exist.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..data.rotation import rx, ry, rz
from .scene import Path2D

__all__ = ["DrivePlan", "LONG_DRIVE_FRAMES", "plan_drive"]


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
