r"""The initial array of paper Fig. 1: ``nx`` x ``ny`` squares cut by a diagonal.

Square ``(i, j)`` (column ``i``, row ``j``) spans ``[i, i+1] x [j, j+1]`` in
units of ``d0``, i.e. ``2**S`` lattice units per side. Its two triangles are
grains ``2*(j*nx + i)`` (below the diagonal) and ``2*(j*nx + i) + 1``
(above it). The diagonal of each square is ``+1`` (``/``, lower-left to
upper-right) or ``-1`` (``\``) according to the pattern:

* ``"alike"``: every diagonal ``/`` (the default);
* ``"alternating"``: ``/`` and ``\`` in a checkerboard.

The boundary is either ``"walls"`` (left, right, bottom and top are four
contact bodies) or ``"periodic"`` (no walls; the specimen tiles the plane).
Periodic specimens need ``nx, ny >= 3``: below that one grain could touch
the same neighbour across two of its sides, and "distinct bodies touched"
would no longer be the sum over sides that the contact kernels keep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trisplit.engine.constants import BOUNDARIES, PATTERNS
from trisplit.engine.lattice import max_level, scale_exponent
from trisplit.errors import SceneError

__all__ = ["Specimen", "PATTERNS", "BOUNDARIES", "WALLS", "check_periodic"]

# Wall bodies are negative ids in contact lists.
WALLS = {-1: "left", -2: "right", -3: "bottom", -4: "top"}


def check_periodic(nx: int, ny: int, boundary: str) -> None:
    """Refuse a periodic specimen smaller than 3 x 3 (module docstring).

    The one place of this check: :class:`Specimen` and the scene
    (:func:`trisplit.model.scene.check_scene`) both call it.

    Examples
    --------
    >>> check_periodic(2, 3, "walls")
    >>> check_periodic(2, 3, "periodic")
    Traceback (most recent call last):
    ...
    trisplit.errors.SceneError: specimen.boundary: periodic needs nx >= 3 and ny >= 3, got 2 x 3
    """
    if boundary == "periodic" and (nx < 3 or ny < 3):
        raise SceneError(f"specimen.boundary: periodic needs nx >= 3 and ny >= 3, got {nx} x {ny}")


@dataclass(frozen=True)
class Specimen:
    """Geometry of the initial array; all coordinates are lattice integers.

    Examples
    --------
    >>> s = Specimen(5, 5)
    >>> s.n_grains, s.S, s.max_level
    (50, 57, 113)
    """

    nx: int = 5
    ny: int = 5
    pattern: str = "alike"
    boundary: str = "walls"
    dim = 2  # not a field: the geometry (trisplit.engine.geometry.geometry_of)

    def __post_init__(self):
        for key in ("nx", "ny"):
            value = getattr(self, key)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise SceneError(f"specimen.{key}: expected an integer >= 1, got {value!r}")
        if self.pattern not in PATTERNS:
            raise SceneError(f"specimen.pattern: expected one of {list(PATTERNS)}, got {self.pattern!r}")
        if self.boundary not in BOUNDARIES:
            raise SceneError(
                f"specimen.boundary: expected one of {list(BOUNDARIES)}, got {self.boundary!r}"
            )
        check_periodic(self.nx, self.ny, self.boundary)

    @property
    def periodic(self) -> bool:
        """Whether the specimen tiles the plane (no walls)."""
        return self.boundary == "periodic"

    @property
    def n_grains(self) -> int:
        """Initial grains: two triangles per square."""
        return 2 * self.nx * self.ny

    @property
    def S(self) -> int:
        """Scale exponent: one square side is ``2**S`` lattice units."""
        return scale_exponent(self.nx, self.ny)

    @property
    def max_level(self) -> int:
        """Deepest level the exact lattice holds (:func:`trisplit.engine.lattice.max_level`)."""
        return max_level(self.S)

    def diagonals(self) -> np.ndarray:
        """Diagonal sign per square, ``(ny * nx,)`` int8, row-major."""
        j, i = np.divmod(np.arange(self.nx * self.ny), self.nx)
        if self.pattern == "alike":
            return np.ones(self.nx * self.ny, dtype=np.int8)
        return np.where((i + j) % 2 == 0, 1, -1).astype(np.int8)

    def roots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Right-angle vertices and directions of the initial grains.

        Returns ``rx, ry`` (int64) and ``dirs`` (int8), one entry per grain in
        the numbering of the module docstring.
        """
        L = np.int64(1) << self.S
        j, i = np.divmod(np.arange(self.nx * self.ny, dtype=np.int64), self.nx)
        up = self.diagonals() > 0
        rx = np.empty(self.n_grains, dtype=np.int64)
        ry = np.empty(self.n_grains, dtype=np.int64)
        dirs = np.empty(self.n_grains, dtype=np.int8)
        # '/' : below = right angle at (1, 0) facing NW (dir 3); above at (0, 1) facing SE (7)
        # '\' : below = right angle at (0, 0) facing NE (dir 1); above at (1, 1) facing SW (5)
        rx[0::2] = (i + np.where(up, 1, 0)) * L
        ry[0::2] = j * L
        dirs[0::2] = np.where(up, 3, 1)
        rx[1::2] = (i + np.where(up, 0, 1)) * L
        ry[1::2] = (j + 1) * L
        dirs[1::2] = np.where(up, 7, 5)
        return rx, ry, dirs

    def area_lattice2(self) -> int:
        """Twice the specimen area in squared lattice units (exact int)."""
        return 2 * self.nx * self.ny * (1 << (2 * self.S))
