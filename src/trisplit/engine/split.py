"""A chunk of splits: the new tree on all cores, the walks on all cores, the counts in order.

A split of grain ``g`` along its altitude ``RM`` (:mod:`trisplit.engine.contacts`
says which counts change and why) makes two children whose geometry depends
on ``g`` alone, and changes counts found by a walk: the bodies across the
half hypotenuse ``PM``, one exact point location each, and the one body
whose side spans ``M`` (its count rises). The walks are most of a split's
time (a chain of dependent reads through the tree), and they read only the
tree's geometry and links, never the counts.

So a chunk of a round's splits (``j = 0, 1, ...`` in the round's order,
making nodes ``n + 2j`` and ``n + 2j + 1``) is made in three passes:

1. :func:`grow`: every split's children and its ``child`` link, on all
   cores (no split reads another's);
2. the walks, on all cores: split ``j`` walks the tree *as it was before
   split j*, by treating every node whose children are ``n + 2j`` or later
   as a leaf (``limit`` in :func:`trisplit.engine.locate._locate`). That is
   exactly the tree a one-core run walks at that split: the splits before
   ``j`` are there, the others are not;
3. the counts and the live-grain bookkeeping, in the round's order (the
   caller: :func:`trisplit.engine.contacts.apply_splits`, the per-class
   sampler), from the walks, with what they touch asked for ahead.

Every byte written is what a sequential run writes, on any number of cores.
A chunk is all or nothing: :func:`ungrow` takes its links back if the third
pass does not run (an interrupt between passes).

Compiled with numba, cached on disk.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.locate import _DX, _DY, _across_in, _grain_vertices, _hyp_region, _param, _sign
from trisplit.engine.parallel import on_all_cores
from trisplit.engine.prefetch import prefetch

__all__ = ["chunks", "grow", "space_order", "ungrow"]

# splits made together: the walks take 16 bytes a split
CHUNK = 1 << 15
# nodes whose pages are faulted in ahead of the ones being made: 4 chunks (12 MB), or
# 1/64 of the tree if less (what a run reserved beyond its end is not touched)
_AHEAD = 8 * CHUNK

_jit = nb.njit(cache=True, nogil=True)
_inline = nb.njit(cache=True, nogil=True, inline="always")


@_inline
def _walk_pm(g, limit, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent):
    """The bodies across ``PM`` of grain ``g`` before node ``limit`` was made.

    Returns ``(n_pm, spans_m, raised, side)``: ``n_pm`` counts the bodies
    across the open half ``PM``; ``spans_m`` is 1 if a body (or a wall) runs
    past ``M``; ``raised`` is that body if it is a grain (else -1) and
    ``side`` its side on the line.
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
            limit,
        )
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
    return n_pm, spans_m, raised, raised_side


@_inline
def _grain(ids, leaves, j):
    """Split ``j``'s grain: ``ids`` are positions in ``leaves``, or node ids if it is empty."""
    return leaves[ids[j]] if leaves.shape[0] else ids[j]


@_inline
def _grow_one(g, c1, increment, S, rx, ry, dirs, level, child, parent, birth):
    k = level[g]
    d = dirs[g]
    Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(g, S, rx, ry, dirs, level)
    Mx = (Px + Qx) >> 1
    My = (Py + Qy) >> 1
    for c in (c1, c1 + 1):
        rx[c] = Mx
        ry[c] = My
        level[c] = k + 1
        child[c] = -1
        parent[c] = g
        birth[c] = increment
    dirs[c1] = (d + 3) & 7  # c1 = (M; R, P)
    dirs[c1 + 1] = (d + 5) & 7  # c2 = (M; Q, R)
    child[g] = c1


@nb.njit(cache=True, nogil=True, parallel=True)
def _grow_all(ids, leaves, lo, hi, n_nodes, increment, S, rx, ry, dirs, level, child, parent,
              birth):
    n = hi - lo
    for j in nb.prange(n):
        if j + 16 < n:
            prefetch(rx, _grain(ids, leaves, lo + j + 16))
        _grow_one(_grain(ids, leaves, lo + j), n_nodes + 2 * j, increment, S,
                  rx, ry, dirs, level, child, parent, birth)


