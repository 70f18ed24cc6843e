"""Distinct lattice points of many grains: one vectorised sort instead of an argsort.

:func:`unique_points` packs each ``(x, y)`` into one
int64 key. numpy's ``np.sort`` of int64 is vectorised (about 10x its
``argsort``) but gives no permutation; the permutation is recovered by
bucketing the keys by their high bits (a stable counting sort) and packing
each key with its rank in its bucket, which sorts equal keys as their index
does: the result is exactly the stable argsort's, at 10^7 grains in about a
tenth of the time and without the ``x``, ``y``, ``ks``, ``first`` and
``cumsum`` temporaries (one compiled pass builds the points and the inverse).
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["unique_points", "unique_packed"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _keys(flat, tz, xmin, ymin, by, shift, nb_):
    n = flat.shape[0]
    key = np.empty(n, np.int64)
    counts = np.zeros(nb_, np.int64)
    for i in range(n):
        k = (((flat[i, 0] >> tz) - xmin) << by) | ((flat[i, 1] >> tz) - ymin)
        key[i] = k
        counts[k >> shift] += 1
    return key, counts


@_jit
def _pack(key, shift, L, starts):
    fill = starts.copy()
    members = np.empty(key.size, np.int64)
    for i in range(key.size):
        b = key[i] >> shift
        local = fill[b] - starts[b]
        members[fill[b]] = i
        fill[b] += 1
        key[i] = (key[i] << L) | local  # in place: the key with its rank
    return members


@_jit
def _unpack(packed, members, starts, shift, L, flat, index_dtype_probe):
    n = packed.size
    mask = (np.int64(1) << L) - 1
    inverse = np.empty(n, index_dtype_probe.dtype)
    firsts = np.empty(n, np.int64)
    u = -1
    prev = np.int64(-1)
    for j in range(n):
        k = packed[j] >> L
        i = members[starts[k >> shift] + (packed[j] & mask)]
        if j == 0 or k != prev:
            u += 1
            firsts[u] = i
            prev = k
        inverse[i] = u
    pts = np.empty((u + 1, 2), np.int64)
    for q in range(u + 1):
        pts[q, 0], pts[q, 1] = flat[firsts[q], 0], flat[firsts[q], 1]
    return pts, inverse


@_jit
def _keys_indexed(flat, tz, xmin, ymin, by, L):
    n = flat.shape[0]
    packed = np.empty(n, np.int64)
    for i in range(n):
        packed[i] = (((((flat[i, 0] >> tz) - xmin) << by) | ((flat[i, 1] >> tz) - ymin)) << L) | i
    return packed


@_jit
def _unpack_indexed(packed, L, flat, index_dtype_probe):
    """:func:`_unpack` of keys sorted with their row index in the low ``L`` bits."""
    n = packed.size
    mask = (np.int64(1) << L) - 1
    inverse = np.empty(n, index_dtype_probe.dtype)
    firsts = np.empty(n, np.int64)
    u = -1
    prev = np.int64(-1)
    for j in range(n):
        k = packed[j] >> L
        i = packed[j] & mask
        if j == 0 or k != prev:
            u += 1
            firsts[u] = i
            prev = k
        inverse[i] = u
    pts = np.empty((u + 1, 2), np.int64)
    for q in range(u + 1):
        pts[q, 0], pts[q, 1] = flat[firsts[q], 0], flat[firsts[q], 1]
    return pts, inverse


def unique_packed(flat: np.ndarray, tz: int, xmin: int, ymin: int, by: int, bits: int,
                  index_dtype=np.int64):
    """``(points, inverse)`` of :func:`unique_points`, or ``None``.

    ``None`` when key and rank do not pack into 63 bits (the caller then
    argsorts). ``index_dtype`` int32 halves the inverse (VTU connectivity).
    Where key and row index pack into 63 bits, one sort of the packed pairs
    (no buckets: about 3x faster, the same stable order).
    """
    flat = np.ascontiguousarray(flat, dtype=np.int64)
    L = max(flat.shape[0] - 1, 1).bit_length()
    if bits + L <= 63:  # key and row index in one int64: one sort gives the stable order
        packed = _keys_indexed(flat, np.int64(tz), np.int64(xmin), np.int64(ymin), np.int64(by),
                               np.int64(L))
        packed.sort()
        return _unpack_indexed(packed, np.int64(L), flat, np.zeros(1, index_dtype))
    B = min(bits, 22)
    shift = bits - B
    key, counts = _keys(flat, np.int64(tz), np.int64(xmin), np.int64(ymin), np.int64(by),
                        np.int64(shift), (1 << B) if bits else 1)
    L = max(int(counts.max()) - 1, 1).bit_length()
    if bits + L > 63:
        return None
    starts = np.zeros(counts.size, np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    del counts
    members = _pack(key, np.int64(shift), np.int64(L), starts)
    key.sort()
    return _unpack(key, members, starts, np.int64(shift), np.int64(L), flat,
                   np.zeros(1, index_dtype))


@_jit
def _bucket(key, shift, nb_):
    counts = np.zeros(nb_, np.int64)
    for i in range(key.size):
        counts[key[i] >> shift] += 1
    return counts


@_jit
def _ranks(packed, members, starts, shift, L):
    """Each key's index among the distinct sorted keys, and the first key index of each."""
    n = packed.size
    mask = (np.int64(1) << L) - 1
    inverse = np.empty(n, np.int64)
    firsts = np.empty(n, np.int64)
    u = -1
    prev = np.int64(-1)
    for j in range(n):
        k = packed[j] >> L
        i = members[starts[k >> shift] + (packed[j] & mask)]
        if j == 0 or k != prev:
            u += 1
            firsts[u] = i
            prev = k
        inverse[i] = u
    return firsts[:u + 1].copy(), inverse


