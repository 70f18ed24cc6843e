"""What differs between dimensions, in one object per dimension.

A run's grains are right-isosceles triangles (``dim = 2``, the paper) or Kuhn
tetrahedra (``dim = 3``, :mod:`trisplit.engine3d`). Everything above the
engine asks the run's :class:`Geometry` (:func:`geometry_of`) and never tests
the dimension itself: which specimen, state, rule, recorder and loop to build;
the level sizes ``d_k = d0 2**(-k/w)`` with ``w = dim`` (eq. 13's exponent of
``d/d0``); the new surface a split makes (Fig. 4); the solid measure of eq. (20);
the fit of eq. (25) on those sizes; the cell type a mesh writer declares; the
extra keys of ``summary.json`` and of the state files.

The engine's numba modules are imported inside the methods that build a run,
so this module (and the scene checks that use it) loads none of them.

Examples
--------
>>> g = geometry_of(3)
>>> g.name, g.w, g.cell_type, g.min_coordination
('tetrahedra', 3, 'tetra', 4)
>>> geometry_of(2).sizes(3).round(4).tolist()
[1.0, 0.7071, 0.5]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trisplit.errors import SceneError

__all__ = ["Geometry", "TRIANGLES", "TETRAHEDRA", "geometry_of", "GEOMETRIES"]


@dataclass(frozen=True)
class Geometry:
    """The grains of one dimension: their cell, sizes, surface, solid and engine parts.

    Attributes
    ----------
    dim : int
        2 or 3.
    name : str
        ``"triangles"`` or ``"tetrahedra"``.
    cell_type : str
        The meshio / VTK cell name (``"triangle"``, ``"tetra"``).
    vtk_cell : int
        The VTK cell type id (5, 10).
    n_vertices : int
        Vertices per grain (3, 4).
    min_coordination : int
        The least ``C`` (faces per grain): eq. (13) divides by ``(C - min + 1)**a``.
    samplers : tuple of str
        The ``[loading] sampler`` values this dimension runs.
    """

    dim: int
    name: str
    cell_type: str
    vtk_cell: int
    n_vertices: int
    min_coordination: int
    samplers: tuple[str, ...]

    @property
    def w(self) -> int:
        """The exponent of ``d/d0`` in eq. (13): ``(d/d0)**w = 2**-k`` (eq. 5)."""
        return self.dim

    # -- the specimen's measures --------------------------------------------
    def sizes(self, n_levels: int, d0: float = 1.0) -> np.ndarray:
        """Level sizes ``d_k = d0 2**(-k/w)`` for ``k < n_levels``."""
        raise NotImplementedError

    def size_of(self, levels, d0: float = 1.0) -> np.ndarray:
        """The size ``d0 2**(-k/w)`` of grains at ``levels``."""
        raise NotImplementedError

    def n_cells(self, specimen_keys) -> int:
        """Squares or cubes of the initial array (``Vs = n_cells d0**w``, eq. 20)."""
        raise NotImplementedError

    def new_surface(self, level_splits) -> np.ndarray:
        """New surface per increment from the splits per level (in ``d0**(w-1)``)."""
        raise NotImplementedError

    def voids_ratio(self, surface, sigma, specimen_keys, material) -> np.ndarray:
        """``e`` after each increment by eq. (20) with this dimension's solid."""
        raise NotImplementedError

    def fractal_dimension(self, counts, skip_empty: bool = False):
        """Eq. (25) fitted on this dimension's sizes (:class:`~trisplit.analysis.fractal.FractalFit`)."""
        from trisplit.analysis.fractal import FractalFit, fractal_dimension

        fit = fractal_dimension(counts, skip_empty=skip_empty)
        # log d = -k ln2 / w: the slope on levels scales by w / 2, the intercept stays
        return fit if self.w == 2 else FractalFit(self.w / 2 * fit.D, fit.A, fit.levels, fit.r2)

    def fractal_fits(self, level_counts, skip_empty: bool = False) -> list:
        """:meth:`fractal_dimension` per row."""
        return [self.fractal_dimension(c, skip_empty) for c in level_counts]

    def uniformity(self, level_counts) -> np.ndarray:
        """``U = d60 / d10`` by mass (area or volume) with this dimension's sizes."""
        from trisplit.analysis.grading import uniformity

        u = uniformity(level_counts)
        return u if self.w == 2 else np.power(u, 2.0 / self.w)

    def percent_finer(self, counts) -> np.ndarray:
        """% of the solid in grains of size ``<= d_k`` (level ``k`` weighs ``2**-k`` in any dimension)."""
        from trisplit.analysis.grading import percent_finer_by_mass

        return percent_finer_by_mass(counts)

    def spacing_slope(self, sigma, level_counts) -> float:
        """``d ln d50 / d ln sigma`` (eq. 33: ``-m/w``)."""
        from trisplit.analysis.compression import spacing_slope

        slope = spacing_slope(sigma, level_counts)
        return slope if self.w == 2 else float(slope) * 2.0 / self.w

    def theory(self, D: float, m: float) -> dict:
        """Extra ``summary.json`` keys from theory at the measured ``D`` (none in 2D)."""
        return {}

    summary_head: tuple = ()
    """Keys ``summary.json`` starts with (``("dim", 3)`` in 3D; 2D files as before ``dim``)."""

    file_keys: tuple = ()
    """Arrays the state and snapshot files carry besides the grains (``dim`` in 3D)."""

    tree_state: bool = True
    """Whether ``grains.npz`` holds the whole split tree (2D) or the live grains' columns (3D)."""

    grain_columns: tuple = ("node", "rx", "ry", "dirs", "level", "coordination", "parent", "birth")
    """The columns of a snapshot file (and of the final grains): the state's ``grain_columns()``."""

    # -- the engine parts ---------------------------------------------------
    def specimen(self, specimen_keys):
        """The initial array of a scene's ``[specimen]``."""
        raise NotImplementedError

    def state(self, specimen, loading, budget):
        """A fresh grain state of ``specimen``, with room for the scene's ``max_grains``."""
        raise NotImplementedError

    def rule(self, scene):
        """The scene's ``[breakage] rule`` for these grains (built with ``w = dim``)."""
        from trisplit.engine.rules import make_rule

        return make_rule(scene)

    def run_increment(self, *args):
        """One stress increment of section 3's loop (``(row, reason)``): the one loop of both dimensions.

        :func:`trisplit.engine.loading.run_increment`; the state splits its own
        grains (``state.split``).
        """
        from trisplit.engine.loading import run_increment

        return run_increment(*args)

    def check(self, scene) -> None:
        """Refuse, naming the key, what this dimension cannot run."""
        raise NotImplementedError

    def max_level(self, specimen_keys) -> int:
        """The deepest level the exact lattice of the scene's specimen holds."""
        raise NotImplementedError


