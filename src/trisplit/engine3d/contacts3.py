"""Face contacts of tetrahedral grains, kept exact and local through every split.

Two grains touch iff a face of one and a face of the other lie in the same
plane and overlap over a positive area; a face on a boundary plane touches
that wall. ``C`` is the number of distinct bodies touched (grains plus
walls; ``>= 4`` since every face touches something).

The state keeps the contact graph as adjacency lists (a pool of linked
entries, both directions stored) and per grain ``cnt[g] = (grain
neighbours, walls touched, 0)``, so ``C = cnt[g].sum()`` as in the 2D engine.
A split of ``g`` into ``a, b`` changes only these lists:

* ``a`` and ``b`` touch each other (the new face);
* each former neighbour ``h`` of ``g`` touches ``a``, ``b`` or both (the
  faces of ``g`` are split between the children, whole or halved), found
  by the exact face test below; in ``h``'s list ``g`` is replaced by the
  child(ren) it touches;
* a child touches a wall iff one of its faces lies in the wall's plane.

The face test is exact integer arithmetic: a face's plane is its normal
``n`` (one of nine directions, components in ``{-1, 0, 1}`` after dividing
the cross product by its largest component) with a canonical sign, and the
offset ``n . p``; two faces in the same plane are projected on the two
coordinates other than the normal's first non-zero one and overlap over a
positive area iff no edge normal of either triangle separates them (the
separating-axis theorem for open convex sets). Every product stays below
``2**61`` (:mod:`trisplit.engine3d.lattice3`). The independent recompute is
:mod:`trisplit.io.validate.three`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["touch", "build_contacts", "split_batch", "contact_pairs", "entries_needed"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _plane(V, g, f):
    """``(normal code, offset, drop axis)`` of face ``f`` (the one without vertex ``f``) of ``g``."""
    i0 = 1 if f == 0 else 0
    i1 = 2 if f <= 1 else 1
    i2 = 3 if f <= 2 else 2
    ax = V[g, i1, 0] - V[g, i0, 0]
    ay = V[g, i1, 1] - V[g, i0, 1]
    az = V[g, i1, 2] - V[g, i0, 2]
    bx = V[g, i2, 0] - V[g, i0, 0]
    by = V[g, i2, 1] - V[g, i0, 1]
    bz = V[g, i2, 2] - V[g, i0, 2]
    nx = ay * bz - az * by
    ny = az * bx - ax * bz
    nz = ax * by - ay * bx
    m = max(abs(nx), abs(ny), abs(nz))
    nx //= m
    ny //= m
    nz //= m
    if nx < 0 or (nx == 0 and (ny < 0 or (ny == 0 and nz < 0))):
        nx, ny, nz = -nx, -ny, -nz
    code = (nx + 1) * 9 + (ny + 1) * 3 + (nz + 1)
    off = nx * V[g, i0, 0] + ny * V[g, i0, 1] + nz * V[g, i0, 2]
    drop = 0 if nx != 0 else (1 if ny != 0 else 2)
    return code, off, drop


@_jit
def _tri2(V, g, f, drop, out):
    """The face's three vertices projected (``drop`` removed) into ``out`` (3 x 2)."""
    u = 1 if drop == 0 else 0
    w = 1 if drop == 2 else 2
    r = 0
    for i in range(4):
        if i != f:
            out[r, 0] = V[g, i, u]
            out[r, 1] = V[g, i, w]
            r += 1


@_jit
def _separated(P, Q, T):
    for i in range(3):
        j = (i + 1) % 3
        ex = T[j, 0] - T[i, 0]
        ey = T[j, 1] - T[i, 1]
        pmin = pmax = -ey * P[0, 0] + ex * P[0, 1]
        qmin = qmax = -ey * Q[0, 0] + ex * Q[0, 1]
        for r in range(1, 3):
            p = -ey * P[r, 0] + ex * P[r, 1]
            q = -ey * Q[r, 0] + ex * Q[r, 1]
            pmin = min(pmin, p)
            pmax = max(pmax, p)
            qmin = min(qmin, q)
            qmax = max(qmax, q)
        if pmax <= qmin or qmax <= pmin:
            return True
    return False


@_jit
def _touch(V, a, b, P, Q):
    for fa in range(4):
        ca, oa, da = _plane(V, a, fa)
        for fb in range(4):
            cb, ob, db = _plane(V, b, fb)
            if ca != cb or oa != ob:
                continue
            _tri2(V, a, fa, da, P)
            _tri2(V, b, fb, da, Q)
            if not _separated(P, Q, P) and not _separated(P, Q, Q):
                return True
    return False


@_jit
def touch(V, a, b):
    """Whether grains ``a`` and ``b`` share a face region of positive area."""
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    return _touch(V, a, b, P, Q)


@_jit
def _walls(V, g, box):
    """Walls touched by ``g``: faces in the planes ``x = 0, x = X, ...`` (ids -1 .. -6)."""
    n = 0
    for f in range(4):
        code, off, drop = _plane(V, g, f)
        # axis normals: (1,0,0) -> 22, (0,1,0) -> 16, (0,0,1) -> 14
        if code == 22 or code == 16 or code == 14:
            if off == 0 or off == box[drop]:
                n += 1
    return n


