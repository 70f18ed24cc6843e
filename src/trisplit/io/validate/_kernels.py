"""Compiled loops of the exact check (:mod:`trisplit.io.validate.exact`).

Each kernel is the numpy expression it replaces, written as one loop over
the grains or the sweep events, with no temporaries: at 10^7 grains the
numpy versions spent most of the check allocating and filling ~10 arrays
of 10^7-10^8 elements. Same arithmetic, same order, same verdicts; the
numpy statement each loop replaces is quoted in its docstring. Nothing here
reads the engine's data structures.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["right_angle_first", "orient_families", "sides", "sweep", "sweep_keys", "event_order",
           "pair_codes", "partner_counts", "shape_ok"]

_jit = nb.njit(cache=True, nogil=True)
NONE = -9  # "no body" in the sweep


@_jit
def right_angle_first(v):
    """In place: each triangle rotated so the vertex opposite its longest side is first.

    ``argmax([|P-Q|^2, |Q-R|^2, |R-P|^2])`` in float64, the first on ties (the
    numpy version this replaced: ``np.take_along_axis`` of that argmax).
    """
    for t in range(v.shape[0]):
        best, r = -1.0, 0
        for s in range(3):
            a, b = (s + 1) % 3, (s + 2) % 3
            dx = np.float64(v[t, a, 0] - v[t, b, 0])
            dy = np.float64(v[t, a, 1] - v[t, b, 1])
            d = dx * dx + dy * dy
            if d > best:
                best, r = d, s
        if r:
            xs = (v[t, 0, 0], v[t, 1, 0], v[t, 2, 0])
            ys = (v[t, 0, 1], v[t, 1, 1], v[t, 2, 1])
            for j in range(3):
                v[t, j, 0], v[t, j, 1] = xs[(r + j) % 3], ys[(r + j) % 3]
    return v


@_jit
def orient_families(v, tz):
    """In place: shift by ``tz`` bits, make counter-clockwise; return the ``(n, 3)`` int8 families.

    The orientation is the float64 cross product of ``P - R`` and ``Q - R``
    (``< 0``: swap ``P`` and ``Q``); the family of side ``j -> j + 1``: 0
    horizontal, 1 vertical, 2 ``dx == dy``, 3 ``dx == -dy``, -1 none.
    """
    n = v.shape[0]
    fams = np.empty((n, 3), dtype=np.int8)
    for t in range(n):
        for j in range(3):
            v[t, j, 0] >>= tz
            v[t, j, 1] >>= tz
        a0 = np.float64(v[t, 1, 0] - v[t, 0, 0]) * np.float64(v[t, 2, 1] - v[t, 0, 1])
        a0 -= np.float64(v[t, 1, 1] - v[t, 0, 1]) * np.float64(v[t, 2, 0] - v[t, 0, 0])
        if a0 < 0:
            for c in range(2):
                v[t, 1, c], v[t, 2, c] = v[t, 2, c], v[t, 1, c]
        for j in range(3):
            k = (j + 1) % 3
            dx, dy = v[t, k, 0] - v[t, j, 0], v[t, k, 1] - v[t, j, 1]
            f = -1
            if dy == 0 and dx != 0:
                f = 0
            if dx == 0 and dy != 0:
                f = 1
            if dx == dy and dx != 0:
                f = 2
            if dx == -dy and dx != 0:
                f = 3
            fams[t, j] = f
    return fams


@_jit
def sides(v, fams, f, extra, W, H, periodic):
    """The sides of family ``f`` as ``offset, lo, hi, weight, body`` (``extra`` slots left at the end).

    Order: slot 0 of every grain, then slot 1, then slot 2 (as
    ``exact._sides`` concatenates them); ``weight`` +1 where the side runs
    towards larger position; on a periodic specimen the far edge's line is
    the near one's (offset ``H`` or ``W`` becomes 0).
    """
    n = v.shape[0]
    m = 0
    for t in range(n):
        for s in range(3):
            if fams[t, s] == f:
                m += 1
    offset = np.empty(m + extra, np.int64)
    lo = np.empty(m + extra, np.int64)
    hi = np.empty(m + extra, np.int64)
    weight = np.empty(m + extra, np.int8)
    body = np.empty(m + extra, np.int64)
    i = 0
    for s in range(3):
        e = (s + 1) % 3
        for t in range(n):
            if fams[t, s] != f:
                continue
            ax, ay, bx, by = v[t, s, 0], v[t, s, 1], v[t, e, 0], v[t, e, 1]
            if f == 0:
                o = ay
            elif f == 1:
                o = ax
            elif f == 2:
                o = ay - ax
            else:
                o = ay + ax
            if periodic and ((f == 0 and o == H) or (f == 1 and o == W)):
                o = 0
            pa, pb = (ay, by) if f == 1 else (ax, bx)
            offset[i] = o
            weight[i] = 1 if pb > pa else -1
            lo[i] = min(pa, pb)
            hi[i] = max(pa, pb)
            body[i] = t
            i += 1
    return offset, lo, hi, weight, body


@_jit
def _push(pairs, k, plus, minus):
    """Append the contact ``(plus, minus)`` at row ``k``, doubling ``pairs`` when full."""
    if k == pairs.shape[0]:
        grown = np.empty((2 * k, 2), np.int64)
        grown[:k] = pairs[:k]
        pairs = grown
    pairs[k, 0], pairs[k, 1] = plus, minus
    return pairs, k + 1


@_jit
def sweep(order, offset, lo, hi, weight, body, f):
    """Unmatched pieces, the first one, and the contact pairs, from events in ``order``.

    ``order`` sorts the ``2 m`` events (``i < m``: start of side ``i``;
    ``m + i``: its end) by line, position, ends first. The coverage is the
    running sum of ``+-weight``; a piece (to the next position on the same
    line) with non-zero coverage is unmatched; its two owners are the bodies
    of the last forward and the last backward event if those are starts.
    Returns ``(unmatched, first, pairs)`` with ``first = (body, f, offset,
    position)`` (body ``NONE`` if no piece is unmatched).
    """
    m = lo.size
    total = order.size
    pairs = np.empty((max(16, m), 2), np.int64)
    k = 0
    cover = 0
    plus, minus = np.int64(NONE), np.int64(NONE)
    unmatched = 0
    first = (np.int64(NONE), np.int64(f), np.int64(0), np.int64(0))
    if total == 0:
        return unmatched, first, pairs[:0]
    e0 = order[0]
    src = e0 - m if e0 >= m else e0
    start = e0 < m
    o, p = offset[src], (lo[src] if start else hi[src])
    src1, start1, o1, p1 = src, start, o, p
    for e in range(total):
        w = np.int64(weight[src])
        b = body[src]
        cover += w if start else -w
        val = b if start else np.int64(NONE)
        if w == 1:
            plus = val
        else:
            minus = val
        nxt = False
        if e + 1 < total:
            e1 = order[e + 1]
            src1 = e1 - m if e1 >= m else e1
            start1 = e1 < m
            o1, p1 = offset[src1], (lo[src1] if start1 else hi[src1])
            nxt = o1 == o and p1 > p
        if nxt:
            if cover != 0:
                if unmatched == 0:
                    first = (b, np.int64(f), o, p)
                unmatched += 1
            if plus != NONE and minus != NONE:
                pairs, k = _push(pairs, k, plus, minus)
        if e + 1 < total:
            src, start, o, p = src1, start1, o1, p1
    return unmatched, first, pairs[:k].copy()


@_jit
def _bucket_counts(offset, omin, shift, nb_):
    counts = np.zeros(nb_, np.int64)
    for i in range(offset.size):
        counts[(offset[i] - omin) >> shift] += 2  # a start and an end per side
    return counts


@_jit
def _event_keys(offset, lo, hi, omin, pmin, shift, pb, L, starts):
    m = lo.size
    fill = starts.copy()
    members = np.empty(2 * m, np.int64)
    keys = np.empty(2 * m, np.int64)
    for e in range(2 * m):
        i = e - m if e >= m else e
        oo = offset[i] - omin
        b = oo >> shift
        local = fill[b] - starts[b]
        members[fill[b]] = e
        fill[b] += 1
        pos = lo[i] if e < m else hi[i]
        tie = 1 if e < m else 0
        keys[e] = (oo << (pb + 1 + L)) | ((pos - pmin) << (1 + L)) | (tie << L) | local
    return keys, members


@_jit
def _event_order(keys, members, starts, shift, pb, L):
    order = np.empty(keys.size, np.int64)
    mask = (np.int64(1) << L) - 1
    for j in range(keys.size):
        k = keys[j]
        b = (k >> (pb + 1 + L)) >> shift
        order[j] = members[starts[b] + (k & mask)]
    return order


def event_order(offset, lo, hi):
    """``(order, keys, (omin, pmin, pb, L))`` of the events, or ``None`` if the keys cannot pack.

    ``order`` sorts the events by (line, position, ends first, index);
    ``keys`` are the sorted packed keys (line, position, tie, rank).

    Equal to ``np.argsort(key, kind="stable")`` of ``exact._order`` (events
    ``i < m`` start side ``i``, ``m + i`` end it), but through one
    ``np.sort`` of int64 keys (numpy's vectorised sort, ~10x an argsort):
    events are bucketed by the high bits of their line's offset (a stable
    counting sort) and each key ends in the event's rank within its bucket,
    which orders equal (line, position, tie) as the index does. Needs
    ``offset bits + position bits + 1 + rank bits <= 63``.
    """
    if lo.size == 0:
        return None
    omin, omax = int(offset.min()), int(offset.max())
    pmin = min(int(lo.min()), int(hi.min()))
    pmax = max(int(lo.max()), int(hi.max()))
    ob, pb = (omax - omin).bit_length(), (pmax - pmin).bit_length()
    B = min(ob, 22)
    shift = ob - B
    counts = _bucket_counts(offset, np.int64(omin), np.int64(shift), (omax - omin >> shift) + 1)
    L = max(int(counts.max()) - 1, 1).bit_length()
    if ob + pb + 1 + L > 63:
        return None
    starts = np.zeros(counts.size, np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    del counts
    keys, members = _event_keys(offset, lo, hi, np.int64(omin), np.int64(pmin), np.int64(shift),
                                np.int64(pb), np.int64(L), starts)
    keys.sort()
    order = _event_order(keys, members, starts, np.int64(shift), np.int64(pb), np.int64(L))
    return order, keys, (omin, pmin, pb, L)


@_jit
def pair_codes(pairs, base):
    """``a * base + b + 8`` for both directions of every pair of distinct bodies, a grain first."""
    out = np.empty(2 * pairs.shape[0], np.int64)
    j = 0
    for i in range(pairs.shape[0]):
        a, b = pairs[i, 0], pairs[i, 1]
        if a == b:
            continue
        if a >= 0:
            out[j] = a * base + b + 8
            j += 1
        if b >= 0:
            out[j] = b * base + a + 8
            j += 1
    return out[:j].copy()


@_jit
def partner_counts(code, base, n):
    """Distinct partners per grain from sorted pair codes (``np.bincount`` of the unique rows)."""
    ref = np.zeros(n, np.int64)
    for i in range(code.size):
        if i == 0 or code[i] != code[i - 1]:
            a = code[i] // base
            if a < n:
                ref[a] += 1
    return ref


@_jit
def sweep_keys(order, keys, omin, pmin, pb, L, weight, body, f):
    """:func:`sweep` reading line and position from the sorted keys of :func:`event_order`.

    The keys are in event order already, so only ``weight`` and ``body`` are
    read through ``order`` (two random reads an event instead of five).
    """
    total = order.size
    m = total // 2
    pairs = np.empty((max(16, m), 2), np.int64)
    k = 0
    cover = 0
    plus, minus = np.int64(NONE), np.int64(NONE)
    unmatched = 0
    first = (np.int64(NONE), np.int64(f), np.int64(0), np.int64(0))
    pmask = (np.int64(1) << pb) - 1
    for e in range(total):
        ev = order[e]
        start = ev < m
        src = ev if start else ev - m
        w = np.int64(weight[src])
        b = body[src]
        cover += w if start else -w
        val = b if start else np.int64(NONE)
        if w == 1:
            plus = val
        else:
            minus = val
        if e + 1 < total:
            here, there = keys[e] >> (1 + L), keys[e + 1] >> (1 + L)  # (line, position)
            if (here >> pb) == (there >> pb) and (there & pmask) > (here & pmask):
                if cover != 0:
                    if unmatched == 0:
                        first = (b, np.int64(f), (here >> pb) + omin, (here & pmask) + pmin)
                    unmatched += 1
                if plus != NONE and minus != NONE:
                    pairs, k = _push(pairs, k, plus, minus)
    return unmatched, first, pairs[:k].copy()


@_jit
def shape_ok(v, levels, S):
    """Per grain: right-isosceles of its level's size, ``R`` first (``exact.shape_failures``)."""
    n = v.shape[0]
    ok = np.empty(n, np.bool_)
    for t in range(n):
        k = np.int64(levels[t])
        a0, a1 = v[t, 1, 0] - v[t, 0, 0], v[t, 1, 1] - v[t, 0, 1]
        b0, b1 = v[t, 2, 0] - v[t, 0, 0], v[t, 2, 1] - v[t, 0, 1]
        rot = (b0 == -a1 and b1 == a0) or (b0 == a1 and b1 == -a0)
        ok_k = 0 <= k <= 2 * S
        e = S - (k + 1) // 2 if ok_k else np.int64(0)
        step = np.int64(1) << min(max(e, 0), 62)
        ax, ay = abs(a0), abs(a1)
        even = k % 2 == 0 and ((ax == step and ay == 0) or (ax == 0 and ay == step))
        odd = k % 2 == 1 and ax == step and ay == step
        ok[t] = rot and ok_k and e >= 0 and (even or odd)
    return ok
