"""Compiled loops of :func:`trisplit.io.export.conforming.conforming_polygons`.

The numpy version built about twenty arrays of ``3 n`` or ``6 n`` elements
(over 900 bytes a grain, 11 GB at 10^7 grains); these loops compute the
same side keys, endpoint points and polygon connectivity in place.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["orient_shift", "side_bounds", "side_keys", "side_parts", "polygons", "nvb_closure", "quality"]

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
def side_parts(tri, omin, pmin):
    """``side_keys`` as two ``(6 n,)`` arrays, ``fam | offset`` and the position: deep frames.

    For frames whose keys would pass 63 bits (a run over ~60 levels deep), the
    caller sorts the pairs with :func:`numpy.lexsort` instead of one key.
    """
    n = tri.shape[0]
    head = np.empty(6 * n, np.uint64)
    pos = np.empty(6 * n, np.uint64)
    for t in range(n):
        for j in range(3):
            fam, off, pa, pb = _side(tri, t, j)
            h = (np.uint64(fam) << np.uint64(62)) | np.uint64(off - omin)
            head[3 * t + j] = h
            head[3 * n + 3 * t + j] = h
            pos[3 * t + j] = np.uint64(pa - pmin)
            pos[3 * n + 3 * t + j] = np.uint64(pb - pmin)
    return head, pos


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


# ---- the newest-vertex-bisection closure (the .msh's quality triangulation) ----

@_jit
def _mix(z):
    """splitmix64's finaliser: every bit of ``z`` moves the low bits (lattice points end in zeros)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@_jit
def _find(table, v, x, y):
    """``(index, slot)`` of point ``(x, y)`` in the open-addressing ``table`` (index -1: absent).

    A slot holds ``fingerprint << 32 | index`` (-1 empty): the fingerprint, 31
    high bits of the hash, turns away nearly every other point without reading
    its coordinates, so a lookup is about one cache miss, not three.
    """
    mask = np.uint64(table.size - 1)
    h = _mix(np.uint64(x) ^ _mix(np.uint64(y)))
    fp = np.int64(h >> np.uint64(33))
    s = np.int64(h & mask)
    while True:
        e = table[s]
        if e < 0:
            return -1, s
        if (e >> 32) == fp:
            i = e & 0xFFFFFFFF
            if v[i, 0] == x and v[i, 1] == y:
                return i, s
        s = np.int64(np.uint64(s + 1) & mask)


@_jit
def _put(table, v, nv, x, y, s):
    """Store point ``nv = (x, y)`` at the empty ``slot`` :func:`_find` gave."""
    fp = np.int64(_mix(np.uint64(x) ^ _mix(np.uint64(y))) >> np.uint64(33))
    v[nv, 0], v[nv, 1] = x, y
    table[s] = (fp << 32) | nv


@_jit
def _has(table, v, sx, sy):
    """Whether the midpoint ``(sx / 2, sy / 2)`` is a lattice point of the vertex set."""
    if (sx & 1) or (sy & 1):
        return False
    return _find(table, v, sx >> 1, sy >> 1)[0] >= 0


@_jit
def _rehash(v, nv, size):
    table = np.full(size, -1, np.int64)
    for i in range(nv):
        _put(table, v, i, v[i, 0], v[i, 1], _find(table, v, v[i, 0], v[i, 1])[1])
    return table


@_jit
def _grow(a, cap):
    b = np.empty((cap,) + a.shape[1:], a.dtype)
    b[:a.shape[0]] = a
    return b


_ODD = np.uint32(0xFFFFFFFF)  # the side hash of a midpoint off the lattice (never a point)


@_jit
def _h32(x, y):
    """32 bits of a point's hash for the bitmaps (never :data:`_ODD`)."""
    h = np.uint32(_mix(np.uint64(x) ^ _mix(np.uint64(y))) >> np.uint64(32))
    return h ^ np.uint32(1) if h == _ODD else h


@_jit
def _side_hash(sx, sy):
    """The side hash of the midpoint ``(sx / 2, sy / 2)``."""
    if (sx & 1) or (sy & 1):
        return _ODD
    return _h32(sx >> 1, sy >> 1)


@_jit
def _bit(bits, x, y):
    return np.int64((_mix(np.uint64(x) ^ _mix(np.uint64(y))) >> np.uint64(7)) & np.uint64(bits.size * 64 - 1))


@_jit
def _mark(bits, h):
    b = np.int64(h) & (bits.size * 64 - 1)
    bits[b >> 6] |= np.uint64(1) << np.uint64(b & 63)


