"""The per-class sampler's splits of tetrahedra: the class moves each split makes.

:mod:`trisplit.engine.sampler` keeps the live grains in (level, C) classes
(:mod:`trisplit.engine.classes`) and draws each round per class. In 3D a
split of ``g`` into ``a, b`` (:func:`trisplit.engine3d.split3._split_one`)
moves, in class terms:

* ``g`` out of its class, ``a`` and ``b`` into theirs (level ``k + 1``);
* every former neighbour touching both children (its count rose by one)
  from ``C`` to ``C + 1``, unless both lie in the tail column.

Unlike a 2D split (one raised body), a 3D split can raise several, so a
chunk is cut where its buffer of moves or the contact pool could run out;
the sampler makes the moves on its worker while the next chunk splits, as in
2D. The moves are written as :func:`trisplit.engine.classes.apply_ops` reads
them. The selection is split in node order (the drawn order within a class is
random; node order keeps nearby nodes' columns together in memory): the
geometry and contacts do not depend on the order, only node numbering does.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.classes import W, _cls, _move_raised
from trisplit.engine3d.split3 import _split_one

__all__ = ["class_chunks", "split_order"]

# splits per chunk handed to the worker (as the 2D sampler's chunks)
CHUNK = 1 << 15


@nb.njit(cache=True, nogil=True)
def _chunk(sel, i, hi, n_nodes, increment, V, level, child, parent, birth, cnt, pcode,
           head, nxt, oth, twin, ptr, box, level_counts, level_splits, periodic, w, ops,
           sizes):
    """Split ``sel[i:hi]`` (node ids) in order, writing the class moves to ``ops``.

    Stops before a split whose moves (``3 + 2 C``) or list entries
    (``3 C + 2``) might not fit. Returns ``(next split, n_nodes, moves written)``.
    """
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    raised = np.empty(0, np.int64)
    n = 0
    while i < hi:
        g = sel[i]
        c_g = cnt[g, 0]
        if n + 3 + 2 * c_g > ops.shape[0] or ptr[0] + 3 * c_g + 2 > nxt.shape[0]:
            break
        if raised.shape[0] < c_g:
            raised = np.empty(2 * c_g, np.int64)
        c = _cls(g, level, cnt, w)
        ops[n, 0] = -1 - c
        ops[n, 1] = g
        sizes[c] -= 1
        n += 1
        a = n_nodes
        n_nodes += 2
        n_raised = _split_one(g, a, increment, V, level, child, parent, birth, cnt, pcode,
                              head, nxt, oth, twin, ptr, box, level_counts,
                              level_splits, periodic, P, Q, raised)
        for x in (a, a + 1):
            c = _cls(x, level, cnt, w)
            ops[n, 0] = c
            ops[n, 1] = x
            sizes[c] += 1
            n += 1
        for j in range(n_raised):
            h = raised[j]
            n = _move_raised(h, level, cnt, w, ops, sizes, n)
        i += 1
    return i, n_nodes, n


def split_order(state, sel: np.ndarray) -> np.ndarray:
    """The order the per-class sampler splits ``sel`` (node ids) in: node order."""
    return np.sort(np.asarray(sel, dtype=np.int32))


def class_chunks(state, sel: np.ndarray, increment: int, sizes: np.ndarray, buffer):
    """Split ``sel`` (node ids, room for their nodes reserved) chunk by chunk.

    Yields ``(ops, n_ops)`` per chunk: the class moves to make, in order.
    ``buffer(rows)`` gives a moves buffer; ``sizes`` (the class sizes once
    every move yielded is made) follows.
    """
    sel = np.ascontiguousarray(sel, dtype=np.int64)
    sp = state.specimen
    i, n = 0, sel.size
    while i < n:
        hi = min(i + CHUNK, n)
        c = state.cnt[sel[i:hi], 0].astype(np.int64)
        ops = buffer(int(3 * (hi - i) + 2 * c.sum()))
        # room for the chunk's entries (an upper bound; a split that still would not
        # fit stops the chunk, and the next one reserves again)
        state.reserve(0, int(3 * c.sum() + 2 * (hi - i)))
        first = i
        i, state.n_nodes, n_ops = _chunk(
            sel, i, hi, state.n_nodes, increment, state.V, state.level, state.child,
            state.parent, state.birth, state.cnt, state.pcode, state.head,
            state.nxt, state.oth, state.twin, state.ptr, sp.box,
            state.level_counts, state.level_splits, sp.periodic, W, ops, sizes)
        state.n_leaves += i - first
        yield ops, n_ops
