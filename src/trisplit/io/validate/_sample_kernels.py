"""Compiled loops of the shapely sample (:mod:`trisplit.io.validate.sample`).

Each is the numpy expression it replaced, as one loop over the grains (no
temporaries of 10^7 elements); same float arithmetic, same picks.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["grid_cells", "picked_counts"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def grid_cells(lat, scale, hx, hy, G):
    """Per grain: the grid cells its bounding box spans and the cell of its centroid.

    The float arithmetic of ``sample.sample_mask`` on ``to_float(lat, S)``
    (``scale = 2**-S``):
    ``floor(min / h)`` and ``floor(max / h)`` clipped to ``0..G-1``; the
    centroid ``((a + b) + c) / 3`` truncated. Returns ``(box, cell)``:
    ``box[i] = (cx0, cx1, cy0, cy1)`` (int32) and ``cell`` (int64).
    """
    n = lat.shape[0]
    box = np.empty((n, 4), np.int32)
    cell = np.empty(n, np.int64)
    for t in range(n):
        for c in range(2):
            h = hx if c == 0 else hy
            a = np.float64(lat[t, 0, c]) * scale
            b = np.float64(lat[t, 1, c]) * scale
            d = np.float64(lat[t, 2, c]) * scale
            lo = min(min(a, b), d)
            hi = max(max(a, b), d)
            box[t, 2 * c] = min(max(np.int64(np.floor(lo / h)), 0), G - 1)
            box[t, 2 * c + 1] = min(max(np.int64(np.floor(hi / h)), 0), G - 1)
            mid = min(max(np.int64(((a + b) + d) / 3.0 / h), 0), G - 1)
            if c == 0:
                cell[t] = mid
            else:
                cell[t] += mid * G
    return box, cell


@_jit
def picked_counts(box, pre):
    """``(count > 0, count == cells)``: a grain's box meets picked cells / lies wholly in them."""
    n = box.shape[0]
    inc = np.empty(n, np.bool_)
    interior = np.empty(n, np.bool_)
    for t in range(n):
        cx0, cx1, cy0, cy1 = box[t, 0], box[t, 1], box[t, 2], box[t, 3]
        count = pre[cy1 + 1, cx1 + 1] - pre[cy0, cx1 + 1] - pre[cy1 + 1, cx0] + pre[cy0, cx0]
        inc[t] = count > 0
        interior[t] = count == (cy1 - cy0 + 1) * (cx1 - cx0 + 1)
    return inc, interior
