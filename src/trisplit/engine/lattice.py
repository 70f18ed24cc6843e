"""Exact integer geometry of right-isosceles grains on a dyadic lattice.

A grain is stored as its right-angle vertex ``R`` (two int64 lattice
coordinates), a direction index ``dir`` (0..7, the compass direction of
``R -> M`` where ``M`` is the midpoint of the hypotenuse) and its level ``k``.
One lattice unit is ``d0 / 2**S``; the scale exponent ``S`` is chosen per
specimen by :func:`scale_exponent`.

With ``v = R -> M`` the other vertices are (paper Fig. 4)::

    P = R + v + rot90(v)      Q = R + v - rot90(v)      M = R + v

A split along the altitude ``RM`` gives ``(M; R, P)`` and ``(M; Q, R)`` whose
``v`` are ``(rot90(v) - v) / 2`` and ``(-rot90(v) - v) / 2``: the direction
index turns by +3 and +5 (135 degrees) and the level grows by one. ``|v|``
per axis is ``2**(S - 1 - k // 2)``, so a level ``k`` grain can split exactly
while ``k + 1 <= 2 S - 1``: that is the depth limit of the representation
(:func:`max_level`), and asking for more raises
:class:`~trisplit.errors.DepthLimitError` rather than rounding.

Every function here is array-first: ``rx, ry, dirs, levels`` are equal-length
1-D arrays and vertices come back as ``(n, 3, 2)`` int64 arrays ordered
``R, P, Q``.
"""

from __future__ import annotations

import math

import numpy as np

from trisplit.errors import DepthLimitError

__all__ = [
    "DIR_X",
    "DIR_Y",
    "COORD_BITS",
    "scale_exponent",
    "max_level",
    "half_step",
    "vertices",
    "leg_length",
    "to_float",
    "float_exact_level",
    "area_lattice2",
]

# Unit steps of the eight compass directions, counter-clockwise from east.
DIR_X = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
DIR_Y = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)

# Lattice coordinates stay below 2**COORD_BITS so that every difference and
# every unit-direction cross product used by the contact kernels fits in int64.
COORD_BITS = 60


def scale_exponent(nx: int, ny: int) -> int:
    """Largest ``S`` that keeps every coordinate of the specimen below ``2**COORD_BITS``.

    A ``nx`` x ``ny`` specimen has squares of side ``2**S`` lattice units.

    Examples
    --------
    >>> scale_exponent(5, 5)
    57
    """
    span = max(int(nx), int(ny), 1)
    return COORD_BITS - math.ceil(math.log2(span)) if span > 1 else COORD_BITS


def max_level(S: int) -> int:
    """Deepest level representable exactly with scale exponent ``S``.

    A grain at this level has ``|v| = 1`` lattice unit per axis along an axis
    direction and cannot be split without leaving the lattice.
    """
    return 2 * S - 1


def half_step(levels: np.ndarray, S: int) -> np.ndarray:
    """Per-axis magnitude of ``v = R -> M`` in lattice units for ``levels``."""
    levels = np.asarray(levels, dtype=np.int64)
    if levels.size and int(levels.max()) > max_level(S):
        raise DepthLimitError(
            f"level {int(levels.max())} exceeds the exact lattice limit {max_level(S)} "
            f"(scale exponent S={S}); set a comminution limit ([loading] max_level)"
        )
    return np.left_shift(np.int64(1), S - 1 - levels // 2)


def vertices(rx, ry, dirs, levels, S: int) -> np.ndarray:
    """Integer vertices ``R, P, Q`` of each grain, shape ``(n, 3, 2)``.

    Examples
    --------
    >>> v = vertices([8], [0], [3], [0], S=3)   # lower-right half of a square
    >>> v.tolist()
    [[[8, 0], [0, 0], [8, 8]]]
    """
    rx = np.asarray(rx, dtype=np.int64)
    ry = np.asarray(ry, dtype=np.int64)
    dirs = np.asarray(dirs, dtype=np.int64)
    mag = half_step(levels, S)
    vx, vy = DIR_X[dirs] * mag, DIR_Y[dirs] * mag
    out = np.empty((rx.size, 3, 2), dtype=np.int64)
    out[:, 0, 0], out[:, 0, 1] = rx, ry
    out[:, 1, 0], out[:, 1, 1] = rx + vx - vy, ry + vy + vx
    out[:, 2, 0], out[:, 2, 1] = rx + vx + vy, ry + vy - vx
    return out


def leg_length(levels, d0: float = 1.0) -> np.ndarray:
    """Grain size ``d = d0 * 2**(-k/2)`` (the leg)."""
    return d0 * np.exp2(-0.5 * np.asarray(levels, dtype=np.float64))


def area_lattice2(levels, S: int) -> np.ndarray:
    """Twice the area in squared lattice units, exact as Python ints.

    A level-``k`` grain has area ``2**(2S - k) / 2``; twice that is an exact
    power of two, returned as an object array so sums never overflow.
    """
    return np.array([1 << (2 * S - int(k)) for k in np.asarray(levels).ravel()], dtype=object)


def float_exact_level(nx: int, ny: int) -> int:
    """Deepest level whose vertices :func:`to_float` converts exactly.

    Level-``k`` vertices are multiples of ``2**(S - ceil(k/2))`` lattice
    units and at most ``max(nx, ny) * 2**S``, so they have at most
    ``ceil(log2 max(nx, ny)) + ceil(k/2)`` significant bits; float64 holds 53.

    Examples
    --------
    >>> float_exact_level(5, 5), float_exact_level(1, 1), float_exact_level(1, 200)
    (100, 106, 90)
    """
    span = max(int(nx), int(ny), 1)
    return 2 * (53 - math.ceil(math.log2(span)))


def to_float(lattice: np.ndarray, S: int, d0: float = 1.0) -> np.ndarray:
    """Lattice coordinates to float64 lengths (``d0`` units).

    Exact while a coordinate has at most 53 significant bits: down to level
    :func:`float_exact_level` (100 for 5 x 5 squares, 106 for 1 x 1). Deeper
    vertices are rounded to the nearest float64 (absolute error up to
    ``max(nx, ny) * 2**-53 * d0``, the size of such grains), so float
    exports (meshes, images, shapely checks) of those grains are no longer
    exact right-isosceles triangles and may even be degenerate; the lattice
    state itself, ``grains.npz`` and the snapshots stay exact integers.
    Use :func:`trisplit.io.validate.geometry.check_state_exact` to check such states.
    """
    return np.ldexp(np.asarray(lattice, dtype=np.float64), -S) * d0
