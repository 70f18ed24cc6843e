"""Compiled loops of :func:`trisplit.io.export.conforming.conforming_polygons`.

The numpy version built about twenty arrays of ``3 n`` or ``6 n`` elements
(over 900 bytes a grain, 11 GB at 10^7 grains); these loops compute the
same side keys, endpoint points and polygon connectivity in place.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["orient_shift", "side_bounds", "side_keys", "polygons"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def orient_shift(tri, tz):
    """In place: swap ``P, Q`` where ``(P - R) x (Q - R) < 0`` (float64), then ``>> tz``."""
    for t in range(tri.shape[0]):
        a0, a1 = tri[t, 1, 0] - tri[t, 0, 0], tri[t, 1, 1] - tri[t, 0, 1]
        b0, b1 = tri[t, 2, 0] - tri[t, 0, 0], tri[t, 2, 1] - tri[t, 0, 1]
        if np.float64(a0) * b1 - np.float64(a1) * b0 < 0:
            for c in range(2):
                tri[t, 1, c], tri[t, 2, c] = tri[t, 2, c], tri[t, 1, c]
        for j in range(3):
            tri[t, j, 0] >>= tz
            tri[t, j, 1] >>= tz
    return tri


@_jit
def _side(tri, t, j):
    k = (j + 1) % 3
    ax, ay, bx, by = tri[t, j, 0], tri[t, j, 1], tri[t, k, 0], tri[t, k, 1]
    dx, dy = bx - ax, by - ay
    if dy == 0:
        fam, off = 0, ay
    elif dx == 0:
        fam, off = 1, ax
    elif dx == dy:
        fam, off = 2, ay - ax
    else:
        fam, off = 3, ay + ax
    pa, pb = (ay, by) if fam == 1 else (ax, bx)
    return fam, off, pa, pb


@_jit
def side_bounds(tri):
    """``(omin, omax, pmin, pmax)`` of the sides' offsets and positions."""
    omin = pmin = np.iinfo(np.int64).max
    omax = pmax = np.iinfo(np.int64).min
    for t in range(tri.shape[0]):
        for j in range(3):
            fam, off, pa, pb = _side(tri, t, j)
            omin, omax = min(omin, off), max(omax, off)
            pmin, pmax = min(pmin, pa, pb), max(pmax, pa, pb)
    return omin, omax, pmin, pmax


@_jit
def side_keys(tri, omin, pmin, ob, pbits):
    """``(6 n,)`` keys ``fam | offset | position`` of each side's start (``s = 3 t + j``), then its end."""
    n = tri.shape[0]
    key = np.empty(6 * n, np.int64)
    for t in range(n):
        for j in range(3):
            fam, off, pa, pb = _side(tri, t, j)
            head = (np.int64(fam) << (ob + pbits)) | ((off - omin) << pbits)
            key[3 * t + j] = head | (pa - pmin)
            key[3 * n + 3 * t + j] = head | (pb - pmin)
    return key


@_jit
def polygons(rank, first, pid):
    """Connectivity and offsets: side ``s`` contributes the endpoints from its start towards its end.

    ``sp[u]`` (the point of distinct endpoint ``u``) is ``pid`` of the key
    ``first[u]``: its side's start vertex, or for an end key the next vertex.
    """
    n = pid.shape[0]
    m = 3 * n
    sp = np.empty(first.size, np.int64)
    for u in range(first.size):
        i = first[u]
        if i < m:
            sp[u] = pid[i // 3, i % 3]
        else:
            i -= m
            sp[u] = pid[i // 3, (i % 3 + 1) % 3]
    total = 0
    for s in range(m):
        total += abs(rank[m + s] - rank[s])
    conn = np.empty(total, np.int64)
    offsets = np.empty(n, np.int64)
    at = 0
    for t in range(n):
        for j in range(3):
            s = 3 * t + j
            ia, ib = rank[s], rank[m + s]
            step = 1 if ib > ia else -1
            for k in range(abs(ib - ia)):
                conn[at] = sp[ia + step * k]
                at += 1
        offsets[t] = at
    return conn, offsets
