r"""Measures of a 3D run: sizes, D, U, new surface and the work equation in 3D.

Sizes are ``d_k = d0 2**(-k/3)`` (:mod:`trisplit.engine3d.lattice3`) and the
volume of a level-``k`` grain is ``d0**3 / (6 2**k)``. Because the 2D
functions of :mod:`trisplit.analysis.grading` and
:mod:`trisplit.analysis.fractal` work on level indices, with ``log2 d = -k/2``
and masses ``2**-k``, the 3D values follow from them exactly:

* ``N(L >= d_k)`` and the percentages by number are the same counts;
* % finer by volume is the 2D % finer by mass (both weigh level ``k`` by ``2**-k``);
* ``D_3 = 1.5 D_2`` (the slope of ``log N`` on ``log d`` with ``log d = -k ln2 / 3``
  in place of ``-k ln2 / 2``; the intercept ``A`` is the same);
* ``U_3 = U_2**(2/3)`` and ``d ln d50 / d ln sigma`` scales by ``2/3`` likewise.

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

from __future__ import annotations

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis.fractal import FractalFit
from trisplit.engine3d.lattice3 import new_face_area, sizes3

__all__ = ["sizes3", "fractal_dimension3", "fractal_fits3", "uniformity3",
           "percent_finer_by_volume", "new_surface3", "voids_ratio3", "spacing_slope3",
           "compression_exponent3_theory", "linear_D3"]


def _scale(fit: FractalFit) -> FractalFit:
    return FractalFit(1.5 * fit.D, fit.A, fit.levels, fit.r2)


def fractal_dimension3(counts, skip_empty: bool = False) -> FractalFit:
    """Eq. (25) fitted as in 2D (:func:`trisplit.analysis.fractal.fractal_dimension`), sizes ``2**(-k/3)``.

    Examples
    --------
    >>> n = np.round(10 * 2 ** (2.5 / 3 * np.arange(12)))  # N(L >= d_k) with D = 2.5
    >>> counts = np.append(np.diff(n, prepend=0), 1)
    >>> round(fractal_dimension3(counts).D, 2)
    2.5
    """
    return _scale(analysis.fractal_dimension(counts, skip_empty=skip_empty))


def fractal_fits3(level_counts, skip_empty: bool = False) -> list[FractalFit]:
    """:func:`fractal_dimension3` per row."""
    return [fractal_dimension3(c, skip_empty) for c in level_counts]


def uniformity3(counts):
    """``U = d60 / d10`` by volume with 3D sizes: ``U_2**(2/3)`` (module docstring)."""
    return np.power(analysis.uniformity(counts), 2.0 / 3.0)


def percent_finer_by_volume(counts) -> np.ndarray:
    """% of the solid volume in grains of size ``<= d_k`` (level ``k`` weighs ``2**-k``)."""
    return analysis.percent_finer_by_mass(counts)


def new_surface3(level_splits) -> np.ndarray:
    """New surface area per increment, ``sum_k B_k 2 A_k``, in ``d0**2``."""
    ls = np.asarray(level_splits, dtype=np.float64)
    return ls @ (2.0 * new_face_area(np.arange(ls.shape[-1])))


def voids_ratio3(surface, sigma, n_cubes: int, material) -> np.ndarray:
    """``e`` after each increment by eq. (20) in 3D: ``Vs = n_cubes d0**3``, SI units."""
    d0 = material.d0 * 1e-3
    sigma_pa = np.asarray(sigma, dtype=np.float64) * material.sigma0 * 1e6
    dS = np.asarray(surface, dtype=np.float64) * d0 * d0
    de = -material.gamma * dS / ((1.0 - material.mu) * sigma_pa * n_cubes * d0 ** 3)
    return material.e0 + np.cumsum(de)


def spacing_slope3(sigma, level_counts) -> float:
    """``d ln d50 / d ln sigma`` with 3D sizes (``2/3`` of the 2D slope); theory ``-m/3``."""
    return float(analysis.spacing_slope(sigma, level_counts)) * 2.0 / 3.0


def compression_exponent3_theory(D, m):
    """``q = m (D - 2) / 3 - 1``: eq. (43) in 3D form (module docstring)."""
    return m * (np.asarray(D, dtype=float) - 2.0) / 3.0 - 1.0


def linear_D3(m):
    """Eq. (46): ``D = 3/m + 2``, where ``q = 0``."""
    return 3.0 / np.asarray(m, dtype=float) + 2.0