@_jit
def _push(head, nxt, oth, ptr, free, g, h):
    if ptr[1] > 0:
        ptr[1] -= 1
        e = free[ptr[1]]
    else:
        e = ptr[0]
        ptr[0] += 1
    oth[e] = h
    nxt[e] = head[g]
    head[g] = e


@_jit
def _build(V, n0, nx, ny, nz, head, nxt, oth, ptr, free, cnt, box):
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    for g in range(n0):
        c = g // 6
        i = c % nx
        j = (c // nx) % ny
        k = c // (nx * ny)
        ng = 0
        for dk in range(-1, 2):
            for dj in range(-1, 2):
                for di in range(-1, 2):
                    ii, jj, kk = i + di, j + dj, k + dk
                    if ii < 0 or jj < 0 or kk < 0 or ii >= nx or jj >= ny or kk >= nz:
                        continue
                    c2 = (kk * ny + jj) * nx + ii
                    for h in range(6 * c2, 6 * c2 + 6):
                        if h != g and _touch(V, g, h, P, Q):
                            _push(head, nxt, oth, ptr, free, g, h)
                            ng += 1
        cnt[g, 0] = ng
        cnt[g, 1] = _walls(V, g, box)
        cnt[g, 2] = 0


def build_contacts(state) -> None:
    """Fill the contact lists and ``cnt`` of a fresh state's initial grains."""
    sp = state.specimen
    _build(state.V, sp.n_grains, sp.nx, sp.ny, sp.nz, state.head, state.nxt, state.oth,
           state.ptr, state.free, state.cnt, sp.box)


@_jit
def _replace(head, nxt, oth, h, old, new):
    e = head[h]
    while e >= 0:
        if oth[e] == old:
            oth[e] = new
            return
        e = nxt[e]


@_jit
def _split_batch(pos, leaves, n_leaves, n_nodes, increment, V, level, child, parent, birth,
                 cnt, head, nxt, oth, ptr, free, box, level_counts, level_splits):
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    for s in range(pos.shape[0]):
        g = leaves[pos[s]]
        a = n_nodes
        b = n_nodes + 1
        n_nodes += 2
        lev = level[g]
        t = 3 - lev % 3
        for c in range(3):
            z = (V[g, 0, c] + V[g, t, c]) // 2
            for i in range(4):
                V[a, i, c] = V[g, i, c]
                V[b, i, c] = V[g, i, c]
            # a = (x0, .., x_{t-1}, z, x_{t+1}, ..); b = (x1, .., x_t, z, x_{t+1}, ..)
            V[a, t, c] = z
            for i in range(t):
                V[b, i, c] = V[g, i + 1, c]
            V[b, t, c] = z
        for x in (a, b):
            level[x] = lev + 1
            child[x] = -1
            parent[x] = g
            birth[x] = increment
            head[x] = -1
            cnt[x, 2] = 0
        child[g] = a
        _push(head, nxt, oth, ptr, free, a, b)
        _push(head, nxt, oth, ptr, free, b, a)
        na = 1
        nb_ = 1
        e = head[g]
        while e >= 0:
            h = oth[e]
            ta = _touch(V, a, h, P, Q)
            tb = _touch(V, b, h, P, Q)
            if ta:
                _replace(head, nxt, oth, h, g, a)
                _push(head, nxt, oth, ptr, free, a, h)
                na += 1
                if tb:
                    _push(head, nxt, oth, ptr, free, h, b)
                    cnt[h, 0] += 1
            else:
                _replace(head, nxt, oth, h, g, b)
            if tb:
                _push(head, nxt, oth, ptr, free, b, h)
                nb_ += 1
            nxt_e = nxt[e]
            free[ptr[1]] = e
            ptr[1] += 1
            e = nxt_e
        head[g] = -1
        cnt[a, 0] = na
        cnt[b, 0] = nb_
        cnt[a, 1] = _walls(V, a, box)
        cnt[b, 1] = _walls(V, b, box)
        leaves[pos[s]] = a
        leaves[n_leaves] = b
        n_leaves += 1
        level_counts[lev] -= 1
        level_counts[lev + 1] += 2
        level_splits[lev] += 1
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
        state.child, state.parent, state.birth, state.cnt, state.head, state.nxt, state.oth,
        state.ptr, state.free, state.specimen.box, state.level_counts, state.level_splits)


@_jit
def _pairs(ids, head, nxt, oth, out):
    n = 0
    for i in range(ids.shape[0]):
        g = ids[i]
        e = head[g]
        while e >= 0:
            if oth[e] > g:
                out[n, 0] = g
                out[n, 1] = oth[e]
                n += 1
            e = nxt[e]
    return n


def contact_pairs(state) -> np.ndarray:
    """The grain-grain contacts the state keeps, ``(n, 2)`` node ids ``a < b``, sorted."""
    ids = state.leaf_ids().astype(np.int64)
    out = np.empty((int(state.cnt[ids, 0].sum()) // 2 + 1, 2), np.int64)
    n = _pairs(ids, state.head, state.nxt, state.oth, out)
    pairs = out[:n]
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
