"""Exact point location in the split tree: which body lies just across a grain's side.

The split tree is the spatial index the run keeps anyway: the roots are the
squares of the specimen (a uniform grid), and every internal node is cut by
one altitude. A query point sits on a grain side and is pushed symbolically,
by ``eps * e + eps**2 * n`` (``e`` the direction along the side, ``n`` its
outward normal), into the side and just across it, so the location is exact:
all tests are signs of small integer combinations of lattice coordinates,
never a float tolerance.

A search climbs from the grain's parent to the first ancestor whose triangle
holds the point, then descends (:func:`_locate_near`); a point in no ancestor
falls back to the search from the squares (:func:`_locate`), which handles
walls and periods. Used by the split kernel and the contact walks
(:mod:`trisplit.engine.contacts`) and the Sammis rule's neighbour test
(:mod:`trisplit.engine.equal_level`). Compiled with numba, cached on disk.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.lattice import DIR_X as _DX_NP
from trisplit.engine.lattice import DIR_Y as _DY_NP

# compiled helpers for contacts.py and equal_level.py; no public names
__all__: list[str] = []

_DX = _DX_NP.copy()
_DY = _DY_NP.copy()
_NOWHERE = np.iinfo(np.int64).max

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _sgn(a, b, c):
    """Sign of ``a + eps*b + eps**2*c`` for an infinitesimal ``eps > 0``."""
    if a != 0:
        return 1 if a > 0 else -1
    if b != 0:
        return 1 if b > 0 else -1
    if c != 0:
        return 1 if c > 0 else -1
    return 0


@_jit
def _locate(x, y, nxd, nyd, exd, eyd, nx, ny, S, periodic, diag, rx, ry, dirs, child,
            limit=_NOWHERE):
    """Leaf containing ``(x, y) + eps*(nxd, nyd) + eps**2*(exd, eyd)``.

    Callers on a side pass the direction along the side first and the
    outward normal second: the point then lies inside the side's segment
    and just across it, even at a corner of the specimen.

    Returns ``(body, sx, sy)``: a grain id (``>= 0``) or a wall id (-1 left,
    -2 right, -3 bottom, -4 top), and the number of periods ``sx, sy`` that
    were subtracted to bring the point into the specimen (periodic only).
    ``limit``: the tree as it was before node ``limit`` was made (a node
    whose children are ``limit`` or later is a leaf; :mod:`trisplit.engine.split`).
    """
    qx = x >> S
    if x == (qx << S) and _sgn(0, nxd, exd) < 0:
        qx -= 1
    qy = y >> S
    if y == (qy << S) and _sgn(0, nyd, eyd) < 0:
        qy -= 1
    sx = 0
    sy = 0
    if qx < 0 or qx >= nx:
        if not periodic:
            return (-1 if qx < 0 else -2), 0, 0
        sx = qx // nx
        qx -= sx * nx
        x -= (sx * nx) << S
    if qy < 0 or qy >= ny:
        if not periodic:
            return (-3 if qy < 0 else -4), 0, 0
        sy = qy // ny
        qy -= sy * ny
        y -= (sy * ny) << S
    sq = qy * nx + qx
    lx = x - (qx << S)
    ly = y - (qy << S)
    if diag[sq] > 0:
        below = _sgn(lx - ly, nxd - nyd, exd - eyd) > 0
    else:
        below = _sgn(lx + ly - (np.int64(1) << S), nxd + nyd, exd + eyd) < 0
    node = _descend(2 * sq + (0 if below else 1), x, y, nxd, nyd, exd, eyd, rx, ry, dirs, child,
                    limit)
    return node, sx, sy


@_jit
def _descend(node, x, y, nxd, nyd, exd, eyd, rx, ry, dirs, child, limit=_NOWHERE):
    """The leaf under ``node`` that holds the perturbed point (as :func:`_locate`)."""
    while 0 <= child[node] < limit:
        d = dirs[node]
        dx = _DX[d]
        dy = _DY[d]
        wx = x - rx[node]
        wy = y - ry[node]
        # positive side of the altitude R->M holds P, i.e. the first child
        s = _sgn(dx * wy - dy * wx, dx * nyd - dy * nxd, dx * eyd - dy * exd)
        node = child[node] + (0 if s > 0 else 1)
    return node


@_jit
def _right_of(ux, uy, ax, ay, x, y, nxd, nyd, exd, eyd):
    """Whether the perturbed point lies strictly right of the line through ``a`` along ``u``."""
    return _sgn(ux * (y - ay) - uy * (x - ax), ux * nyd - uy * nxd, ux * eyd - uy * exd) < 0


@_jit
def _inside(a, x, y, nxd, nyd, exd, eyd, S, rx, ry, dirs, level):
    """Whether node ``a``'s triangle holds the perturbed point (strictly: it is on no line).

    ``R, P, Q`` run clockwise (the cross product of ``RP`` and ``RQ`` is
    negative), so the inside is right of each edge. The edge directions are
    the node's direction ``(dx, dy)`` combined as in :func:`_grain_vertices`,
    divided by the common length factor, so every product stays small.
    """
    Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(a, S, rx, ry, dirs, level)
    d = dirs[a]
    dx = _DX[d]
    dy = _DY[d]
    return (_right_of(dx - dy, dy + dx, Rx, Ry, x, y, nxd, nyd, exd, eyd)
            and _right_of(dy, -dx, Px, Py, x, y, nxd, nyd, exd, eyd)
            and _right_of(-dx - dy, dx - dy, Qx, Qy, x, y, nxd, nyd, exd, eyd))


@_jit
def _locate_near(g, x, y, nxd, nyd, exd, eyd, nx, ny, S, periodic, diag,
                 rx, ry, dirs, level, child, parent):
    """:func:`_locate` for a point just outside node ``g``, searched from ``g`` upwards.

    The body across a side of ``g`` is usually a near relative: climbing
    from ``g``'s parent to the first ancestor whose triangle holds the point
    and descending from there visits a few nodes, where a search from the
    root square visits one per level. A point in no ancestor (across the
    root triangle's side) falls back to the search from the squares, which
    also handles walls and periods. The answer is the same leaf either way:
    the tests are the same exact signs.
    """
    if 0 <= x <= (nx << S) and 0 <= y <= (ny << S):
        a = parent[g]
        while a >= 0:
            if _inside(a, x, y, nxd, nyd, exd, eyd, S, rx, ry, dirs, level):
                return _descend(a, x, y, nxd, nyd, exd, eyd, rx, ry, dirs, child), 0, 0
            a = parent[a]
    return _locate(x, y, nxd, nyd, exd, eyd, nx, ny, S, periodic, diag, rx, ry, dirs, child)


@_jit
def _hyp_region(g, n0, parent):
    """The node whose subtree holds all that lies just across grain ``g``'s hypotenuse.

    Read from node ids alone, no geometry: a split's first child has an even
    id and its second an odd one (they are appended in pairs after the ``n0``
    roots; the two roots of a square are a pair too). A first child's
    hypotenuse is its parent's leg ``RP``, a second child's its parent's leg
    ``RQ`` (:func:`trisplit.engine.split._apply`); a parent's leg is the cut
    it shares with its sibling (inside the grandparent) when the parent is
    the same kind of child, else half of the grandparent's hypotenuse. So
    the hypotenuse lies inside the grandparent, across from the parent's
    sibling, iff grain and parent have ids of the same parity; else it lies
    on the grandparent's hypotenuse, and the same test goes on from there.
    A root's hypotenuse is its square's diagonal (across: the other root).

    Returns -1 when the hypotenuse lies on a root square's side (the body
    across is in another square, or a wall: :func:`_locate`'s search).
    This replaces a climb of about four triangle tests a point location
    (:func:`_locate_near`) by a parity test per level, mostly of ids already
    read, and it is found once for every body across the side.
    """
    u = g
    while True:
        if u < n0:
            return u ^ 1
        p = parent[u]
        if p < n0:
            return -1
        if ((u ^ p) & 1) == 0:
            return p ^ 1
        u = parent[p]


@_jit
def _grain_vertices(g, S, rx, ry, dirs, level):
    mag = np.int64(1) << (S - 1 - level[g] // 2)
    vx = _DX[dirs[g]] * mag
    vy = _DY[dirs[g]] * mag
    Rx = rx[g]
    Ry = ry[g]
    return Rx, Ry, Rx + vx - vy, Ry + vy + vx, Rx + vx + vy, Ry + vy - vx


@_jit
def _param(ex, ey, x, y):
    return ex * x if ex != 0 else ey * y


@_jit
def _across(g, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, level, child,
            parent):
    """The body just across a side at ``(x, y)``, looking along ``(ex, ey)``.

    Returns ``(body, side, t_far, fx, fy)``: the body (grain or wall), the
    index of the grain's side lying on the line (-1 for a wall), the line
    parameter of that side's far end and the far end itself. For a wall
    ``t_far`` is "nowhere" (the wall runs past any side).
    """
    h, sx, sy = _locate_near(g, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag,
                             rx, ry, dirs, level, child, parent)
    return _far_end(h, sx, sy, x, y, ex, ey, nx, ny, S, rx, ry, dirs, level)


@_jit
def _across_in(region, x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, level,
               child, limit):
    """:func:`_across` across a side whose region is known (:func:`_hyp_region`).

    In the tree as it was before node ``limit`` was made (:func:`_locate`).
    """
    if region >= 0:
        h = _descend(region, x, y, ex, ey, nxd, nyd, rx, ry, dirs, child, limit)
        return _far_end(h, 0, 0, x, y, ex, ey, nx, ny, S, rx, ry, dirs, level)
    h, sx, sy = _locate(x, y, ex, ey, nxd, nyd, nx, ny, S, periodic, diag, rx, ry, dirs, child,
                        limit)
    return _far_end(h, sx, sy, x, y, ex, ey, nx, ny, S, rx, ry, dirs, level)


@_jit
def _far_end(h, sx, sy, x, y, ex, ey, nx, ny, S, rx, ry, dirs, level):
    """:func:`_across`'s answer once body ``h`` (shifted by ``sx, sy`` periods) is found."""
    if h < 0:
        return h, -1, _NOWHERE, x, y
    Rx, Ry, Px, Py, Qx, Qy = _grain_vertices(h, S, rx, ry, dirs, level)
    ox = (sx * nx) << S
    oy = (sy * ny) << S
    Rx += ox
    Px += ox
    Qx += ox
    Ry += oy
    Py += oy
    Qy += oy
    onR = ex * (Ry - y) - ey * (Rx - x) == 0
    onP = ex * (Py - y) - ey * (Px - x) == 0
    onQ = ex * (Qy - y) - ey * (Qx - x) == 0
    if onR and onP:
        side, ax, ay, bx, by = 0, Rx, Ry, Px, Py
    elif onR and onQ:
        side, ax, ay, bx, by = 1, Rx, Ry, Qx, Qy
    else:
        side, ax, ay, bx, by = 2, Px, Py, Qx, Qy
    ta = _param(ex, ey, ax, ay)
    tb = _param(ex, ey, bx, by)
    if ta > tb:
        return h, side, ta, ax, ay
    return h, side, tb, bx, by


@_jit
def _sign(v):
    if v > 0:
        return 1
    return -1 if v < 0 else 0


@_jit
def _side(side, Rx, Ry, Px, Py, Qx, Qy):
    """Side ``side`` of a grain (0 = RP, 1 = RQ, 2 = PQ), set up for a walk along it.

    Returns ``(ax, ay, ex, ey, nxd, nyd, tB)``: its start, its direction, its
    outward normal (away from the third vertex) and the line parameter of its end.
    """
    if side == 0:
        ax, ay, bx, by, ox, oy = Rx, Ry, Px, Py, Qx, Qy
    elif side == 1:
        ax, ay, bx, by, ox, oy = Rx, Ry, Qx, Qy, Px, Py
    else:
        ax, ay, bx, by, ox, oy = Px, Py, Qx, Qy, Rx, Ry
    ex = _sign(bx - ax)
    ey = _sign(by - ay)
    nxd = -ey
    nyd = ex
    if nxd * (ox - ax) + nyd * (oy - ay) > 0:
        nxd = ey
        nyd = -ex
    return ax, ay, ex, ey, nxd, nyd, _param(ex, ey, bx, by)
