"""The 3D engine: Kuhn tetrahedra split by newest-vertex bisection (``[specimen] dim = 3``).

Modules: :mod:`~trisplit.engine3d.lattice3` (exact dyadic integer vertices,
the bisection, sizes and face areas), :mod:`~trisplit.engine3d.specimen3`
(``nx x ny x nz`` cubes, six Kuhn tetrahedra each), :mod:`~trisplit.engine3d.contacts3`
(face contacts, the exact face test, numba), :mod:`~trisplit.engine3d.split3`
(the split kernel: a split and the contact lists it changes),
:mod:`~trisplit.engine3d.classes3` (the per-class sampler's class moves of a
split), :mod:`~trisplit.engine3d.grains3` (the state's columns),
:mod:`~trisplit.engine3d.rules3` (the 3D docs of the rules, and ``sammis``'
equal-level face neighbours), :mod:`~trisplit.engine3d.rebuild3` (a state
rebuilt from a checkpoint's tree and contact lists) and
:mod:`~trisplit.engine3d.replay3` (a state rebuilt from its split history). The
loop of section 3 is the one of :func:`trisplit.engine.loading.run_increment`.
What the model layers above ask of 3D (sizes, D, U, surface, the 3D work
equation) is :data:`trisplit.engine.geometry.TETRAHEDRA`.
"""

__all__: list[str] = []
