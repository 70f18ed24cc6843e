"""From records to the paper's observables (section 4; DESIGN items 6-7).

Sizes are discrete: level ``k`` grains have ``d_k = d0 2**(-k/2)`` and
"mass" (plan area) ``d_k**2 / 2``. Functions take per-level counts
``counts[k]`` (one row per snapshot or increment where it says so).

* **Number distributions**: ``N(L >= d_k)``, the number of grains of size
  ``d_k`` or larger, and its percentage of all grains (paper Fig. 5(a)-(c)).
* **Grading** (% finer by mass, Fig. 5(d)): at each level size the mass
  fraction of grains of size ``<= d_k``; the curve joins these points by
  straight lines in ``log2 d`` and closes at 0 one level below the finest
  grain. ``d60`` and ``d10`` are read off that curve, so
  ``U = d60 / d10`` (Fig. 5(f)).
* **Fractal dimension** (eq. 25, ``N(L > d) = A d**-D``): least squares of
  ``log N(L >= d_k)`` on ``log d_k`` over the levels from 0 to the level
  just coarser than the most populous one. The most populous level and
  the finer ones are the cut-off of eq. (26)-(27): grains there are still
  being made, so they fall below the power law; the coarser levels have
  stopped breaking and form the envelope the paper fits (Fig. 5(c)).
  If a fitted level has ``N = 0`` (no grain that coarse, e.g. ``a = 2``
  where every full-size grain can break) the fit is NaN; with
  ``skip_empty=True`` those coarse levels are left out instead (the
  reproduction report uses this and says so).
* **Intercept** ``A`` of eq. (25) per snapshot (:func:`fractal_fits`): the
  paper asks whether it varies with loading.
* **Curve spacing** (eq. 33): the number-median size ``d50`` (50 % by
  number larger, read off the Fig. 5(a) curve linearly in ``log2 d``)
  tracks the finest size, so ``d ln d50 / d ln sigma`` should be ``-m/2``
  (:func:`spacing_slope`).
* **Compression index** ``Lambda = -de/d ln sigma``: least squares of ``e``
  on ``ln sigma`` over ``lo <= sigma <= hi`` (:func:`compression_index`);
  default ``lo = 1`` (the paper's curve C, where the size distribution has
  become self-similar). Its curvature is the exponent ``q`` of eq. (43),
  ``-de/d ln sigma ~ sigma**q``, fitted to the slopes over successive
  snapshot intervals (:func:`compression_exponent`).
* **Over seeds**: mean, sample standard deviation and a Student-t 95 %
  interval of the mean (:func:`seed_stats`).
* **Voids ratio** (eqs. 20 and 24): ``de = -Gamma dS / ((1 - mu) sigma Vs)``
  per increment, ``dS = sum sqrt(2) d`` over the splits, ``Vs`` the solid
  area; all per unit thickness, in SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trisplit.engine.numerics import in_range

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
    "compression_index",
    "compression_exponent",
    "SeedStats",
    "seed_stats",
]


def sizes(n_levels: int, d0: float = 1.0) -> np.ndarray:
    """``d_k = d0 2**(-k/2)`` for ``k < n_levels``."""
    return d0 * np.exp2(-0.5 * np.arange(n_levels))


def number_larger(counts: np.ndarray) -> np.ndarray:
    """``N(L >= d_k)``: cumulative counts from the coarsest level (last axis)."""
    return np.cumsum(np.asarray(counts), axis=-1)


def percent_larger(counts: np.ndarray) -> np.ndarray:
    """Percentage by number of grains of size ``>= d_k`` (Fig. 5(a))."""
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum(axis=-1, keepdims=True)
    return 100.0 * np.cumsum(counts, axis=-1) / np.where(total > 0, total, 1.0)


def percent_finer_by_mass(counts: np.ndarray) -> np.ndarray:
    """Percentage of mass in grains of size ``<= d_k`` (Fig. 5(d))."""
    counts = np.asarray(counts, dtype=np.float64)
    mass = counts * np.exp2(-np.arange(counts.shape[-1]))
    total = mass.sum(axis=-1, keepdims=True)
    finer = np.cumsum(mass[..., ::-1], axis=-1)[..., ::-1]
    return 100.0 * finer / np.where(total > 0, total, 1.0)


def grading_size(counts: np.ndarray, percent: float) -> float:
    """Size (units of ``d0``) below which ``percent`` % of the mass lies.

    Interpolates the grading curve linearly in ``log2 d`` (module docstring).
    """
    counts = np.asarray(counts)
    present = np.flatnonzero(counts)
    if present.size == 0:
        return float("nan")
    finest = int(present[-1])
    f = percent_finer_by_mass(counts)[: finest + 1]
    logd = -0.5 * np.arange(finest + 2)
    curve = np.concatenate([f, [0.0]])
    # curve decreases with level; np.interp needs increasing x
    return float(np.exp2(np.interp(percent, curve[::-1], logd[::-1])))


def uniformity(counts: np.ndarray) -> np.ndarray | float:
    """``U = d60 / d10`` by mass for one count row or each row of a 2-D array."""
    counts = np.asarray(counts)
    if counts.ndim == 1:
        return grading_size(counts, 60.0) / grading_size(counts, 10.0)
    return np.array([uniformity(row) for row in counts])


@dataclass(frozen=True)
class FractalFit:
    """``N(L >= d) = A d**-D`` fitted over ``levels`` (d in units of ``d0``)."""

    D: float
    A: float
    levels: tuple[int, int]
    r2: float


def fractal_dimension(counts: np.ndarray, first: int = 0, last: int | None = None,
                      skip_empty: bool = False) -> FractalFit:
    """Fit eq. (25) to one row of per-level counts.

    The default range is ``first = 0`` to ``last = argmax(counts) - 1``
    (module docstring); at least three levels are needed, else ``D`` is NaN.
    ``skip_empty`` starts the range at the coarsest level with ``N > 0``
    instead of returning NaN when coarse levels are empty.

    Examples
    --------
    >>> n = np.round(10 * 2 ** (0.7 * np.arange(12)))  # N(L >= d_k): D = 1.4 by construction
    >>> counts = np.append(np.diff(n, prepend=0), 1)  # plus a sparse finest level (cut-off)
    >>> round(fractal_dimension(counts).D, 2)
    1.4
    """
    counts = np.asarray(counts, dtype=np.float64)
    if last is None:
        last = int(np.argmax(counts)) - 1
    if last - first + 1 < 3:
        return FractalFit(float("nan"), float("nan"), (first, last), float("nan"))
    n_all = number_larger(counts)
    nonzero = np.flatnonzero(n_all > 0)
    if skip_empty and nonzero.size:
        first = max(first, int(nonzero[0]))  # log N needs N > 0 (module docstring)
        if last - first + 1 < 3:
            return FractalFit(float("nan"), float("nan"), (first, last), float("nan"))
    k = np.arange(first, last + 1)
    n = n_all[first : last + 1]
    if not (n > 0).all():  # no grains that coarse: no power law to fit (e.g. all scavenged)
        return FractalFit(float("nan"), float("nan"), (first, last), float("nan"))
    x = np.log(sizes(counts.size)[first : last + 1])
    y = np.log(n)
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    r2 = 1.0 - resid.var() / y.var() if y.var() > 0 else float("nan")
    return FractalFit(float(-slope), float(np.exp(intercept)), (int(k[0]), int(k[-1])), float(r2))


def new_surface(level_splits: np.ndarray) -> np.ndarray:
    """New sectional surface per increment, ``sum sqrt(2) d`` (Fig. 4), in ``d0``."""
    level_splits = np.asarray(level_splits, dtype=np.float64)
    return level_splits @ (np.sqrt(2.0) * sizes(level_splits.shape[-1]))


def voids_ratio(surface: np.ndarray, sigma: np.ndarray, n_squares: int, material) -> np.ndarray:
    """Voids ratio after each increment by eqs. (20) and (24).

    Parameters
    ----------
    surface : new surface per increment in units of ``d0`` (:func:`new_surface`)
    sigma : stress per increment, normalised by ``sigma0``
    n_squares : ``nx * ny``; the solid area is ``Vs = n_squares d0**2``
    material : has ``gamma`` [J/m^2], ``sigma0`` [MPa], ``d0`` [mm], ``mu``, ``e0``
    """
    d0 = material.d0 * 1e-3
    sigma_pa = np.asarray(sigma, dtype=np.float64) * material.sigma0 * 1e6
    dS = np.asarray(surface, dtype=np.float64) * d0
    Vs = n_squares * d0 * d0
    de = -material.gamma * dS / ((1.0 - material.mu) * sigma_pa * Vs)
    return material.e0 + np.cumsum(de)


def fractal_fits(level_counts: np.ndarray, skip_empty: bool = False) -> list[FractalFit]:
    """:func:`fractal_dimension` of each row (snapshot) of ``level_counts``.

    Examples
    --------
    >>> fits = fractal_fits([[50, 0, 0, 0, 0], [20, 20, 40, 80, 10]])  # N doubles per level
    >>> [round(f.D, 3) for f in fits]
    [nan, 2.0]
    """
    return [fractal_dimension(row, skip_empty=skip_empty) for row in np.asarray(level_counts)]


def size_at_percent_larger(counts: np.ndarray, percent: float = 50.0) -> float:
    """Size (units of ``d0``) at which ``percent`` % of grains by number are larger.

    The Fig. 5(a) curve (:func:`percent_larger` at each level size) is joined
    by straight lines in ``log2 d``; below the coarsest level's percentage the
    answer is ``d0``.

    Examples
    --------
    >>> size_at_percent_larger([10, 10, 20], 75.0)  # 50 % at k = 1, 100 % at k = 2
    0.5946035575013605
    """
    pct = percent_larger(counts)
    present = np.flatnonzero(np.asarray(counts))
    if present.size == 0:
        return float("nan")
    pct = pct[: present[-1] + 1]
    logd = -0.5 * np.arange(pct.size)
    return float(np.exp2(np.interp(percent, pct, logd, left=0.0)))


def _in_range(sigma: np.ndarray, lo: float, hi: float | None) -> np.ndarray:
    hi = np.inf if hi is None else hi
    return in_range(sigma, lo, hi)


def spacing_slope(sigma, level_counts, lo: float = 1.0, hi: float | None = None,
                  percent: float = 50.0) -> float:
    """``d ln d50 / d ln sigma`` over ``lo <= sigma <= hi``; eq. (33) predicts ``-m/2``.

    Parameters
    ----------
    sigma : (n,) stress per increment (units of ``sigma0``)
    level_counts : (n, n_levels) grains per level after each increment
    lo, hi : the stress range fitted (module docstring)
    percent : which size (by number) tracks the curve's position

    Examples
    --------
    >>> sig = np.exp2(np.arange(4.0))        # each doubling moves one level finer
    >>> counts = np.eye(6)[[1, 2, 3, 4]]     # all grains at level k = 1, 2, 3, 4
    >>> round(spacing_slope(sig, counts, lo=1.0), 6)
    -0.5
    """
    sigma = np.asarray(sigma, dtype=float)
    keep = _in_range(sigma, lo, hi)
    if keep.sum() < 3:
        return float("nan")
    d50 = np.array([size_at_percent_larger(row, percent) for row in np.asarray(level_counts)[keep]])
    return float(np.polyfit(np.log(sigma[keep]), np.log(d50), 1)[0])


def compression_index(sigma, e, lo: float = 1.0, hi: float | None = None) -> float:
    """``Lambda = -de/d ln sigma`` by least squares over ``lo <= sigma <= hi``.

    Examples
    --------
    >>> sig = np.geomspace(0.5, 4, 50)
    >>> round(compression_index(sig, 0.7 - 0.08 * np.log(sig)), 12)
    0.08
    """
    sigma = np.asarray(sigma, dtype=float)
    keep = _in_range(sigma, lo, hi)
    if keep.sum() < 2:
        return float("nan")
    return float(-np.polyfit(np.log(sigma[keep]), np.asarray(e, dtype=float)[keep], 1)[0])


def compression_exponent(sigma, e, lo: float = 1.0, hi: float | None = None,
                         every: int = 35) -> float:
    """Exponent ``q`` of eq. (43), ``-de/d ln sigma ~ sigma**q``, over ``lo <= sigma <= hi``.

    The increments in range are cut into blocks of ``every``; each block
    gives a mean slope ``-(e_end - e_start) / (ln sigma_end - ln sigma_start)``
    at its mid log-stress, and ``q`` is the least-squares slope of the log of
    those slopes. ``q = 0`` is a straight e-ln sigma line (eq. 45).

    Examples
    --------
    >>> sig = np.geomspace(1, 4, 141)
    >>> round(compression_exponent(sig, 0.7 - 0.05 * (sig ** 0.5 - 1) / 0.5), 3)
    0.5
    """
    sigma = np.asarray(sigma, dtype=float)
    e = np.asarray(e, dtype=float)
    idx = np.flatnonzero(_in_range(sigma, lo, hi))
    starts = idx[:: every]
    ends = np.minimum(starts + every, idx[-1]) if idx.size else starts
    ok = ends > starts
    starts, ends = starts[ok], ends[ok]
    if starts.size < 2:
        return float("nan")
    ls = np.log(sigma)
    slope = -(e[ends] - e[starts]) / (ls[ends] - ls[starts])
    if np.any(slope <= 0):
        return float("nan")
    return float(np.polyfit(0.5 * (ls[ends] + ls[starts]), np.log(slope), 1)[0])


# two-sided 95 % Student-t quantiles for 1..30 degrees of freedom
_T95 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
        2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
        2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


@dataclass(frozen=True)
class SeedStats:
    """Mean, sample sd, count and 95 % t-interval half-width of the mean."""

    mean: float
    sd: float
    n: int
    ci95: float

    def __str__(self) -> str:
        return f"{self.mean:.3f} +- {self.sd:.3f} (n={self.n})"


def seed_stats(values) -> SeedStats:
    """Statistics of one quantity over seeds (NaNs dropped).

    Examples
    --------
    >>> s = seed_stats([1.3, 1.4, 1.5])
    >>> round(s.mean, 6), round(s.sd, 6), s.n, round(s.ci95, 4)
    (1.4, 0.1, 3, 0.2484)
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return SeedStats(float("nan"), float("nan"), 0, float("nan"))
    if n == 1:
        return SeedStats(float(v[0]), float("nan"), 1, float("nan"))
    sd = float(v.std(ddof=1))
    t = _T95[n - 2] if n - 1 <= len(_T95) else 1.96
    return SeedStats(float(v.mean()), sd, n, float(t * sd / np.sqrt(n)))
