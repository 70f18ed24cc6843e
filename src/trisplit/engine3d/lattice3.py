r"""Exact tetrahedra on a dyadic integer lattice: Kuhn cubes and Maubach bisection.

Coordinates
-----------
A cube of the specimen has side ``d0 = 2**S`` lattice units; every vertex
is an integer. ``S`` is chosen (:func:`scale_exponent3`) so that every
coordinate stays below ``2**29``: cross products of two edges then stay
below ``2**60`` and every test of :mod:`trisplit.engine3d.contacts3` is exact
in int64.

The split (newest-vertex bisection, Maubach 1995)
-------------------------------------------------
A tetrahedron is an ordered vertex list ``(x0, x1, x2, x3)`` with a tag
``t``; the refinement edge is ``x0 - x_t`` and its midpoint ``z`` is the new
vertex. The children are

* ``(x0, ..., x_{t-1}, z, x_{t+1}, ..., x3)`` and
* ``(x1, ..., x_t, z, x_{t+1}, ..., x3)``,

both with tag ``t - 1`` (``3`` after ``1``). The Kuhn tetrahedra of a cube
(``x0`` a corner, ``x1 = x0 + e_p0``, ``x2 = x1 + e_p1``, ``x3`` the opposite
corner) start with ``t = 3``, so the first cut bisects the main diagonal;
the tag is then ``t = 3 - (k mod 3)`` at level ``k`` and is never stored.
The refinement edge is always a longest edge, the volume halves, every
tetrahedron at level ``k`` is similar to one of three shapes (one per
``k mod 3``; squared edges proportional to ``(1,1,1,2,2,3)``,
``(3,3,3,4,4,8)``, ``(1,2,2,3,3,4)``), and three bisections give Kuhn
tetrahedra of half the parent's side. Every face lies in a plane whose
normal is one of nine directions, ``e_i`` or ``e_i +- e_j``.

Size convention
---------------
A grain at level ``k`` has volume ``d0**3 / (6 * 2**k)`` and *size*
``d = d0 * 2**(-k/3)``: the size of a tetrahedron of that volume in the
proportion of the level-0 grain, so that ``(d/d0)**3 = 2**-k`` in eq. (13)
with ``w = 3`` exactly as ``(d/d0)**2 = 2**-k`` in the 2D engine.

A split at level ``k`` halves edges of the Kuhn cube of side
``2**(S - k // 3)``, so the deepest level the lattice holds is ``3 S``
(:func:`max_level3`); the loop raises a :class:`~trisplit.errors.DepthLimitError`
before going past it.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["scale_exponent3", "max_level3", "kuhn_cube", "bisect", "tag_of", "sizes3",
           "new_face_area", "volume6", "COORD_BITS", "EDGE_CLASSES"]

#: Coordinates stay below ``2**COORD_BITS`` (module docstring).
COORD_BITS = 29

#: Squared edge lengths (sorted) of a level-``k`` tetrahedron in units of
#: ``(2**(S - k//3))**2 / 4``, by ``k mod 3`` (see :func:`bisect`).
EDGE_CLASSES = {0: (4, 4, 4, 8, 8, 12), 1: (3, 3, 3, 4, 4, 8), 2: (1, 2, 2, 3, 3, 4)}

# area of the new face made by a split at level k, in (d0 * 2**-(k//3))**2
_NEW_FACE = (np.sqrt(2.0) / 4.0, np.sqrt(2.0) / 8.0, 1.0 / 8.0)


def scale_exponent3(nx: int, ny: int, nz: int) -> int:
    """``S`` with ``max(nx, ny, nz) * 2**S <= 2**29`` (module docstring).

    Examples
    --------
    >>> scale_exponent3(1, 1, 1), scale_exponent3(10, 4, 4), scale_exponent3(100, 1, 1)
    (29, 25, 22)
    """
    return COORD_BITS - (max(nx, ny, nz) - 1).bit_length()


def max_level3(S: int) -> int:
    """Deepest level the lattice of scale ``S`` holds: ``3 S``."""
    return 3 * S


def tag_of(level):
    """Maubach tag ``3 - (k mod 3)`` of a level-``k`` tetrahedron."""
    return 3 - np.asarray(level) % 3


def kuhn_cube(corner, side: int) -> np.ndarray:
    """The six Kuhn tetrahedra of the cube at ``corner`` with ``side``: ``(6, 4, 3)`` int64.

    Ordered by the permutation ``(p0, p1, p2)`` of the axes in
    :func:`itertools.permutations` order; all share the main diagonal
    ``corner -> corner + side * (1, 1, 1)``.

    Examples
    --------
    >>> t = kuhn_cube((0, 0, 0), 2)
    >>> t.shape, t[0].tolist()
    ((6, 4, 3), [[0, 0, 0], [2, 0, 0], [2, 2, 0], [2, 2, 2]])
    """
    out = np.empty((6, 4, 3), np.int64)
    c = np.asarray(corner, np.int64)
    for n, perm in enumerate(itertools.permutations(range(3))):
        v = c.copy()
        out[n, 0] = v
        for i, ax in enumerate(perm):
            v = v.copy()
            v[ax] += side
            out[n, i + 1] = v
    return out


def bisect(verts: np.ndarray, level) -> tuple[np.ndarray, np.ndarray]:
    """Children of tetrahedra ``verts`` (``(n, 4, 3)``) at ``level`` (module docstring).

    The vectorised reference of the compiled split in
    :mod:`trisplit.engine3d.contacts3`.

    Examples
    --------
    >>> a, b = bisect(kuhn_cube((0, 0, 0), 2)[:1], 0)
    >>> a[0].tolist(), b[0].tolist()
    ([[0, 0, 0], [2, 0, 0], [2, 2, 0], [1, 1, 1]], [[2, 0, 0], [2, 2, 0], [2, 2, 2], [1, 1, 1]])
    """
    verts = np.asarray(verts, np.int64)
    t = np.broadcast_to(tag_of(level), verts.shape[:1])
    a = verts.copy()
    b = verts.copy()
    for i in range(verts.shape[0]):
        k = int(t[i])
        v = verts[i]
        z = (v[0] + v[k]) // 2
        a[i] = np.concatenate([v[:k], z[None], v[k + 1:]])
        b[i] = np.concatenate([v[1:k + 1], z[None], v[k + 1:]])
    return a, b


def volume6(verts: np.ndarray) -> list[int]:
    """Six times the signed volume of each tetrahedron, as exact Python integers."""
    out = []
    for v in np.asarray(verts, np.int64).tolist():
        p0 = v[0]
        a, b, c = ([v[i][j] - p0[j] for j in range(3)] for i in (1, 2, 3))
        out.append(a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                   + a[2] * (b[0] * c[1] - b[1] * c[0]))
    return out


def sizes3(n_levels: int, d0: float = 1.0) -> np.ndarray:
    """Level sizes ``d_k = d0 2**(-k/3)`` (module docstring).

    Examples
    --------
    >>> sizes3(4).round(4).tolist()
    [1.0, 0.7937, 0.63, 0.5]
    """
    return d0 * np.exp2(-np.arange(n_levels) / 3.0)


def new_face_area(levels, d0: float = 1.0) -> np.ndarray:
    """Area of the face a split at ``levels`` makes (one side), in ``d0**2`` units.

    ``sqrt(2)/4, sqrt(2)/8, 1/8`` times the squared Kuhn side
    ``(d0 2**-(k//3))**2`` for ``k mod 3 = 0, 1, 2``; checked against the
    exact geometry in the tests.
    """
    k = np.asarray(levels)
    return np.take(_NEW_FACE, k % 3) * (d0 * np.exp2(-(k // 3))) ** 2