@_inline
def _ask_region(g, stage, rx, child, parent):
    """Prefetch the next node a walk from ``g`` reads (:func:`_hyp_region`, then down).

    Stage 0: the region's root if the ids tell it, else the parent; stage
    1 (once those have arrived): the root's two children (adjacent
    records), else the grandparent.
    """
    p = parent[g]
    if p < 0:
        return
    if ((g ^ p) & 1) == 0:
        r = p ^ 1
        if stage == 0:
            prefetch(rx, r)
        else:
            c = child[r]
            if c >= 0:
                prefetch(rx, c)
                prefetch(rx, c + 1)
    elif stage == 0:
        prefetch(rx, p)
    else:
        q = parent[p]
        if q >= 0:
            prefetch(rx, q)


@_inline
def _walk_one(ids, leaves, lo, j, n, n_nodes, nx, ny, S, periodic, diag,
              rx, ry, dirs, level, child, parent, out):
    # the walks to come, one node further down each stage, so their misses
    # overlap this walk: the grain 12 ahead, the start of its region 8
    # ahead, and the region's children (or the next ancestor) 4 ahead
    if j + 12 < n:
        prefetch(rx, _grain(ids, leaves, lo + j + 12))
    if j + 8 < n:
        _ask_region(_grain(ids, leaves, lo + j + 8), 0, rx, child, parent)
    if j + 4 < n:
        _ask_region(_grain(ids, leaves, lo + j + 4), 1, rx, child, parent)
    g = _grain(ids, leaves, lo + j)
    n_pm, spans_m, raised, side = _walk_pm(g, n_nodes + 2 * j, nx, ny, S, periodic, diag,
                                           rx, ry, dirs, level, child, parent)
    out[j, 0] = raised
    out[j, 1] = (n_pm << 4) | (side << 2) | spans_m


@nb.njit(cache=True, nogil=True, parallel=True)
def _walk_all(ids, leaves, lo, hi, n_nodes, nx, ny, S, periodic, diag,
              rx, ry, dirs, level, child, parent, out):
    n = hi - lo
    for j in nb.prange(n):
        _walk_one(ids, leaves, lo, j, n, n_nodes, nx, ny, S, periodic, diag,
                  rx, ry, dirs, level, child, parent, out)


@_inline
def _count(g, c1, walk, level, cnt, level_counts, level_splits):
    """Split ``g``'s counts from its walk (children ``c1, c1 + 1``); returns the raised body.

    ``walk`` is the split's row of :func:`grow`'s walks: the raised body, and
    ``n_pm << 4 | side << 2 | spans_m``.
    """
    raised = walk[0]
    v = walk[1]
    n_pm = v >> 4
    spans_m = v & 1
    if raised >= 0:
        cnt[raised, (v >> 2) & 3] += 1
    c2 = c1 + 1
    # c1 = (M; R, P): sides MR (sibling), MP (half hypotenuse), RP (old leg 0)
    cnt[c1, 0] = 1
    cnt[c1, 1] = n_pm
    cnt[c1, 2] = cnt[g, 0]
    # c2 = (M; Q, R): sides MQ (other half), MR (sibling), QR (old leg 1)
    cnt[c2, 0] = cnt[g, 2] + spans_m - n_pm
    cnt[c2, 1] = 1
    cnt[c2, 2] = cnt[g, 1]
    k = level[g]
    level_counts[k] -= 1
    level_counts[k + 1] += 2
    level_splits[k] += 1
    return raised


def chunks(n: int):
    """The ``(lo, hi)`` chunks of ``n`` splits, and a walks buffer for :func:`grow`."""
    out = np.empty((min(CHUNK, n), 2), np.int64)
    return [(lo, min(lo + CHUNK, n)) for lo in range(0, n, CHUNK)], out


