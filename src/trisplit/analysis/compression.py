"""Compression: new surface, voids ratio (eqs. 20, 24), ``Lambda``, ``q`` (eq. 43), spacing (eq. 33).

* **Voids ratio** (eqs. 20 and 24): ``de = -Gamma dS / ((1 - mu) sigma Vs)``
  per increment, ``dS = sum sqrt(2) d`` over the splits, ``Vs`` the solid
  area; all per unit thickness, in SI units.
* **Compression index** ``Lambda = -de/d ln sigma``: least squares of ``e``
  on ``ln sigma`` over ``lo <= sigma/sigma0 <= hi`` (:func:`compression_fit`,
  :func:`compression_index`), ``lo`` = :data:`FIT_FROM` = 1 by default (the
  paper's curve C, where the size distribution has become self-similar).
  This is the one ``Lambda`` of the package: ``summary.json``'s
  ``compression_index``, the sweep table's ``Lambda`` and the reproduction
  report's all come from it.
* **Curvature**: the exponent ``q`` of eq. (43), ``-de/d ln sigma ~
  sigma**q``, fitted to the slopes over successive snapshot intervals
  (:func:`compression_exponent`).
* **Curve spacing** (eq. 33): the number-median size ``d50`` tracks the
  finest size, so ``d ln d50 / d ln sigma`` should be ``-m/2``
  (:func:`spacing_slope`).

Examples
--------
>>> sig = np.geomspace(0.5, 4, 50)
>>> fit = compression_fit(sig, 0.7 - 0.08 * np.log(sig))
>>> round(fit.Lambda, 12), round(fit.ln_sigma_from, 4), round(fit.ln_sigma_to, 4)
(0.08, 0.0283, 1.3863)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from trisplit.analysis.grading import size_at_percent_larger, sizes
from trisplit.engine.numerics import in_range

__all__ = [
    "FIT_FROM",
    "new_surface",
    "voids_ratio",
    "CompressionFit",
    "compression_fit",
    "compression_index",
    "compression_exponent",
    "spacing_slope",
]

#: Stress (units of ``sigma0``) from which ``Lambda``, ``q`` and the spacing slope are fitted.
FIT_FROM = 1.0


def new_surface(level_splits: np.ndarray) -> np.ndarray:
    """New sectional surface per increment, ``sum sqrt(2) d`` (Fig. 4), in ``d0``.

    Parameters
    ----------
    level_splits : array_like
        ``(n, n_levels)`` splits per level in each increment.

    Returns
    -------
    numpy.ndarray
        ``(n,)`` new surface per increment.
    """
    level_splits = np.asarray(level_splits, dtype=np.float64)
    return level_splits @ (np.sqrt(2.0) * sizes(level_splits.shape[-1]))


def voids_ratio(surface: np.ndarray, sigma: np.ndarray, n_squares: int, material) -> np.ndarray:
    """Voids ratio after each increment by eqs. (20) and (24).

    Parameters
    ----------
    surface : numpy.ndarray
        New surface per increment in units of ``d0`` (:func:`new_surface`).
    sigma : numpy.ndarray
        Stress per increment, normalised by ``sigma0``.
    n_squares : int
        ``nx * ny``; the solid area is ``Vs = n_squares d0**2``.
    material : object
        Has ``gamma`` [J/m^2], ``sigma0`` [MPa], ``d0`` [mm], ``mu``, ``e0``.

    Returns
    -------
    numpy.ndarray
        ``e`` after each increment.
    """
    d0 = material.d0 * 1e-3
    sigma_pa = np.asarray(sigma, dtype=np.float64) * material.sigma0 * 1e6
    dS = np.asarray(surface, dtype=np.float64) * d0
    Vs = n_squares * d0 * d0
    de = -material.gamma * dS / ((1.0 - material.mu) * sigma_pa * Vs)
    return material.e0 + np.cumsum(de)


def _in_range(sigma: np.ndarray, lo: float, hi: float | None) -> np.ndarray:
    return in_range(sigma, lo, np.inf if hi is None else hi)


class CompressionFit(NamedTuple):
    """``Lambda = -de/d ln sigma`` and the ``ln sigma`` range it was fitted over."""

    Lambda: float
    ln_sigma_from: float
    ln_sigma_to: float


def compression_fit(sigma, e, lo: float = FIT_FROM, hi: float | None = None) -> CompressionFit:
    """``Lambda = -de/d ln sigma`` by least squares over ``lo <= sigma <= hi``, with its range.

    Parameters
    ----------
    sigma : array_like
        ``(n,)`` stress per increment (units of ``sigma0``).
    e : array_like
        ``(n,)`` voids ratio per increment.
    lo, hi : float
        The stress range fitted (``hi = None``: no upper bound).

    Returns
    -------
    CompressionFit
        NaNs with fewer than two increments in range.
    """
    sigma = np.asarray(sigma, dtype=float)
    keep = _in_range(sigma, lo, hi)
    if keep.sum() < 2:
        return CompressionFit(float("nan"), float("nan"), float("nan"))
    x = np.log(sigma[keep])
    slope = np.polyfit(x, np.asarray(e, dtype=float)[keep], 1)[0]
    return CompressionFit(float(-slope), float(x[0]), float(x[-1]))


def compression_index(sigma, e, lo: float = FIT_FROM, hi: float | None = None) -> float:
    """``Lambda`` of :func:`compression_fit` alone.

    Parameters
    ----------
    sigma, e : array_like
        Stress (units of ``sigma0``) and voids ratio per increment.
    lo, hi : float
        The stress range fitted.

    Returns
    -------
    float

    Examples
    --------
    >>> sig = np.geomspace(0.5, 4, 50)
    >>> round(compression_index(sig, 0.7 - 0.08 * np.log(sig)), 12)
    0.08
    """
    return compression_fit(sigma, e, lo, hi).Lambda


def compression_exponent(sigma, e, lo: float = FIT_FROM, hi: float | None = None,
                         every: int = 35) -> float:
    """Exponent ``q`` of eq. (43), ``-de/d ln sigma ~ sigma**q``, over ``lo <= sigma <= hi``.

    The increments in range are cut into blocks of ``every``; each block
    gives a mean slope ``-(e_end - e_start) / (ln sigma_end - ln sigma_start)``
    at its mid log-stress, and ``q`` is the least-squares slope of the log of
    those slopes. ``q = 0`` is a straight e-ln sigma line (eq. 45).

    Parameters
    ----------
    sigma, e : array_like
        Stress (units of ``sigma0``) and voids ratio per increment.
    lo, hi : float
        The stress range fitted.
    every : int
        Increments per block (the snapshot interval).

    Returns
    -------
    float
        ``q``; NaN with fewer than two blocks or a non-positive slope.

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


def spacing_slope(sigma, level_counts, lo: float = FIT_FROM, hi: float | None = None,
                  percent: float = 50.0) -> float:
    """``d ln d50 / d ln sigma`` over ``lo <= sigma <= hi``; eq. (33) predicts ``-m/2``.

    Parameters
    ----------
    sigma : array_like
        ``(n,)`` stress per increment (units of ``sigma0``).
    level_counts : array_like
        ``(n, n_levels)`` grains per level after each increment.
    lo, hi : float
        The stress range fitted.
    percent : float
        Which size (by number) tracks the curve's position.

    Returns
    -------
    float
        The slope; NaN with fewer than three increments in range.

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
