"""Shared-edge contacts, kept exact and local through the split tree.

Two grains touch iff their boundaries share a segment of positive length; a
grain side on a wall touches that wall. For every live grain
the state keeps ``cnt[g, s]``: the number of bodies across side ``s``
(``0 = RP``, ``1 = RQ``, ``2 = PQ``). Two convex grains share at most one
segment, so with walls (or periodic specimens of at least 3 x 3 squares) the
coordination number is ``C = cnt[g, 0] + cnt[g, 1] + cnt[g, 2]``.

A split of grain ``g`` along ``RM`` changes few counts, and only these:

* the legs ``RP`` and ``RQ`` pass whole to one child each, so the bodies
  across them keep their counts;
* the hypotenuse ``PQ`` is cut at ``M``; the one body whose side contains
  ``M`` in its interior (if any) now touches both children: its count rises
  by one;
* the children count 1 (each other) plus what lies across their halves.

Finding "what lies across" is an exact point location in the split tree
(:mod:`trisplit.engine.locate`).
Walking from one end of a side to the other, one neighbour at a time,
enumerates the bodies across it; :func:`contact_pairs` does this for every
grain and is how the run's contact set is compared with an independent
recompute (:mod:`trisplit.io.validate.geometry`).

The kernels are compiled with numba and cached on disk after the first run.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.classes import W, _cls
from trisplit.engine.locate import _across, _grain_vertices, _locate, _side
from trisplit.engine.parallel import on_all_cores
from trisplit.engine.prefetch import prefetch
from trisplit.engine.split import _count, chunks, grow, ungrow

__all__ = ["apply_splits", "check_counts", "contact_pairs", "locate_point", "rebuild_counts",
           "rebuild_tree", "tree_leaves"]

_jit = nb.njit(cache=True, nogil=True)


# how far ahead a split loop asks for the nodes of the splits to come
_AHEAD = 8


@_jit
def _ask(j, lo, hi, ids, leaves, walks, rx, cnt):
    """Prefetch the records and counts split ``j + 16`` of a chunk ``lo:hi`` will touch.

    The grain's, and the raised body's (known from the split's walk);
    ``ids`` are leaf positions (``leaves`` given) or node ids (``leaves`` empty).
    """
    far = j + 2 * _AHEAD
    if far < hi:
        g = leaves[ids[far]] if leaves.shape[0] else ids[far]
        prefetch(rx, g)
        prefetch(cnt[g], 0)
        h = walks[far - lo, 0]
        if h >= 0:
            prefetch(rx, h)
            prefetch(cnt[h], 0)


@_jit
def _count_all(positions, lo, hi, walks, leaves, n_leaves, n_nodes,
               rx, level, cnt, level_counts, level_splits):
    """The ordered pass of ``leaves[positions[lo:hi]]`` (:mod:`trisplit.engine.split`)."""
    for j in range(lo, hi):
        _ask(j, lo, hi, positions, leaves, walks, rx, cnt)
        pos = positions[j]
        _count(leaves[pos], n_nodes, walks[j - lo], level, cnt, level_counts, level_splits)
        leaves[pos] = n_nodes
        leaves[n_leaves] = n_nodes + 1
        n_nodes += 2
        n_leaves += 1
    return n_leaves, n_nodes


@_jit
def _count_all_tracked(positions, lo, hi, walks, leaves, n_leaves, n_nodes,
                       rx, level, cnt, level_counts, level_splits, leaf_class, leaf_pos):
    """:func:`_count_all`, also keeping each live grain's class in ``leaves`` order.

    ``leaf_class[i]`` is the (level, C) class of ``leaves[i]`` and
    ``leaf_pos[g]`` the place of live grain ``g`` in ``leaves``: a split
    sets both for its children and refreshes the class of the grain whose
    count it raised.
    """
    for j in range(lo, hi):
        _ask(j, lo, hi, positions, leaves, walks, rx, cnt)
        if j + _AHEAD < hi and walks[j + _AHEAD - lo, 0] >= 0:
            prefetch(leaf_class, leaf_pos[walks[j + _AHEAD - lo, 0]])  # its class, now here
        pos = positions[j]
        h = _count(leaves[pos], n_nodes, walks[j - lo], level, cnt, level_counts, level_splits)
        leaves[pos] = n_nodes
        leaves[n_leaves] = n_nodes + 1
        leaf_pos[n_nodes] = pos
        leaf_pos[n_nodes + 1] = n_leaves
        leaf_class[pos] = _cls(n_nodes, level, cnt, W)
        leaf_class[n_leaves] = _cls(n_nodes + 1, level, cnt, W)
        if h >= 0:
            leaf_class[leaf_pos[h]] = _cls(h, level, cnt, W)
        n_nodes += 2
        n_leaves += 1
    return n_leaves, n_nodes


@_jit
def _pairs(leaf_ids, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent, cnt, out,
           fix=False):
    """Walk every side of grains ``leaf_ids``; the pairs into ``out`` (as room allows).

    Returns the number of contacts walked, or ``-1 - g`` for the first grain
    whose walk disagrees with its kept counts; with ``fix`` the walk sets
    the counts instead (a state rebuilt from its tree: checkpoints).
    """
    n = 0
    n_ids = leaf_ids.shape[0]
    for j in range(n_ids):
        if j + _AHEAD < n_ids:  # the grain to come, and its parent (its climb's start)
            f = leaf_ids[j + _AHEAD]
            prefetch(rx, f)
            p = parent[leaf_ids[j + _AHEAD // 2]]
            if p >= 0:
                prefetch(rx, p)
        g = leaf_ids[j]
        verts = _grain_vertices(g, S, rx, ry, dirs, level)
        Rx, Ry, Px, Py, Qx, Qy = verts
        for side in range(3):
            x, y, ex, ey, nxd, nyd, tB = _side(side, Rx, Ry, Px, Py, Qx, Qy)
            found = 0
            while True:
                h, hs, t_far, fx, fy = _across(
                    g, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, level,
                    child, parent,
                )
                if n < out.shape[0]:
                    out[n, 0] = g
                    out[n, 1] = side
                    out[n, 2] = h
                n += 1
                found += 1
                if h < 0 or t_far >= tB:
                    break
                x = fx
                y = fy
            if fix:
                cnt[g, side] = found
            elif found != cnt[g, side]:
                return -1 - g
    return n


def apply_splits(state, positions: np.ndarray, increment: int) -> None:
    """Split the grains at ``positions`` of ``state.leaves`` (in that order).

    The final geometry and contact counts do not depend on the order. Each
    chunk of splits is grown and walked on all cores, then counted in order
    (:mod:`trisplit.engine.split`), so the bytes are a sequential run's.
    """
    positions = np.ascontiguousarray(positions, dtype=np.int64)
    state.reserve(positions.size)
    tracked = "leaf_class" in state.leaf_aux  # the per-grain sampler's cache (selection.py)
    parts, out = chunks(positions.size)
    for lo, hi in parts:
        first = state.n_nodes
        try:
            walks = grow(state, positions, state.leaves, lo, hi, increment, out)
            args = (positions, lo, hi, walks, state.leaves, state.n_leaves, state.n_nodes,
                    state.rx, state.level, state.cnt, state.level_counts, state.level_splits)
            if tracked:
                state.n_leaves, state.n_nodes = _count_all_tracked(
                    *args, state.leaf_aux["leaf_class"], state.slot)
            else:
                state.n_leaves, state.n_nodes = _count_all(*args)
        finally:
            if state.n_nodes == first:  # stopped between the passes: the chunk is not made
                ungrow(state, positions, state.leaves, lo, hi)


@nb.njit(cache=True, nogil=True, parallel=True)
def _walk_counts(leaf_ids, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent, cnt,
                 fix=False):
    """:func:`_pairs` with no output, in parallel chunks: (contacts walked, first bad grain or -1)."""
    n_chunks = 64
    totals = np.zeros(n_chunks, np.int64)
    bad = np.full(n_chunks, -1, np.int64)
    size = (leaf_ids.shape[0] + n_chunks - 1) // n_chunks
    none = np.empty((0, 3), np.int64)
    for c in nb.prange(n_chunks):
        lo = min(c * size, leaf_ids.shape[0])
        hi = min(lo + size, leaf_ids.shape[0])
        n = _pairs(leaf_ids[lo:hi], nx, ny, S, periodic, diag, rx, ry, dirs, level, child,
                   parent, cnt, none, fix)
        if n < 0:
            bad[c] = -1 - n
        else:
            totals[c] = n
    first = -1
    for c in range(n_chunks):
        if bad[c] >= 0:
            first = bad[c]
            break
    return totals.sum(), first


def check_counts(state) -> None:
    """Walk every side of every live grain and compare with the kept counts.

    What :func:`contact_pairs` checks, without keeping the pairs (a 10^8-grain
    state has about 4 x 10^8 of them), on all cores: the walks only read.
    Raises ``AssertionError`` naming the first grain whose walk disagrees.
    """
    leaf_ids = np.ascontiguousarray(state.leaf_ids())
    total, bad = on_all_cores(_walk_counts, leaf_ids, *state.specimen_arrays, state.rx, state.ry,
                              state.dirs, state.level, state.child, state.parent, state.cnt)
    if bad >= 0:  # every side's walk matched its count otherwise, so the totals agree
        raise AssertionError(f"contact walk disagrees with kept counts at grain {bad}")


def rebuild_counts(state) -> None:
    """Set every live grain's contact counts by the walk :func:`check_counts` makes.

    The counts a run keeps are those walks' (the engine's own consistency,
    :func:`check_counts`), so a state rebuilt from its tree (a checkpoint,
    :func:`rebuild_tree`) gets them
    exactly, without saving them; the tree must be sound (checked first).
    """
    leaf_ids = np.ascontiguousarray(state.leaf_ids())
    on_all_cores(_walk_counts, leaf_ids, *state.specimen_arrays, state.rx, state.ry, state.dirs,
                 state.level, state.child, state.parent, state.cnt, True)


@_jit
def _tree_leaves(parent, n0, n, where, leaves):
    """The live list a run's splits leave, replayed in node order (:func:`_count_all`'s rule)."""
    for g in range(n0):
        leaves[g] = g
        where[g] = g
    n_leaves = n0
    for c in range(n0, n, 2):
        pos = where[parent[c]]
        leaves[pos] = c  # the first child in its parent's slot
        where[c] = pos
        leaves[n_leaves] = c + 1  # the second appended
        where[c + 1] = n_leaves
        n_leaves += 1
    return n_leaves


def tree_leaves(state) -> None:
    """Rebuild ``state.leaves`` from its tree: the order :func:`apply_splits` makes.

    Each split puts its first child in its grain's place in ``leaves`` and
    appends the second, and the children of the ``i``-th split are nodes
    ``n0 + 2i, n0 + 2i + 1``; so replaying the splits in node order gives
    the live list of the run, in its draw order. (A sampler keeping its own
    lists, :mod:`trisplit.engine.sampler`, orders them otherwise: its list is saved.)
    The tree must be sound (every split names an earlier live grain, checked first).
    """
    where = np.empty(state.n_nodes, np.int32)
    n = _tree_leaves(state.parent, state.specimen.n_grains, state.n_nodes, where, state.leaves)
    if n != state.n_leaves:
        raise AssertionError(f"the tree leaves {n} grains, the state counts {state.n_leaves}")


def rebuild_tree(state, split_cnt: np.ndarray, leaves: bool = True) -> None:
    """Set the columns of a 2D state its tree determines (after ``Grains.from_columns`` without them).

    ``child`` from ``parent`` (the children of the ``i``-th split are nodes
    ``n0 + 2i`` and the next); ``leaves`` (if ``leaves``) in the order the
    splits made it (:func:`tree_leaves`); ``cnt`` of every split grain from
    ``split_cnt`` (its counts when it split, one row per split: a count
    changes only while its grain lives) and of every live grain by walking
    its sides (:func:`rebuild_counts`). The tree must be sound
    (:func:`trisplit.io.checkpoint_check.check_arrays`).

    Examples
    --------
    >>> from trisplit.engine.grains import Grains
    >>> from trisplit.engine.specimen import Specimen
    >>> g = Grains(Specimen(2, 1)); g.split(np.array([1, 2]), 1); g.split(np.array([0]), 2)
    >>> cols, parents = g.columns(), g.parent[4 : g.n_nodes : 2]
    >>> h = Grains.from_columns(g.specimen, {k: v for k, v in cols.items()
    ...                         if k not in ("child", "cnt", "leaves")},
    ...                         g.level_counts, g.level_splits, n_leaves=g.n_leaves)
    >>> rebuild_tree(h, g.cnt[parents])
    >>> all((h.columns()[k] == v).all() for k, v in cols.items())
    True
    """
    n0, n = state.specimen.n_grains, state.n_nodes
    parents = state.parent[n0:n:2]
    state.child[:n] = -1
    state.child[parents] = np.arange(n0, n, 2, dtype=np.int32)
    state.cnt[parents] = split_cnt
    if leaves:
        tree_leaves(state)
    rebuild_counts(state)


def contact_pairs(state) -> np.ndarray:
    """Every (grain, side, body) contact of the live grains, by walking sides.

    Returns an ``(n, 3)`` int64 array: grain id, its side index, and the body
    across (a grain id or a negative wall id). Raises ``AssertionError`` if
    a walk disagrees with the kept counts (the engine's own consistency).
    """
    leaf_ids = state.leaf_ids()
    total = int(state.cnt[leaf_ids].sum())
    out = np.empty((total, 3), dtype=np.int64)
    n = _pairs(leaf_ids, *state.specimen_arrays, state.rx, state.ry, state.dirs,
               state.level, state.child, state.parent, state.cnt, out)
    if n < 0:
        raise AssertionError(f"contact walk disagrees with kept counts at grain {-1 - n}")
    if n != total:
        raise AssertionError(f"contact walk found {n} contacts, counts say {total}")
    return out


def locate_point(state, x: int, y: int, e: tuple[int, int], n: tuple[int, int]) -> int:
    """Body containing the lattice point ``(x, y)`` pushed by ``eps*e + eps**2*n``."""
    body, _, _ = _locate(np.int64(x), np.int64(y), e[0], e[1], n[0], n[1],
                         *state.specimen_arrays, state.rx, state.ry, state.dirs, state.child)
    return int(body)
