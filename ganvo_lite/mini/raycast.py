"""A vectorised numpy ray caster for the miniature scenes (no GPU, no OpenGL): one view -> colour, depth, ids.

Pixel convention: pixel ``(row r, column c)`` is the ray through ``K^-1 [c, r, 1]`` (integer pixel
coordinates are pixel centres, the convention of the library's ``pixel_grid``). The returned depth is the
camera ``z`` of that ray's first hit (not the ray length), ``inf`` for the sky.

:func:`render_view` runs four steps: :func:`cast_ground` (the road plane), :func:`cast_boxes` (coarse cull
of face groups, per-face cull, z-buffered face intersection), then the shading of each kind of pixel
(:mod:`.shading`), then 8-bit colour and luminance.
"""
from __future__ import annotations

import numpy as np

from .scene import Scene
from .shading import shade_box_pixels, shade_ground_pixels, shade_sky_pixels

__all__ = ["camera_rays", "cast_ground", "cast_boxes", "render_view"]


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


def cast_ground(R: np.ndarray, c: np.ndarray, xn: np.ndarray, yn: np.ndarray, zbuf: np.ndarray,
                fid: np.ndarray) -> np.ndarray:
    """Hit the ground plane ``z_w = 0`` wherever the ray points downwards in the world: writes the depth into
    ``zbuf (H, W)`` and ``-1`` into ``fid (H, W)`` there. ``R (3, 3)``, ``c (3,)``: the camera-to-world rotation
    and centre. Returns ``dz (H, W)``, the world z of every ray (unit camera z), which the ground shading needs."""
    dz = R[2, 0] * xn[None, :] + R[2, 1] * yn[:, None] + R[2, 2]  # world z of the ray (H, W)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(dz < -1e-12, -c[2] / dz, np.inf)
    ground = np.isfinite(tg) & (tg > 0)
    zbuf[ground] = tg[ground]
    fid[ground] = -1
    return dz


def cast_boxes(scene: Scene, faces, K: np.ndarray, R: np.ndarray, c: np.ndarray, xn: np.ndarray, yn: np.ndarray,
               zbuf: np.ndarray, fid: np.ndarray, abuf: np.ndarray, bbuf: np.ndarray) -> int:
    """Z-buffer the box faces into the buffers (``(H, W)`` each: depth, face index, face coordinates a, b).

    ``faces``: the scene, or the scene plus one view's moving cars (their faces after the scene's, always
    tested). First a coarse cull of the scene's face groups (bounding spheres wholly behind, beyond 400 m
    or outside one side of the view), then a per-face cull (back faces, faces outside the view), then the
    intersection of each remaining face's plane inside its screen rectangle. Returns the number of faces
    that passed the coarse cull (the per-view cost).
    """
    H, W = zbuf.shape
    nf, n_all = len(scene.face_w), len(faces.face_w)
    if not n_all:
        return 0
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
    return len(cand)


def render_view(scene: Scene, K: np.ndarray, T_w_cam: np.ndarray, H: int, W: int, *, movers=(),
                specular: bool = False) -> dict:
    """Ray-cast one view.

    Args:
        scene: the :class:`~ganvo_lite.mini.scene.Scene`.
        K: ``(3,3)`` intrinsics; ``T_w_cam``: ``(4,4)`` camera-to-world pose (camera x right, y down,
            z forward); ``H, W``: image size.
        movers: extra :class:`~ganvo_lite.mini.scene.Box` es of this view only (the moving cars of the harder
            variant); their faces get indices after the scene's.
        specular: add view-dependent shading (:data:`~ganvo_lite.mini.shading.SPECULAR_MATERIALS`, wet road
            patches), which breaks the brightness constancy the photometric loss assumes (the harder variant).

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
    xn, yn = camera_rays(K, H, W)

    # --- visibility: depth, face index (-1 ground, -2 sky) and face coordinates of every pixel ---
    zbuf = np.full((H, W), np.inf)
    fid = np.full((H, W), -2, dtype=np.int64)
    abuf = np.zeros((H, W))
    bbuf = np.zeros((H, W))
    dz = cast_ground(R, c, xn, yn, zbuf, fid)
    faces = _FaceSet(scene, scene.face_table(movers)) if len(movers) else scene
    faces_tested = cast_boxes(scene, faces, K, R, c, xn, yn, zbuf, fid, abuf, bbuf)

    # --- colour of each kind of pixel ---
    rgb = np.zeros((H, W, 3), dtype=np.float32)
    ray_norm = np.sqrt(xn[None, :] ** 2 + yn[:, None] ** 2 + 1.0)  # |(xn, yn, 1)|
    rays = dict(K=K, R=R, c=c, xn=xn, yn=yn, ray_norm=ray_norm)
    boxes, ground, sky = fid >= 0, fid == -1, fid == -2
    if boxes.any():
        rgb[boxes] = shade_box_pixels(scene, faces, boxes, zbuf, abuf, bbuf, fid, rays, specular)
    if ground.any():
        rgb[ground] = shade_ground_pixels(scene, ground, zbuf, dz, rays, specular)
    if sky.any():
        rgb[sky] = shade_sky_pixels(scene, sky, rays)

    rgb8 = np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8)
    luma = (rgb8.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)) / 255.0
    return {"rgb": rgb8, "rgb_linear": rgb, "depth": zbuf.astype(np.float32), "face": fid, "luma": luma,
            "moving": fid >= len(scene.face_w), "faces_tested": faces_tested}