@_jit
def _maybe(bits, h):
    """Whether a side's midpoint (its hash ``h``) may be in the bitmap (never False for one that is)."""
    if h == _ODD:
        return False
    b = np.int64(h) & (bits.size * 64 - 1)
    return (bits[b >> 6] >> np.uint64(b & 63)) & np.uint64(1) != 0


@_jit
def _recent(v, lo, hi):
    """A bitmap of points ``lo..hi-1``, 64 bits a point (1.5% false positives), 32 kB or more."""
    words = 1 << 12
    while words * 64 < 64 * (hi - lo):
        words *= 2
    bits = np.zeros(words, np.uint64)
    for i in range(lo, hi):
        _mark(bits, _h32(v[i, 0], v[i, 1]))
    return bits


@_jit
def nvb_closure(lattice, tz):
    """The smallest conforming newest-vertex-bisection refinement of the grains ``lattice``.

    ``lattice`` is ``(n, 3, 2)`` int64 ``R, P, Q`` (``R`` the right angle), a
    leaf set of the bisection forest of the initial squares (each grain was
    made by bisections ``R -> midpoint of PQ``); each grain is made
    counter-clockwise and its coordinates shifted right by ``tz`` (read, not
    changed). A piece is bisected the same way while the midpoint of one of its
    sides is a vertex of the pieces: in a bisection forest a vertex strictly
    inside a side implies one at its midpoint, so at the fixed point no vertex
    hangs (the mesh conforms) and every piece is still right-isosceles (angles
    45, 45, 90 degrees).

    Pieces are three int32 point indices (their coordinates are the points'),
    12 bytes instead of 48, and the connectivity needs no lookup at the end;
    beside them the 32-bit hashes of their sides' midpoints, so the passes
    after the first test a piece against the bitmap of recent points without
    reading its points.
    Points are numbered in the order they are first met (the grains' vertices,
    then the midpoints as they are made), pieces in the order they are made.

    Returns ``(pieces (t, 3) int32 point indices, grain of each piece (t,) int32,
    x (p,), y (p,))``, the shifted integer coordinates of the points.
    """
    n = lattice.shape[0]
    cap = 4 * n + 16  # about 3.9 pieces a grain in the paper's scene: no growth (a copy at peak)
    pv = np.empty((cap, 3), np.int32)
    pg = np.empty(cap, np.int32)
    ph = np.empty((cap, 3), np.uint32)  # hashes of the midpoints of each piece's PQ, RP, RQ
    vcap = 2 * n + 16
    v = np.empty((vcap, 2), np.int64)
    size = 16
    while size < 4 * n:
        size *= 2
    table = np.full(size, -1, np.int64)
    nv = 0
    for t in range(n):
        a0, a1 = lattice[t, 1, 0] - lattice[t, 0, 0], lattice[t, 1, 1] - lattice[t, 0, 1]
        b0, b1 = lattice[t, 2, 0] - lattice[t, 0, 0], lattice[t, 2, 1] - lattice[t, 0, 1]
        swap = np.float64(a0) * b1 - np.float64(a1) * b0 < 0  # counter-clockwise: P, Q swapped
        for j in range(3):
            jj = 3 - j if swap and j > 0 else j
            x, y = lattice[t, jj, 0] >> tz, lattice[t, jj, 1] >> tz
            i, s = _find(table, v, x, y)
            if i < 0:
                if nv == vcap:  # up to 3 n points where grains share few vertices (a region)
                    vcap += vcap // 2
                    v = _grow(v, vcap)
                _put(table, v, nv, x, y, s)
                i = nv
                nv += 1
                if 2 * nv > table.size:
                    table = _rehash(v, nv, 2 * table.size)
            pv[t, j] = i
        pg[t] = t
        r, p, q = pv[t, 0], pv[t, 1], pv[t, 2]
        ph[t, 0] = _side_hash(v[p, 0] + v[q, 0], v[p, 1] + v[q, 1])
        ph[t, 1] = _side_hash(v[r, 0] + v[p, 0], v[r, 1] + v[p, 1])
        ph[t, 2] = _side_hash(v[r, 0] + v[q, 0], v[r, 1] + v[q, 1])
    m = n
    changed = True
    first = True
    seen = 0  # points made before the previous pass began
    while changed:
        changed = False
        # a piece found clean in the previous pass needs the full check only if a point
        # made since that pass began is the midpoint of one of its sides: a bitmap of
        # those points (no false negatives), probed with the sides' stored hashes,
        # skips the rest, the same pieces bisected in the same order (passes after the
        # first made up 80% of the lookups)
        fresh = m  # pieces from here on are new in this pass: always checked in full
        bits = _recent(v, seen, nv)
        seen = nv
        t = 0
        full = first
        while t < m:
            if not (full or t >= fresh or _maybe(bits, ph[t, 0]) or _maybe(bits, ph[t, 1])
                    or _maybe(bits, ph[t, 2])):
                t += 1
                continue
            iR, iP, iQ = pv[t, 0], pv[t, 1], pv[t, 2]
            rx, ry, px, py, qx, qy = v[iR, 0], v[iR, 1], v[iP, 0], v[iP, 1], v[iQ, 0], v[iQ, 1]
            if not (_has(table, v, px + qx, py + qy) or _has(table, v, rx + px, ry + py)
                    or _has(table, v, rx + qx, ry + qy)):
                t += 1
                full = first
                continue
            changed = True
            full = True  # the child left at t is new
            mx, my = (px + qx) >> 1, (py + qy) >> 1
            iM, s = _find(table, v, mx, my)
            if iM < 0:
                if nv == vcap:
                    vcap += vcap // 2
                    v = _grow(v, vcap)
                _put(table, v, nv, mx, my, s)
                _mark(bits, _h32(mx, my))
                iM = nv
                nv += 1
                if 2 * nv > table.size:
                    table = _rehash(v, nv, 2 * table.size)
            if m == cap:
                cap += cap // 2
                pv = _grow(pv, cap)  # one at a time: one old array and its copy at once
                pg = _grow(pg, cap)
                ph = _grow(ph, cap)
            # children (M; R, P) in place and (M; Q, R) appended, counter-clockwise as the parent
            hmr = _side_hash(mx + rx, my + ry)
            pv[m, 0], pv[m, 1], pv[m, 2] = iM, iQ, iR
            ph[m, 0], ph[m, 1], ph[m, 2] = ph[t, 2], _side_hash(mx + qx, my + qy), hmr
            pg[m] = pg[t]
            m += 1
            pv[t, 0], pv[t, 1], pv[t, 2] = iM, iR, iP
            ph[t, 0], ph[t, 1], ph[t, 2] = ph[t, 1], hmr, _side_hash(mx + px, my + py)
        first = False
    return pv[:m], pg[:m], v[:nv, 0], v[:nv, 1]


