"""From records to the paper's observables (section 4), in one namespace.

Each quantity is defined once, in the module named for its concept, and
re-exported here so that ``from trisplit.analysis import measures as
analysis; analysis.fractal_dimension(...)`` keeps working:

* :mod:`trisplit.analysis.grading`: sizes ``d_k = d0 2**(-k/2)``,
  ``N(L >= d_k)``, percent larger by number (Fig. 5(a)-(c)), percent finer
  by mass (Fig. 5(d)), ``d60``, ``d10``, ``U = d60 / d10`` (Fig. 5(f)),
  the number-median size ``d50``;
* :mod:`trisplit.analysis.fractal`: the eq. (25) fit ``N(L > d) = A d**-D``,
  with or without empty coarse levels;
* :mod:`trisplit.analysis.compression`: new surface, voids ratio (eqs. 20,
  24), the compression index ``Lambda`` over ``sigma/sigma0 >= 1``, the
  exponent ``q`` of eq. (43), the curve-spacing slope of eq. (33);
* :mod:`trisplit.analysis.stats`: mean, sd and Student-t 95 % interval over
  seeds.

Examples
--------
>>> fractal_fits([[20, 20, 40, 80, 10]])[0].D
2.0
"""

from __future__ import annotations

from trisplit.analysis.compression import (
    FIT_FROM,
    CompressionFit,
    compression_exponent,
    compression_fit,
    compression_index,
    new_surface,
    spacing_slope,
    voids_ratio,
)
from trisplit.analysis.fractal import FractalFit, fractal_dimension, fractal_fits
from trisplit.analysis.grading import (
    grading_size,
    number_larger,
    percent_finer_by_mass,
    percent_larger,
    size_at_percent_larger,
    sizes,
    uniformity,
)
from trisplit.analysis.stats import SeedStats, seed_stats, t95

__all__ = [
    "sizes",
    "number_larger",
    "percent_larger",
    "percent_finer_by_mass",
    "grading_size",
    "uniformity",
    "FractalFit",
    "fractal_dimension",
    "new_surface",
    "voids_ratio",
    "fractal_fits",
    "size_at_percent_larger",
    "spacing_slope",
    "FIT_FROM",
    "CompressionFit",
    "compression_fit",
    "compression_index",
    "compression_exponent",
    "SeedStats",
    "seed_stats",
    "t95",
]
