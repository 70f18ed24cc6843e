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
:mod:`trisplit.io.validate.tetrahedra`; the split kernel is :mod:`trisplit.engine3d.split3`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["touch", "build_contacts", "contact_pairs", "neighbour_pairs"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _plane(V, g, f):
    """``(normal code, offset, drop axis)`` of face ``f`` (the one without vertex ``f``) of ``g``."""
    i0 = 1 if f == 0 else 0
    i1 = 2 if f <= 1 else 1
    i2 = 3 if f <= 2 else 2
    ax = np.int64(V[g, i1, 0]) - V[g, i0, 0]
    ay = np.int64(V[g, i1, 1]) - V[g, i0, 1]
    az = np.int64(V[g, i1, 2]) - V[g, i0, 2]
    bx = np.int64(V[g, i2, 0]) - V[g, i0, 0]
    by = np.int64(V[g, i2, 1]) - V[g, i0, 1]
    bz = np.int64(V[g, i2, 2]) - V[g, i0, 2]
    nx = ay * bz - az * by
    ny = az * bx - ax * bz
    nz = ax * by - ay * bx
    # the nine normal directions have components 0 or +-m: keep the signs
    nx = (nx > 0) - (nx < 0)
    ny = (ny > 0) - (ny < 0)
    nz = (nz > 0) - (nz < 0)
    if nx < 0 or (nx == 0 and (ny < 0 or (ny == 0 and nz < 0))):
        nx, ny, nz = -nx, -ny, -nz
    code = (nx + 1) * 9 + (ny + 1) * 3 + (nz + 1)
    off = nx * np.int64(V[g, i0, 0]) + ny * np.int64(V[g, i0, 1]) + nz * np.int64(V[g, i0, 2])
    drop = 0 if nx != 0 else (1 if ny != 0 else 2)
    return code, off, drop


@_jit
def _set_planes(V, g, pcode):
    """Cache the planes of ``g``'s four faces."""
    for f in range(4):
        code, off, drop = _plane(V, g, f)
        pcode[g, f] = code


@_jit
def _offset(V, g, f, code):
    """The offset ``n . p`` of face ``f`` of ``g`` whose normal ``n`` has ``code`` (:func:`_plane`)."""
    i0 = 1 if f == 0 else 0
    nx = code // 9 - 1
    ny = (code // 3) % 3 - 1
    nz = code % 3 - 1
    return nx * np.int64(V[g, i0, 0]) + ny * np.int64(V[g, i0, 1]) + nz * np.int64(V[g, i0, 2])


@_jit
def _drop_of(code):
    """Axis dropped in the projection of a face with normal ``code``: its first non-zero one."""
    if code // 9 != 1:
        return 0
    if (code // 3) % 3 != 1:
        return 1
    return 2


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
def _same_plane(code, oa, ob, box, periodic):
    """Whether offsets ``oa, ob`` of two faces with normal ``code`` name one plane.

    In a periodic specimen the planes ``x = 0`` and ``x = X`` (``y``, ``z``
    likewise) are one: a face on one touches a face on the other.
    """
    if oa == ob:
        return True
    if not periodic or not (code == 22 or code == 16 or code == 14):
        return False
    top = box[_drop_of(code)]
    return (oa == 0 and ob == top) or (oa == top and ob == 0)


@_jit
def _touch(V, pcode, a, b, P, Q, box, periodic):
    for fa in range(4):
        ca = pcode[a, fa]
        oa = _offset(V, a, fa, ca)
        for fb in range(4):
            if ca != pcode[b, fb] or not _same_plane(ca, oa, _offset(V, b, fb, ca), box, periodic):
                continue
            da = _drop_of(ca)
            _tri2(V, a, fa, da, P)
            _tri2(V, b, fb, da, Q)
            if not _separated(P, Q, P) and not _separated(P, Q, Q):
                return True
    return False


def touch(V, a, b, box=None, periodic: bool = False) -> bool:
    """Whether grains ``a`` and ``b`` share a face region of positive area.

    With ``periodic``, faces on opposite sides of the ``box`` (the upper
    corner, lattice units) touch too.
    """
    box = np.zeros(3, np.int64) if box is None else np.asarray(box, np.int64)
    return bool(_touch_pair(V, a, b, box, bool(periodic)))


@_jit
def _touch_pair(V, a, b, box, periodic):
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    pcode = np.empty((2, 4), np.int8)
    W = np.empty((2, 4, 3), np.int64)
    W[0] = V[a]
    W[1] = V[b]
    _set_planes(W, 0, pcode)
    _set_planes(W, 1, pcode)
    return _touch(W, pcode, 0, 1, P, Q, box, periodic)


@_jit
def _walls(V, pcode, g, box, periodic):
    """Walls touched by ``g``: faces in the planes ``x = 0, x = X, ...`` (ids -1 .. -6).

    None in a periodic specimen (no walls).
    """
    n = 0
    if periodic:
        return 0
    for f in range(4):
        code = pcode[g, f]
        # axis normals: (1,0,0) -> 22, (0,1,0) -> 16, (0,0,1) -> 14
        if code == 22 or code == 16 or code == 14:
            off = _offset(V, g, f, code)
            if off == 0 or off == box[_drop_of(code)]:
                n += 1
    return n


@_jit
def _push(head, nxt, oth, ptr, g, h):
    """Add ``h`` to ``g``'s list; the new entry."""
    if ptr[1] >= 0:  # the last entry freed
        e = ptr[1]
        ptr[1] = nxt[e]
    else:
        e = ptr[0]
        ptr[0] += 1
    oth[e] = h
    nxt[e] = head[g]
    head[g] = e
    return e


@_jit
def _link(head, nxt, oth, twin, ptr, g, h):
    """Add the contact ``g - h`` to both lists, each entry the other's twin."""
    e = _push(head, nxt, oth, ptr, g, h)
    f = _push(head, nxt, oth, ptr, h, g)
    twin[e] = f
    twin[f] = e


@_jit
def _near(i, n, periodic, out):
    """The distinct cube indices ``i - 1, i, i + 1`` along an axis of ``n`` (wrapped if periodic)."""
    m = 0
    for d in range(-1, 2):
        j = i + d
        if periodic:
            j %= n
        elif j < 0 or j >= n:
            continue
        seen = False
        for r in range(m):
            seen = seen or out[r] == j
        if not seen:
            out[m] = j
            m += 1
    return m


@_jit
def _build(V, n0, nx, ny, nz, head, nxt, oth, twin, ptr, cnt, pcode, box, periodic):
    P = np.empty((3, 2), np.int64)
    Q = np.empty((3, 2), np.int64)
    xi = np.empty(3, np.int64)
    yj = np.empty(3, np.int64)
    zk = np.empty(3, np.int64)
    for g in range(n0):
        _set_planes(V, g, pcode)
    for g in range(n0):
        c = g // 6
        mi = _near(c % nx, nx, periodic, xi)
        mj = _near((c // nx) % ny, ny, periodic, yj)
        mk = _near(c // (nx * ny), nz, periodic, zk)
        for rk in range(mk):
            for rj in range(mj):
                for ri in range(mi):
                    c2 = (zk[rk] * ny + yj[rj]) * nx + xi[ri]
                    for h in range(6 * c2, 6 * c2 + 6):
                        if h > g and _touch(V, pcode, g, h, P, Q, box, periodic):
                            _link(head, nxt, oth, twin, ptr, g, h)
                            cnt[g, 0] += 1
                            cnt[h, 0] += 1
        cnt[g, 1] = _walls(V, pcode, g, box, periodic)
        cnt[g, 2] = 0


def build_contacts(state) -> None:
    """Fill the contact lists, planes and ``cnt`` of a fresh state's initial grains."""
    sp = state.specimen
    state.cnt[: sp.n_grains] = 0
    _build(state.V, sp.n_grains, sp.nx, sp.ny, sp.nz, state.head, state.nxt, state.oth,
           state.twin, state.ptr, state.cnt, state.pcode, sp.box,
           sp.periodic)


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


@_jit
def _all_pairs(ids, head, nxt, oth, out_g, out_h):
    n = 0
    for i in range(ids.shape[0]):
        e = head[ids[i]]
        while e >= 0:
            out_g[n] = ids[i]
            out_h[n] = oth[e]
            n += 1
            e = nxt[e]
    return n


def neighbour_pairs(state, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(g, h)``: every grain ``h`` in the kept contact list of each live grain ``g`` of ``nodes``."""
    ids = np.ascontiguousarray(nodes, dtype=np.int64)
    size = int(state.cnt[ids, 0].sum())
    g, h = np.empty(size, np.int64), np.empty(size, np.int64)
    n = _all_pairs(ids, state.head, state.nxt, state.oth, g, h)
    return g[:n], h[:n]
