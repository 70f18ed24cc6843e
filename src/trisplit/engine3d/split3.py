"""One split of a tetrahedral grain and what it does to the contact lists (the 3D split kernel).

A split of ``g`` into ``a, b`` (:func:`_split_one`, shared by the batch
kernel :func:`split_batch`, the per-class sampler's
:mod:`trisplit.engine3d.classes3` and the replay of
:mod:`trisplit.engine3d.replay3`) bisects it along its refinement edge
(:mod:`trisplit.engine3d.lattice3`) and updates only the lists the split
touches, as :mod:`trisplit.engine3d.contacts3` says: ``a`` and ``b`` touch
each other; each former neighbour ``h`` of ``g`` touches the child (or
both) holding the part of ``g``'s face it touched, found from which face of
``g`` it touches (whole faces go to one child, a cut face takes one or two
exact face tests, :func:`_halves`); a child touches a wall iff one of its
faces lies in the wall's plane.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine3d.contacts3 import (
    _drop_of,
    _link,
    _offset,
    _push,
    _same_plane,
    _separated,
    _set_planes,
    _tri2,
    _walls,
)

__all__ = ["split_batch", "entries_needed"]

_jit = nb.njit(cache=True, nogil=True)
_inline = nb.njit(cache=True, nogil=True, inline="always")


@_inline
def bisect_vertices(V, g, a, lev):
    """The vertices of ``g``'s children ``a, a + 1`` (Maubach's bisection at level ``lev``).

    The refinement edge is ``x0 x_t`` with ``t = 3 - lev % 3`` and midpoint ``z``:
    ``a = (x0, .., x_{t-1}, z, x_{t+1}, ..)``, ``b = (x1, .., x_t, z, x_{t+1}, ..)``
    (:func:`trisplit.engine3d.lattice3.bisect`).
    """
    b = a + 1
    t = 3 - lev % 3
    for c in range(3):
        z = (np.int64(V[g, 0, c]) + V[g, t, c]) // 2
        for i in range(4):
            V[a, i, c] = V[g, i, c]
            V[b, i, c] = V[g, i, c]
        V[a, t, c] = z
        for i in range(t):
            V[b, i, c] = V[g, i + 1, c]
        V[b, t, c] = z


@_jit
def _overlap(V, x, fx, h, fh, code, P, Q):
    """Whether face ``fx`` of ``x`` and face ``fh`` of ``h`` (both in one plane) overlap."""
    drop = _drop_of(code)
    _tri2(V, x, fx, drop, P)
    _tri2(V, h, fh, drop, Q)
    return not _separated(P, Q, P) and not _separated(P, Q, Q)


@_jit
def _halves(V, pcode, g, t, a, b, h, P, Q, box, periodic):
    """Whether neighbour ``h`` of ``g`` touches child ``a``, child ``b``: ``_touch`` of each, faster.

    ``h`` touches ``g`` across one face ``f`` of ``g`` (two convex grains touch in one
    plane), found among the coplanar face pairs (the one that overlaps, if
    several). Face ``f`` opposite ``x0`` is ``b``'s, the one opposite ``x_t`` is ``a``'s;
    the two others hold the refinement edge and are cut in halves, ``a``'s face
    opposite its vertex ``f`` and ``b``'s opposite its vertex ``f - 1`` (``f < t``) or
    ``f``: ``h`` touches a half iff their faces overlap, and the other half if it
    misses the first (the halves make up ``f``).
    """
    f = -1
    fh = -1
    found = 0
    for i in range(4):
        ci = pcode[g, i]
        oi = _offset(V, g, i, ci)
        for j in range(4):
            if ci == pcode[h, j] and _same_plane(ci, oi, _offset(V, h, j, ci), box, periodic):
                if found == 0:
                    f, fh = i, j
                found += 1
    if found > 1:  # coplanar faces that do not touch too (on a wall, say): the one that does
        for i in range(4):
            ci = pcode[g, i]
            oi = _offset(V, g, i, ci)
            for j in range(4):
                if ci == pcode[h, j] and _same_plane(ci, oi, _offset(V, h, j, ci), box, periodic) \
                        and _overlap(V, g, i, h, j, ci, P, Q):
                    f, fh = i, j
    if f == 0:
        return False, True
    if f == t:
        return True, False
    code = pcode[g, f]
    if not _overlap(V, a, f, h, fh, code, P, Q):
        return False, True
    return True, _overlap(V, b, f - 1 if f < t else f, h, fh, code, P, Q)


@_inline
def _split_one(g, a, increment, V, level, child, parent, birth, cnt, pcode, head, nxt,
               oth, twin, ptr, box, level_counts, level_splits, periodic, P, Q, raised):
    """Split grain ``g`` into nodes ``a, a + 1``, its contact lists handed down exactly.

    Writes to ``raised`` (if it has room) the former neighbours that touch
    both children (their count rose by one); returns how many there are.
    """
    b = a + 1
    lev = level[g]
    t = 3 - lev % 3  # the refinement edge x0 x_t
    bisect_vertices(V, g, a, lev)
    for x in (a, b):
        level[x] = lev + 1
        child[x] = -1
        parent[x] = g
        birth[x] = increment
        head[x] = -1
        cnt[x, 2] = 0
        _set_planes(V, x, pcode)
    child[g] = a
    _link(head, nxt, oth, twin, ptr, a, b)
    na = 1
    nb_ = 1
    n_raised = 0
    e = head[g]
    while e >= 0:
        h = oth[e]
        r = twin[e]  # h's entry for g
        ta, tb = _halves(V, pcode, g, t, a, b, h, P, Q, box, periodic)
        if ta:
            oth[r] = a
            f = _push(head, nxt, oth, ptr, a, h)
            twin[f] = r
            twin[r] = f
            na += 1
            if tb:
                _link(head, nxt, oth, twin, ptr, b, h)
                cnt[h, 0] += 1
                nb_ += 1
                if n_raised < raised.shape[0]:
                    raised[n_raised] = h
                n_raised += 1
        else:
            oth[r] = b
            f = _push(head, nxt, oth, ptr, b, h)
            twin[f] = r
            twin[r] = f
            nb_ += 1
        nxt_e = nxt[e]
        nxt[e] = ptr[1]  # freed: on the free list
        ptr[1] = e
        e = nxt_e
    head[g] = -1
    cnt[a, 0] = na
    cnt[b, 0] = nb_
    cnt[a, 1] = _walls(V, pcode, a, box, periodic)
    cnt[b, 1] = _walls(V, pcode, b, box, periodic)
    level_counts[lev] -= 1
    level_counts[lev + 1] += 2
    level_splits[lev] += 1
    return n_raised


@_jit
def _split_batch(pos, leaves, n_leaves, n_nodes, increment, V, level, child, parent, birth,
                 cnt, pcode, head, nxt, oth, twin, ptr, box, level_counts,
                 level_splits, periodic):
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    none = np.empty(0, np.int64)
    for s in range(pos.shape[0]):
        g = leaves[pos[s]]
        a = n_nodes
        n_nodes += 2
        _split_one(g, a, increment, V, level, child, parent, birth, cnt, pcode, head,
                   nxt, oth, twin, ptr, box, level_counts, level_splits, periodic, P, Q,
                   none)
        leaves[pos[s]] = a
        leaves[n_leaves] = a + 1
        n_leaves += 1
    return n_leaves, n_nodes


def entries_needed(state, pos: np.ndarray) -> int:
    """Upper bound of new list entries the splits of positions ``pos`` take."""
    ids = state.leaves[pos]
    return int(3 * state.cnt[ids, 0].astype(np.int64).sum() + 2 * pos.size)


def split_batch(state, pos: np.ndarray, increment: int) -> None:
    """Split the grains at leaf positions ``pos`` (in order), contacts kept exact."""
    pos = np.asarray(pos, dtype=np.int64)
    if not pos.size:
        return
    state.reserve(pos.size, entries_needed(state, pos))
    state.n_leaves, state.n_nodes = _split_batch(
        pos, state.leaves, state.n_leaves, state.n_nodes, increment, state.V, state.level,
        state.child, state.parent, state.birth, state.cnt, state.pcode, state.head,
        state.nxt, state.oth, state.twin, state.ptr, state.specimen.box,
        state.level_counts, state.level_splits, state.specimen.periodic)