def grow(state, ids: np.ndarray, leaves: np.ndarray, lo: int, hi: int, increment: int,
         out: np.ndarray) -> np.ndarray:
    """Passes 1 and 2 for splits ``ids[lo:hi]``: the children, then the walks (returned).

    ``ids`` are positions in ``leaves`` (or node ids if ``leaves`` is empty);
    the children of split ``j`` are nodes ``state.n_nodes + 2 (j - lo)`` and
    the next. ``state.n_nodes`` and the counts are left to the caller's
    ordered pass, which must run next (or :func:`ungrow`).
    """
    args = (ids, leaves, lo, hi, state.n_nodes)
    tree = (state.rx, state.ry, state.dirs, state.level, state.child, state.parent)
    walks = out[: hi - lo]
    # the pages of the next chunks' nodes, faulted in while this one is made
    state.fault_ahead(state.n_nodes + 2 * (hi - lo) + min(_AHEAD, state.n_nodes // 64))
    # one kernel for any number of splits: a small chunk runs it on this
    # thread alone (``items``, engine/parallel.py), which wakes no other
    on_all_cores(_grow_all, *args, np.int32(increment), state.S, *tree, state.birth,
                 items=hi - lo)
    on_all_cores(_walk_all, *args, *state.specimen_arrays, *tree, walks, items=hi - lo)
    return walks


@_jit
def _ungrow(ids, leaves, lo, hi, child):
    for j in range(lo, hi):
        child[_grain(ids, leaves, j)] = -1


def ungrow(state, ids: np.ndarray, leaves: np.ndarray, lo: int, hi: int) -> None:
    """Take back :func:`grow`'s links for splits ``ids[lo:hi]`` (their ordered pass did not run)."""
    _ungrow(ids, leaves, lo, hi, state.child)


@nb.njit(cache=True, nogil=True, parallel=True)
def _space_keys(sel, rx, ry, sh, row, out):
    """``(ry >> sh) * row + (rx >> sh)`` of each selected grain into ``out`` (16 or 64 bits), on all cores.

    The grains' records are scattered: numpy's gather waits for each in
    turn, this asks for them ahead (docs/speed.md).
    """
    n = sel.shape[0]
    for j in nb.prange(n):
        if j + 16 < n:
            prefetch(rx, sel[j + 16])
        g = sel[j]
        out[j] = (ry[g] >> sh) * row + (rx[g] >> sh)


@_jit
def _by_key(sel, key, n_keys, out):
    """``sel`` stably sorted by ``key`` (``0 <= key < n_keys``) into ``out``: a counting sort."""
    start = np.zeros(n_keys + 1, np.int64)
    for j in range(key.shape[0]):
        start[key[j] + 1] += 1
    for k in range(n_keys):
        start[k + 1] += start[k]
    for j in range(key.shape[0]):
        k = key[j]
        out[start[k]] = sel[j]
        start[k] += 1


def space_order(state, sel: np.ndarray) -> np.ndarray:
    """Grains ``sel`` (node ids) in space order: rows of 1/16 squares, stable.

    Consecutive point locations then walk the same top of the tree (fewer
    cache misses). The per-class sampler splits in this order; its bytes
    depend on it. Where the cells number at most 2^16 (specimens up to
    about 15 x 15 squares) the keys are 16-bit and sorted by counting
    (6 bytes a grain); else by numpy's stable argsort of 64-bit keys.
    """
    sel = np.ascontiguousarray(sel, dtype=np.int32)
    sh = max(state.S - 4, 0)
    row = (state.specimen.nx + 1) << 4
    n_keys = ((state.specimen.ny + 1) << 4) * row
    small = n_keys <= np.iinfo(np.uint16).max + 1
    key = np.empty(sel.size, np.uint16 if small else np.int64)
    on_all_cores(_space_keys, sel, state.rx, state.ry, sh, row, key, items=sel.size)
    if not small:
        return sel[np.argsort(key, kind="stable")]
    out = np.empty_like(sel)
    _by_key(sel, key, n_keys, out)
    return out