def unique_inverse(key: np.ndarray):
    """``(first, inverse)`` of non-negative int64 keys: ``key[first]`` are the distinct keys, sorted.

    ``inverse[i]`` is key ``i``'s index among them (``np.unique(key,
    return_inverse=True)`` with one row per distinct key). ``key`` is
    overwritten. ``None`` when key and rank do not pack into 63 bits.
    """
    if key.size == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    bits = int(key.max()).bit_length()
    B = min(bits, 22)
    shift = bits - B
    counts = _bucket(key, np.int64(shift), 1 << B)
    L = max(int(counts.max()) - 1, 1).bit_length()
    if bits + L > 63:
        return None
    starts = np.zeros(counts.size, np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    del counts
    members = _pack(key, np.int64(shift), np.int64(L), starts)
    key.sort()
    return _ranks(key, members, starts, np.int64(shift), np.int64(L))


def unique_points(flat: np.ndarray, index_dtype=np.int64) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of an ``(m, 2)`` int64 array (sorted by x, then y) and each row's index.

    The trailing zero bits all coordinates share are dropped first, so ``(x, y)``
    usually packs into one int64 key and one ``argsort`` does the work (a
    ``lexsort`` otherwise); both are several times faster than
    ``np.unique(axis=0)``; where key and index pack into 63 bits the argsort is
    one vectorised ``np.sort`` (:mod:`trisplit.io.export._unique`), same result.
    ``index_dtype`` is the inverse's (int32 halves it where it fits).

    Examples
    --------
    >>> p, i = unique_points(np.array([[4, 0], [0, 8], [4, 0]]))
    >>> p.tolist(), i.tolist()
    ([[0, 8], [4, 0]], [1, 0, 1])
    """
    flat = np.asarray(flat, dtype=np.int64)
    if flat.shape[0] == 0:
        return flat.reshape(0, 2), np.empty(0, dtype=np.int64)
    common = int(np.bitwise_or.reduce(flat.ravel()))
    tz = max((common & -common).bit_length() - 1, 0) if common else 0
    xmin, ymin = int(flat[:, 0].min()) >> tz, int(flat[:, 1].min()) >> tz  # >> is monotone
    bx = ((int(flat[:, 0].max()) >> tz) - xmin).bit_length()
    by = ((int(flat[:, 1].max()) >> tz) - ymin).bit_length()
    if bx + by <= 62:
        done = unique_packed(flat, tz, xmin, ymin, by, bx + by, index_dtype)
        if done is not None:
            return done
        x, y = flat[:, 0] >> tz, flat[:, 1] >> tz
        key = ((x - xmin) << by) | (y - ymin)
        order = np.argsort(key)
        ks = key[order]
        first = np.empty(ks.size, dtype=bool)
        first[0] = True
        np.not_equal(ks[1:], ks[:-1], out=first[1:])
    else:
        order = np.lexsort((flat[:, 1], flat[:, 0]))
        ordered = flat[order]
        first = np.ones(len(ordered), dtype=bool)
        first[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    inverse = np.empty(order.size, dtype=index_dtype)
    inverse[order] = np.cumsum(first) - 1
    return flat[order[first]], inverse
