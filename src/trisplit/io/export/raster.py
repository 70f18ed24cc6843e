"""Direct rasterisation of the grains into an RGBA pixel array (numba).

Every grain is drawn by what it covers, in one compiled pass over the
triangles, instead of through matplotlib's path machinery:

* a grain at least :data:`SPLAT_BELOW` pixels across is filled by pixel-centre
  sampling (edge functions over its bounding box) with weight one pixel;
* a smaller grain adds its area-weighted colour to the pixel holding its
  centroid (a box filter), so a pixel of 10^3 sub-pixel grains shows their
  mean colour by area, as the eye would see them;
* a pixel left with no sample inside the specimen (rare, between tiny
  grains) takes the mean of its filled 4-neighbours;
* grains wider than :data:`OUTLINE_ABOVE` pixels get a dark one-pixel outline.

Row 0 is the top of the image (y grows upwards in the specimen, downwards in
pixels). Cost: O(n + pixels), about 0.1 s per 10^6 grains.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["SPLAT_BELOW", "OUTLINE_ABOVE", "rasterize", "blit"]

SPLAT_BELOW = 1.5     # grains narrower than this many pixels are splatted by centroid
OUTLINE_ABOVE = 6.0   # grains wider than this many pixels get an outline
_OUTLINE = 0.08       # outline grey level (0 black, 1 white), blended 70 %
_jit = nb.njit(cache=True, nogil=True)


@_jit
def _clip_segment(x0, y0, x1, y1, W, H):
    # Liang-Barsky: the segment's part inside [-1, W + 1] x [-1, H + 1] (NaNs if none)
    t0, t1 = 0.0, 1.0
    dx, dy = x1 - x0, y1 - y0
    for p, q in ((-dx, x0 + 1.0), (dx, W + 1.0 - x0), (-dy, y0 + 1.0), (dy, H + 1.0 - y0)):
        if p == 0.0:
            if q < 0.0:
                return np.nan, np.nan, np.nan, np.nan
        else:
            r = q / p
            if p < 0.0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
    if t0 > t1:
        return np.nan, np.nan, np.nan, np.nan
    return x0 + t0 * dx, y0 + t0 * dy, x0 + t1 * dx, y0 + t1 * dy


@_jit
def _draw(verts, scale, d0, index, rgb, x0, y0, px, W, H, splat_below, outline_above, grey,
          clip=False):
    # a vertex is (verts * scale) * d0: to_float's ldexp(lattice, -S) * d0 exactly
    # (scale = 2**-S), or the float vertices themselves (scale = d0 = 1)
    acc = np.zeros((H, W, 3))
    wsum = np.zeros((H, W))
    line = np.zeros((H, W), dtype=np.bool_)
    inv = 1.0 / px
    for t in range(verts.shape[0]):
        c = index[t]
        # vertices in pixel units, y pointing down
        ax = (verts[t, 0, 0] * scale * d0 - x0) * inv
        ay = H - (verts[t, 0, 1] * scale * d0 - y0) * inv
        bx = (verts[t, 1, 0] * scale * d0 - x0) * inv
        by = H - (verts[t, 1, 1] * scale * d0 - y0) * inv
        cx = (verts[t, 2, 0] * scale * d0 - x0) * inv
        cy = H - (verts[t, 2, 1] * scale * d0 - y0) * inv
        lo_x, hi_x = min(ax, bx, cx), max(ax, bx, cx)
        lo_y, hi_y = min(ay, by, cy), max(ay, by, cy)
        span = max(hi_x - lo_x, hi_y - lo_y)
        if span < splat_below:
            i = int(np.floor((ax + bx + cx) / 3.0))
            j = int(np.floor((ay + by + cy) / 3.0))
            if 0 <= i < W and 0 <= j < H:
                w = abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax)) * 0.5
                for ch in range(3):
                    acc[j, i, ch] += w * rgb[c, ch]
                wsum[j, i] += w
            continue
        area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        sgn = 1.0 if area2 > 0 else -1.0
        i0, i1 = max(int(np.floor(lo_x)), 0), min(int(np.ceil(hi_x)), W)
        j0, j1 = max(int(np.floor(lo_y)), 0), min(int(np.ceil(hi_y)), H)
        for j in range(j0, j1):
            qy = j + 0.5
            for i in range(i0, i1):
                qx = i + 0.5
                e0 = sgn * ((bx - ax) * (qy - ay) - (by - ay) * (qx - ax))
                e1 = sgn * ((cx - bx) * (qy - by) - (cy - by) * (qx - bx))
                e2 = sgn * ((ax - cx) * (qy - cy) - (ay - cy) * (qx - cx))
                if e0 >= 0 and e1 >= 0 and e2 >= 0:
                    for ch in range(3):
                        acc[j, i, ch] += rgb[c, ch]
                    wsum[j, i] += 1.0
        if span > outline_above:
            for (px0, py0, px1, py1) in ((ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)):
                if clip:  # only the part of the side near the image (a deep-zoom tile)
                    px0, py0, px1, py1 = _clip_segment(px0, py0, px1, py1, W, H)
                    if px0 != px0:  # NaN: the side misses the image
                        continue
                steps = int(max(abs(px1 - px0), abs(py1 - py0))) + 1
                for s in range(steps + 1):
                    f = s / steps
                    i = int(px0 + f * (px1 - px0))
                    j = int(py0 + f * (py1 - py0))
                    if 0 <= i < W and 0 <= j < H:
                        line[j, i] = True
    img = np.zeros((H, W, 4), dtype=np.float64)
    for j in range(H):
        for i in range(W):
            if wsum[j, i] > 0:
                for ch in range(3):
                    img[j, i, ch] = acc[j, i, ch] / wsum[j, i]
                img[j, i, 3] = 1.0
    for j in range(H):
        for i in range(W):
            if line[j, i] and img[j, i, 3] > 0:
                for ch in range(3):
                    img[j, i, ch] = 0.3 * img[j, i, ch] + 0.7 * grey
    return img


@_jit
def _fill(img, inside, passes):
    H, W = inside.shape
    for _ in range(passes):
        todo = 0
        src = img.copy()
        for j in range(H):
            for i in range(W):
                if not inside[j, i] or src[j, i, 3] > 0:
                    continue
                n = 0
                r = g = b = 0.0
                for dj, di in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    jj, ii = j + dj, i + di
                    if 0 <= jj < H and 0 <= ii < W and src[jj, ii, 3] > 0:
                        r += src[jj, ii, 0]
                        g += src[jj, ii, 1]
                        b += src[jj, ii, 2]
                        n += 1
                if n:
                    img[j, i, 0], img[j, i, 1], img[j, i, 2], img[j, i, 3] = r / n, g / n, b / n, 1.0
                else:
                    todo += 1
        if todo == 0:
            break
    return img


def rasterize(verts: np.ndarray, rgb: np.ndarray, box: tuple[float, float, float, float],
              width: int, height: int, specimen: tuple[float, float],
              index: np.ndarray | None = None, S: int | None = None, d0: float = 1.0,
              clip: bool = False) -> np.ndarray:
    """``(height, width, 4)`` float RGBA of the grains in ``box = (x0, y0, x1, y1)``.

    ``verts`` is ``(n, 3, 2)`` in the units of ``box``, or with ``S`` the
    integer lattice vertices, read as ``ldexp(verts, -S) * d0`` (exactly
    :func:`~trisplit.engine.lattice.to_float`) without a float copy. ``rgb``
    is ``(n, 3)`` in 0..1, or with ``index`` a table: grain ``i`` is
    ``rgb[index[i]]``. ``specimen = (width, height)`` bounds the gap filling.
    Pixels are square, ``(x1 - x0) / width`` wide; row 0 is the top.
    ``clip`` draws only the part of each outline near the image (the viewer's
    deep-zoom tiles, where one side may be 10^7 pixels long); without it
    every outline is walked whole, as the exports always have.
    """
    x0, y0, x1, _ = box
    px = (x1 - x0) / width
    verts = np.ascontiguousarray(verts, dtype=np.int64 if S is not None else np.float64)
    scale, d0 = (float(np.ldexp(1.0, -S)), float(d0)) if S is not None else (1.0, 1.0)
    if index is None:
        index = np.arange(verts.shape[0], dtype=np.int64)
    img = _draw(verts, scale, d0, np.ascontiguousarray(index),
                np.ascontiguousarray(np.asarray(rgb)[:, :3], dtype=np.float64), float(x0), float(y0),
                float(px), int(width), int(height), SPLAT_BELOW, OUTLINE_ABOVE, _OUTLINE, bool(clip))
    cx = x0 + (np.arange(width) + 0.5) * px
    cy = y0 + (height - np.arange(height) - 0.5) * px
    inside = ((cy >= 0) & (cy <= specimen[1]))[:, None] & ((cx >= 0) & (cx <= specimen[0]))[None, :]
    return _fill(img, inside, 3)


@_jit
def blit(img, page, top, left):
    """In place: ``page[top + j, left + i] = round(255 img[j, i])`` (uint8) where ``img``'s alpha > 0.

    The numpy ``window[has] = (img[has] * 255.0).round().astype(np.uint8)`` it
    replaced made four copies of the picture; rounding is half to even as
    there.
    """
    for j in range(img.shape[0]):
        for i in range(img.shape[1]):
            if img[j, i, 3] > 0:
                for c in range(4):
                    page[top + j, left + i, c] = np.uint8(np.rint(img[j, i, c] * 255.0))
    return page
