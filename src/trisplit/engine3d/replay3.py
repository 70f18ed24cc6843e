"""Rebuild a 3D state from its split history (what a 3D checkpoint keeps).

A 3D state is a function of the sequence of splits made on it: node pairs
``n0 + 2i, n0 + 2i + 1`` are the children of the ``i``-th split, whose
parent is ``parent[n0 + 2i]`` and whose increment is ``birth[n0 + 2i]``.
Replaying that sequence through the split kernel of
:mod:`trisplit.engine3d.split3` (one split at a time, in order, as the
batches of the run did) gives the same vertices, levels, contact lists
(entry for entry), live-grain order and per-level counts as the state that
made it, so a resumed run draws the same numbers on the same grains. The
replay checks that every parent exists, is a live grain when it splits and
is above the lattice's depth limit: a crafted history is refused, never
replayed into an inconsistent state.

Examples
--------
>>> import numpy as np
>>> from trisplit.engine3d.grains3 import Grains3
>>> from trisplit.engine3d.specimen3 import Specimen3
>>> from trisplit.engine3d.split3 import split_batch
>>> g = Grains3(Specimen3(1, 1, 1))
>>> split_batch(g, np.array([0, 3]), 1); split_batch(g, np.array([6]), 2)
>>> h = replay(Grains3(Specimen3(1, 1, 1)), *split_history(g))
>>> bool((h.V[:h.n_nodes] == g.V[:g.n_nodes]).all()), h.leaf_ids().tolist() == g.leaf_ids().tolist()
(True, True)
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine3d.split3 import _split_batch

__all__ = ["split_history", "replay", "ReplayError"]


class ReplayError(ValueError):
    """A split history that no run could have made (the split index and why)."""


def split_history(state) -> tuple[np.ndarray, np.ndarray]:
    """``(parents, births)`` of every split made on ``state``, in order (int32)."""
    n0 = state.specimen.n_grains
    first = np.arange(n0, state.n_nodes, 2)
    return state.parent[first].copy(), state.birth[first].copy()


@nb.njit(cache=True, nogil=True)
def _replay(i, parents, births, pos_of, max_level, leaves, n_leaves, n_nodes, V, level, child,
            parent, birth, cnt, pcode, head, nxt, oth, twin, ptr, box, level_counts,
            level_splits, periodic):
    """Replay splits ``i ..``; ``(next split, n_leaves, n_nodes, status)``.

    ``status`` 1: done; 0: the list pool must grow before split ``i``;
    -1 parent not a node, -2 parent not live, -3 parent at the depth limit,
    -4 increments going backwards.
    """
    one = np.empty(1, np.int64)
    while i < parents.shape[0]:
        g = parents[i]
        if g < 0 or g >= n_nodes:
            return i, n_leaves, n_nodes, -1
        if child[g] != -1:
            return i, n_leaves, n_nodes, -2
        if level[g] >= max_level:
            return i, n_leaves, n_nodes, -3
        if births[i] < 0 or (i > 0 and births[i] < births[i - 1]):
            return i, n_leaves, n_nodes, -4
        if ptr[0] + 3 * cnt[g, 0] + 2 > nxt.shape[0]:
            return i, n_leaves, n_nodes, 0
        one[0] = pos_of[g]
        n_leaves, n_nodes = _split_batch(one, leaves, n_leaves, n_nodes, births[i], V, level,
                                         child, parent, birth, cnt, pcode, head, nxt,
                                         oth, twin, ptr, box, level_counts, level_splits,
                                         periodic)
        pos_of[n_nodes - 2] = one[0]
        pos_of[n_nodes - 1] = n_leaves - 1
        i += 1
    return i, n_leaves, n_nodes, 1


_WHY = {-1: "its parent is not a node made before it", -2: "its parent had already split",
        -3: "its parent is at the lattice's depth limit",
        -4: "its increment is < 0 or before the previous split's"}


def replay(state, parents, births):
    """Make the splits ``(parents, births)`` on the fresh ``state``; ``state``.

    Raises
    ------
    ReplayError
        The history is not one a run can make (the message says which split).
    """
    parents = np.ascontiguousarray(parents, np.int64)
    births = np.ascontiguousarray(births, np.int64)
    n = parents.size
    state.reserve(n, 0)
    pos_of = np.full(state.n_nodes + 2 * n, -1, np.int64)
    pos_of[: state.n_leaves] = np.arange(state.n_leaves)
    sp = state.specimen
    i = 0
    while True:
        i, state.n_leaves, state.n_nodes, status = _replay(
            i, parents, births, pos_of, sp.max_level, state.leaves, state.n_leaves,
            state.n_nodes, state.V, state.level, state.child, state.parent, state.birth,
            state.cnt, state.pcode, state.head, state.nxt, state.oth, state.twin,
            state.ptr, sp.box, state.level_counts, state.level_splits,
            sp.periodic)
        if status == 1:
            return state
        if status < 0:
            raise ReplayError(f"split {i}: {_WHY[status]}")
        g = int(parents[i])
        state.reserve(0, max(3 * int(state.cnt[g, 0]) + 2, state.nxt.shape[0] // 2))
