"""The 3D engine: Kuhn tetrahedra split by newest-vertex bisection (``[specimen] dim = 3``).

Modules: :mod:`~trisplit.engine3d.lattice3` (exact dyadic integer vertices,
the bisection, sizes and face areas), :mod:`~trisplit.engine3d.specimen3`
(``nx x ny x nz`` cubes, six Kuhn tetrahedra each), :mod:`~trisplit.engine3d.contacts3`
(face contacts kept locally at each split, numba), :mod:`~trisplit.engine3d.grains3`
(the state's columns), :mod:`~trisplit.engine3d.rules3` (eq. 13 with ``w = 3``),
:mod:`~trisplit.engine3d.loading3` (the loop of section 3) and
:mod:`trisplit.analysis.measures3` (D, U, surface and the 3D work equation).
"""

__all__: list[str] = []