@_jit
def quality(points, tri):
    """``(min angle, max angle, min aspect, max aspect, triangles under 1 degree)`` of ``tri``.

    The arithmetic of the numpy expressions it replaced, per triangle: side
    lengths ``a, b, c`` opposite vertices 0, 1, 2, cosines by the law of
    cosines (clipped to [-1, 1]), aspect ``(abc / 4A) / (2A / s)`` with Heron's
    area ``A`` and semi-perimeter ``s``. ``arccos`` is decreasing, so the
    extreme angles are those of the extreme cosines: two ``arccos`` in all,
    and one more only for a triangle whose smallest angle may be under a degree.
    """
    cmin, cmax, amin, amax, below = 1.0, -1.0, np.inf, 0.0, 0
    deg = 180.0 / np.pi
    near = np.cos(1.1 / deg)  # a cosine below this is an angle over 1.1 degrees
    for t in range(tri.shape[0]):
        i, j, k = tri[t, 0], tri[t, 1], tri[t, 2]
        x0, y0, x1, y1 = points[i, 0], points[i, 1], points[j, 0], points[j, 1]
        x2, y2 = points[k, 0], points[k, 1]
        a = np.sqrt((x1 - x2) * (x1 - x2) + (y1 - y2) * (y1 - y2))
        b = np.sqrt((x2 - x0) * (x2 - x0) + (y2 - y0) * (y2 - y0))
        c = np.sqrt((x0 - x1) * (x0 - x1) + (y0 - y1) * (y0 - y1))
        lo, hi = 1.0, -1.0
        for cos in ((b * b + c * c - a * a) / (2 * b * c), (c * c + a * a - b * b) / (2 * c * a),
                    (a * a + b * b - c * c) / (2 * a * b)):
            cos = min(max(cos, -1.0), 1.0)
            lo, hi = min(lo, cos), max(hi, cos)
        cmin, cmax = min(cmin, lo), max(cmax, hi)
        if hi >= near and np.arccos(hi) * deg < 1.0:
            below += 1
        s = (a + b + c) / 2
        area = np.sqrt(max(s * (s - a) * (s - b) * (s - c), 0.0))
        aspect = (a * b * c / (4 * area)) / (2 * area / s)
        amin, amax = min(amin, aspect), max(amax, aspect)
    if tri.shape[0] == 0:
        return 180.0, 0.0, amin, amax, below
    return np.arccos(cmax) * deg, np.arccos(cmin) * deg, amin, amax, below