@dataclass(frozen=True)
class _Triangles(Geometry):
    def sizes(self, n_levels, d0=1.0):
        from trisplit.analysis.grading import sizes

        return sizes(n_levels, d0)

    def size_of(self, levels, d0=1.0):
        from trisplit.engine.lattice import leg_length

        return leg_length(levels, d0)

    def n_cells(self, sp):
        return sp.nx * sp.ny

    def new_surface(self, level_splits):
        from trisplit.analysis.compression import new_surface

        return new_surface(level_splits)

    def voids_ratio(self, surface, sigma, sp, material):
        from trisplit.analysis.compression import voids_ratio

        return voids_ratio(surface, sigma, self.n_cells(sp), material)

    def specimen(self, sp):
        from trisplit.engine.specimen import Specimen

        return Specimen(sp.nx, sp.ny, sp.pattern, sp.boundary)

    def state(self, specimen, lo, budget):
        from trisplit.engine.grains import Grains

        # the per-grain sampler stops after the increment that crosses max_grains (up to
        # about 20 % past it); room reserved up front costs no memory until used, while
        # growing at the end would hold two copies of the node records at once
        cap = None if lo.max_grains is None else \
            lo.max_grains if lo.sampler == "per-class" else int(lo.max_grains * 1.25)
        return Grains(specimen, capacity=cap, budget=budget)

    def check(self, scene):
        from trisplit.engine.rules import RULE_DIMS
        from trisplit.engine.specimen import check_periodic

        sp = scene.specimen
        check_periodic(sp.nx, sp.ny, sp.boundary)
        rule = scene.breakage.rule
        if 2 not in RULE_DIMS.get(rule, (2,)):
            raise SceneError(f"breakage.rule: rule {rule!r} was registered for dims "
                             f"{RULE_DIMS[rule]}, got dim = 2")

    def max_level(self, sp):
        from trisplit.engine.lattice import max_level, scale_exponent

        return max_level(scale_exponent(sp.nx, sp.ny))


