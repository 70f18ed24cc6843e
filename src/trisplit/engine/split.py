"""One split of a grain, and a chunk of splits walked on every core.

A split of grain ``g`` along its altitude ``RM`` does two things
(:mod:`trisplit.engine.contacts` says which counts change and why):

* :func:`_walk_pm` **reads**: it walks the bodies across the half
  hypotenuse ``PM``, one exact point location each, counting them and
  finding the body whose side spans ``M``. This is most of a split's time:
  a chain of dependent reads through the tree.
* :func:`_apply` **writes**: the two children, the parent's ``child``, the
  counts, the level tallies, and the one count that rises.

The walks of many splits only read, so :func:`walk_chunk` runs a chunk's
walks on all cores; the caller then applies the splits one by one in the
round's order, so every byte written is what a sequential run writes.

A walk made before the chunk's earlier splits were applied is the walk the
sequential order makes iff no body it visited splits earlier in the chunk:
a leaf keeps its triangle, so it holds the same points until it splits, and
the walk's other reads (ancestors, the grain itself) do not change in a
round. Before walking, :func:`walk_chunk` marks each grain of the chunk in
``child`` with its place, ``-2 - j`` (still "a leaf" to every ``child < 0``
test), so a walk that visits a grain which splits before it flags itself;
the apply pass walks a flagged split again, in order (:func:`_walked`).
The marks are overwritten as the grains split.

Compiled with numba, cached on disk.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.locate import _DX, _DY, _across_in, _grain_vertices, _hyp_region, _param, _sign
from trisplit.engine.parallel import on_all_cores
from trisplit.engine.prefetch import prefetch

__all__ = ["chunks", "space_order", "unmark", "walk_chunk"]

# splits walked together: the results take 16 bytes a split
CHUNK = 1 << 15
# below this many splits the threads cost more than they save
_PARALLEL_MIN = 1 << 11
_NO_WALKS = np.zeros((0, 2), np.int64)
_FLAGGED = 2


@nb.njit(cache=True, nogil=True, inline="always")
def _walk_pm(g, mine, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent):
    """The bodies across ``PM`` of leaf ``g``: ``(n_pm, spans_m, raised, side, flagged)``.

    ``n_pm`` counts the bodies across the open half ``PM``; ``spans_m`` is 1
    if a body (or a wall) runs past ``M``; ``raised`` is that body if it is a
    grain (else -1) and ``side`` its side on the line. ``mine >= 0`` is the
    split's place in a marked chunk: ``flagged`` is 1 if the walk visited a
    grain marked with a smaller place (it stops there: the result is void).
    """
    Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(g, S, rx, ry, dirs, level)
    d = dirs[g]
    Mx = (Px + Qx) >> 1
    My = (Py + Qy) >> 1
    nxd = _DX[d]
    nyd = _DY[d]
    ex = _sign(Mx - Px)
    ey = _sign(My - Py)
    tM = _param(ex, ey, Mx, My)
    x = Px
    y = Py
    n_pm = 0
    spans_m = 0
    raised = -1
    raised_side = 0
    region = _hyp_region(g, 2 * nx * ny, parent)  # where every body across PM lies
    while True:
        h, side, t_far, fx, fy = _across_in(
            region, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, level, child,
        )
        if mine >= 0 and h >= 0 and -2 - child[h] >= 0 and -2 - child[h] < mine:
            return 0, 0, -1, 0, 1
        n_pm += 1
        if h < 0:
            spans_m = 1
            break
        if t_far > tM:
            spans_m = 1
            raised = h
            raised_side = side
            break
        if t_far == tM:
            break
        x = fx
        y = fy
    return n_pm, spans_m, raised, raised_side, 0


@nb.njit(cache=True, nogil=True, inline="always")
def _walked(g, j, walks, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent):
    """Split ``j`` of a chunk's walk: from :func:`walk_chunk`'s ``walks``, or walked now.

    Walked now (in order, so exact) when there are no walks or this one is flagged.
    """
    if walks.shape[0] == 0 or walks[j, 1] & _FLAGGED:
        n_pm, spans_m, raised, side, _ = _walk_pm(g, -1, nx, ny, S, periodic, diag,
                                                  rx, ry, dirs, level, child, parent)
        return n_pm, spans_m, raised, side
    v = walks[j, 1]
    return v >> 4, v & 1, walks[j, 0], (v >> 2) & 3


@nb.njit(cache=True, nogil=True, inline="always")
def _apply(g, n_pm, spans_m, raised, side, n_nodes, increment, S,
           rx, ry, dirs, level, child, parent, birth, cnt, level_counts, level_splits):
    """Split leaf ``g`` into nodes ``n_nodes, n_nodes + 1`` given its walk; returns ``raised``."""
    if raised >= 0:
        cnt[raised, side] += 1
    k = level[g]
    d = dirs[g]
    Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(g, S, rx, ry, dirs, level)
    Mx = (Px + Qx) >> 1
    My = (Py + Qy) >> 1
    c1 = n_nodes
    c2 = n_nodes + 1
    for c in (c1, c2):
        rx[c] = Mx
        ry[c] = My
        level[c] = k + 1
        child[c] = -1
        parent[c] = g
        birth[c] = increment
    dirs[c1] = (d + 3) & 7
    dirs[c2] = (d + 5) & 7
    # c1 = (M; R, P): sides MR (sibling), MP (half hypotenuse), RP (old leg 0)
    cnt[c1, 0] = 1
    cnt[c1, 1] = n_pm
    cnt[c1, 2] = cnt[g, 0]
    # c2 = (M; Q, R): sides MQ (other half), MR (sibling), QR (old leg 1)
    cnt[c2, 0] = cnt[g, 2] + spans_m - n_pm
    cnt[c2, 1] = 1
    cnt[c2, 2] = cnt[g, 1]
    child[g] = c1
    level_counts[k] -= 1
    level_counts[k + 1] += 2
    level_splits[k] += 1
    return raised


@nb.njit(cache=True, nogil=True, inline="always")
def _split_one(g, j, walks, n_nodes, increment, nx, ny, S, periodic, diag,
               rx, ry, dirs, level, child, parent, birth, cnt, level_counts, level_splits):
    """Split leaf ``g`` (split ``j`` of its chunk); returns the grain whose count rose, or -1."""
    n_pm, spans_m, raised, side = _walked(g, j, walks, nx, ny, S, periodic, diag,
                                          rx, ry, dirs, level, child, parent)
    return _apply(g, n_pm, spans_m, raised, side, n_nodes, increment, S,
                  rx, ry, dirs, level, child, parent, birth, cnt, level_counts, level_splits)


@nb.njit(cache=True, nogil=True, parallel=True)
def _walk_marked(ids, leaves, lo, hi, nx, ny, S, periodic, diag,
                 rx, ry, dirs, level, child, parent, out):
    n = hi - lo
    for j in range(n):
        g = leaves[ids[lo + j]] if leaves.shape[0] else ids[lo + j]
        child[g] = -2 - j
    for j in nb.prange(n):
        if j + 8 < n:  # the record of a split to come, so its miss overlaps this walk
            f = leaves[ids[lo + j + 8]] if leaves.shape[0] else ids[lo + j + 8]
            prefetch(rx, f)
            p = parent[leaves[ids[lo + j + 4]] if leaves.shape[0] else ids[lo + j + 4]]
            if p >= 0:
                prefetch(rx, p)
        g = leaves[ids[lo + j]] if leaves.shape[0] else ids[lo + j]
        n_pm, spans_m, raised, side, flagged = _walk_pm(g, j, nx, ny, S, periodic, diag,
                                                        rx, ry, dirs, level, child, parent)
        out[j, 0] = raised
        out[j, 1] = (n_pm << 4) | (side << 2) | (flagged << 1) | spans_m


def chunks(n: int):
    """The ``(lo, hi)`` chunks of ``n`` splits, and a results buffer for :func:`walk_chunk`."""
    out = np.empty((min(CHUNK, n), 2), np.int64)
    return [(lo, min(lo + CHUNK, n)) for lo in range(0, n, CHUNK)], out


def walk_chunk(state, ids: np.ndarray, leaves: np.ndarray, lo: int, hi: int,
               out: np.ndarray) -> np.ndarray:
    """Walk splits ``ids[lo:hi]`` on all cores; the walks to hand to the apply loop.

    ``ids`` are positions in ``leaves`` (or node ids if ``leaves`` is empty).
    Marks the chunk's grains in ``state.child`` (module docstring): every one
    of them must then be split, in order, before anything else reads the tree.
    A chunk too small to be worth the threads is not walked (an empty result:
    the apply loop walks each split itself).
    """
    if hi - lo < _PARALLEL_MIN:
        return _NO_WALKS
    on_all_cores(_walk_marked, ids, leaves, lo, hi, *state.specimen_arrays, state.rx, state.ry,
                 state.dirs, state.level, state.child, state.parent, out)
    return out[: hi - lo]


@nb.njit(cache=True, nogil=True)
def _unmark(ids, leaves, lo, hi, child):
    for j in range(lo, hi):
        g = leaves[ids[j]] if leaves.shape[0] else ids[j]
        if child[g] < -1:
            child[g] = -1


def unmark(state, ids: np.ndarray, leaves: np.ndarray, lo: int, hi: int) -> None:
    """Clear the marks of splits ``ids[lo:hi]`` not made (a chunk cut short by an error)."""
    _unmark(ids, leaves, lo, hi, state.child)


@nb.njit(cache=True, nogil=True, parallel=True)
def _space_keys(sel, rx, ry, sh, row, out):
    """``(ry >> sh) * row + (rx >> sh)`` of each selected grain, on all cores.

    The grains' records are scattered: numpy's gather waits for each in
    turn (about 90 ns a grain at 10^7), this asks for them ahead (about 12).
    """
    n = sel.shape[0]
    for j in nb.prange(n):
        if j + 16 < n:
            prefetch(rx, sel[j + 16])
        g = sel[j]
        out[j] = (ry[g] >> sh) * row + (rx[g] >> sh)


def space_order(state, sel: np.ndarray) -> np.ndarray:
    """Grains ``sel`` (node ids) in space order: rows of 1/16 squares, stable.

    Consecutive point locations then walk the same top of the tree (fewer
    cache misses). The per-class sampler splits in this order; its bytes
    depend on it.
    """
    sel = np.ascontiguousarray(sel, dtype=np.int32)
    sh = max(state.S - 4, 0)
    row = (state.specimen.nx + 1) << 4
    key = np.empty(sel.size, np.int64)
    on_all_cores(_space_keys, sel, state.rx, state.ry, sh, row, key)
    if ((state.specimen.ny + 1) << 4) * row <= np.iinfo(np.uint16).max:
        key = key.astype(np.uint16)  # the same stable order, by radix sort
    return sel[np.argsort(key, kind="stable")]
