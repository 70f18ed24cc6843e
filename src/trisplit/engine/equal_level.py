"""Which live grains touch a grain of their own level (the Sammis rule's test).

Sammis et al. (1987), as :class:`trisplit.engine.rules.SammisRule` reads
them: a loaded grain is endangered while it shares a side segment with a
grain of the same level. The test walks a grain's sides with the exact
point location of :mod:`trisplit.engine.contacts`. A flag per node is kept
in ``state.aux`` (derivable from the grain columns, never saved): the first
call walks every grain, later calls only the grains made since the previous
call and the grains across their sides, since a split changes no other
grain's neighbourhood. A round then costs what it split plus one compiled
pass over the flags, not a walk of every grain.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.locate import _across, _grain_vertices, _side
from trisplit.engine.parallel import on_all_cores

__all__ = ["equal_neighbours"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _has_equal(g, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent):
    """Whether leaf ``g`` shares a side segment with a leaf of its own level."""
    k = level[g]
    Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(g, S, rx, ry, dirs, level)
    for side in range(3):
        x, y, ex, ey, nxd, nyd, tB = _side(side, Rx, Ry, Px, Py, Qx, Qy)
        while True:
            h, hs, t_far, fx, fy = _across(
                g, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, level, child,
                parent,
            )
            if h >= 0 and level[h] == k:
                return True
            if h < 0 or t_far >= tB:
                break
            x = fx
            y = fy
    return False


# the walks only read the tree, so they run on all cores
_par = nb.njit(cache=True, nogil=True, parallel=True)


@_par
def _flag_all(leaf_ids, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent, flags):
    for i in nb.prange(leaf_ids.shape[0]):
        g = leaf_ids[i]
        flags[g] = _has_equal(g, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent)


@_par
def _flag_new(first, n_nodes, nx, ny, S, periodic, diag, rx, ry, dirs, level, child, parent, flags):
    """Refresh the flags the splits that made nodes ``first..n_nodes-1`` can change.

    A split of ``g`` (level ``k``) into grains of level ``k + 1`` changes
    only grains across the new grains' sides: one of level ``k + 1`` gains
    an equal neighbour; one of level ``k`` may have lost ``g`` and is walked
    again; no other flag can change. A new grain's own flag comes from the
    same walk.

    Every write sets a flag to its true value in the current tree (``True``
    only for a grain that has an equal neighbour, else the grain's own
    walk), so the new grains are taken on all cores in any order and the
    flags come out the same.
    """
    for c in nb.prange(first, n_nodes):
        if child[c] >= 0:
            continue
        kc = level[c]
        mine = False
        Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(c, S, rx, ry, dirs, level)
        for side in range(3):
            x, y, ex, ey, nxd, nyd, tB = _side(side, Rx, Ry, Px, Py, Qx, Qy)
            while True:
                h, hs, t_far, fx, fy = _across(
                    c, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, level,
                    child, parent,
                )
                if h >= 0:
                    if level[h] == kc:
                        mine = True
                        flags[h] = True
                    elif level[h] == kc - 1:
                        flags[h] = _has_equal(h, nx, ny, S, periodic, diag, rx, ry, dirs,
                                              level, child, parent)
                if h < 0 or t_far >= tB:
                    break
                x = fx
                y = fy
        flags[c] = mine


@_jit
def _flagged(leaves, n_leaves, finest, level, flags, out):
    n = 0
    for i in range(n_leaves):
        g = leaves[i]
        if flags[g] and level[g] <= finest:
            out[n] = i
            n += 1
    return n


def equal_neighbours(state, finest: int) -> np.ndarray:
    """Positions (into ``state.leaves``) of loaded grains touching a grain of their level.

    Loaded: level ``<= finest``; touching: sharing a side segment (Sammis et al.).

    The flags are kept in ``state.aux["equal_level"]`` (derivable, never
    saved): the first call walks every grain, later calls only the grains
    made since the previous call and their neighbours.
    """
    sp = state.specimen_arrays
    args = (state.rx, state.ry, state.dirs, state.level, state.child, state.parent)
    seen = state.memo.get("equal_level_nodes")
    if "equal_level" not in state.aux or seen is None or seen > state.n_nodes:
        flags = state.add_aux("equal_level", np.bool_)
        on_all_cores(_flag_all, state.leaf_ids(), *sp, *args, flags)
    elif seen < state.n_nodes:
        on_all_cores(_flag_new, np.int64(seen), np.int64(state.n_nodes), *sp, *args,
                     state.aux["equal_level"], items=state.n_nodes - seen)
    state.memo["equal_level_nodes"] = state.n_nodes
    out = np.empty(state.n_leaves, dtype=np.int64)
    n = _flagged(state.leaves, state.n_leaves, np.int64(finest), state.level,
                 state.aux["equal_level"], out)
    return out[:n]