@dataclass(frozen=True)
class _Tetrahedra(Geometry):
    r"""Kuhn tetrahedra: sizes ``d0 2**(-k/3)``, volume ``d0**3 / (6 2**k)`` at level ``k``.

    The fit of eq. (25), U and the eq. (33) slope follow from the 2D ones on
    level indices exactly: ``D_3 = 1.5 D_2`` (``log d = -k ln2 / 3`` in place
    of ``-k ln2 / 2``; the intercept is the same), ``U_3 = U_2**(2/3)`` and the
    slope scales by ``2/3``; % finer by volume is the 2D % finer by mass
    (both weigh level ``k`` by ``2**-k``).

    The work equation in 3D
    -----------------------
    Eq. (20), ``de = -Gamma dS / ((1 - mu) sigma Vs)``, holds in 3D with ``dS``
    the new surface *area* and ``Vs = nx ny nz d0**3`` the solid volume. Eq. (24)
    becomes ``de ∝ -Gamma / ((1 - mu) sigma Vs) sum_k B_k 2 A_k``, where ``B_k``
    splits happen at level ``k`` and each makes one triangular face of area
    ``A_k`` (:func:`~trisplit.engine3d.lattice3.new_face_area`) exposed on both
    halves, so ``2 A_k`` of new surface, as Fig. 4 counts both sides of the 2D cut
    (``d sqrt 2 = 2 x`` the altitude ``d / sqrt 2``).

    With ``N(L > d) = A d**-D`` (eq. 25), ``dN = A D d**(-D-1) dd`` and a surface
    ``beta_3 d**2`` per grain, the surface of the grains coarser than the finest
    size ``d_s`` is (eq. 39 in 3D)

        S = beta_3 A D d_s**(2-D) / (D - 2),

    and eq. (31) with ``w = 3`` gives ``d_s**3 sigma**m = f d0**3 sigma0**m``, so
    ``d ln d_s / d ln sigma = -m/3`` (eq. 33 in 3D: ``d_s**3 sigma**m`` constant).
    Then ``dS/dsigma = beta_3 A D (m/3) d_s**(2-D) / sigma`` and, with
    ``Vs = kappa A D d0**(3-D) / (3 - D)`` (eq. 36 in 3D, ``kappa d**3`` the volume
    of a grain), eq. (20) gives eq. (43) in 3D form:

        de = -Lambda_3 sigma**q dsigma/sigma,    q = m (D - 2) / 3 - 1,

        Lambda_3 = (beta_3/kappa) f**((2-D)/3) Gamma (3 - D) m / (3 (1 - mu) d0 sigma0**(m(D-2)/3)).

    ``q = 0`` (a straight e-ln sigma line) when ``D = 3/m + 2``: eq. (46).
    """

    summary_head: tuple = (("dim", 3),)
    file_keys: tuple = (("dim", np.int64(3)),)
    tree_state: bool = False
    grain_columns: tuple = ("node", "vertices", "level", "coordination", "parent", "birth")

    def sizes(self, n_levels, d0=1.0):
        from trisplit.engine3d.lattice3 import sizes3

        return sizes3(n_levels, d0)

    def size_of(self, levels, d0=1.0):
        levels = np.asarray(levels)
        return self.sizes(int(levels.max()) + 1 if levels.size else 1, d0)[levels]

    def n_cells(self, sp):
        return sp.nx * sp.ny * sp.nz

    def new_surface(self, level_splits):
        # B_k splits at level k each expose one triangular face of area A_k on both halves
        from trisplit.engine3d.lattice3 import new_face_area

        ls = np.asarray(level_splits, dtype=np.float64)
        return ls @ (2.0 * new_face_area(np.arange(ls.shape[-1])))

    def voids_ratio(self, surface, sigma, sp, material):
        # eq. (20) with dS an area and Vs = nx ny nz d0**3 a volume, SI units
        d0 = material.d0 * 1e-3
        sigma_pa = np.asarray(sigma, dtype=np.float64) * material.sigma0 * 1e6
        dS = np.asarray(surface, dtype=np.float64) * d0 * d0
        de = -material.gamma * dS / ((1.0 - material.mu) * sigma_pa * self.n_cells(sp) * d0 ** 3)
        return material.e0 + np.cumsum(de)

    def theory(self, D, m):
        from trisplit.analysis.theory import compression_exponent, linear_D_3d

        return {"theory_D_linear": float(linear_D_3d(m)),
                "theory_q": float(compression_exponent(D, m, w=3))}

    def specimen(self, sp):
        from trisplit.engine3d.specimen3 import Specimen3

        return Specimen3(sp.nx, sp.ny, sp.nz, sp.boundary)

    def state(self, specimen, lo, budget):
        from trisplit.engine3d.grains3 import Grains3

        return Grains3(specimen, capacity=lo.max_grains, budget=budget)

    def check(self, scene):
        from trisplit.engine3d.scene3 import check_scene3

        check_scene3(scene)

    def max_level(self, sp):
        from trisplit.engine3d.lattice3 import max_level3, scale_exponent3

        return max_level3(scale_exponent3(sp.nx, sp.ny, sp.nz))


TRIANGLES = _Triangles(2, "triangles", "triangle", 5, 3, 3, ("per-grain", "per-class"))
TETRAHEDRA = _Tetrahedra(3, "tetrahedra", "tetra", 10, 4, 4, ("per-grain",))
GEOMETRIES = {2: TRIANGLES, 3: TETRAHEDRA}


def geometry_of(dim) -> Geometry:
    """The :class:`Geometry` of ``[specimen] dim`` (2 or 3); a scene or its keys also do."""
    dim = getattr(getattr(dim, "specimen", dim), "dim", dim)
    try:
        return GEOMETRIES[int(dim)]
    except (KeyError, TypeError, ValueError):
        raise SceneError(f"specimen.dim: expected one of {sorted(GEOMETRIES)}, got {dim!r}") from None
