"""The fractal dimension of eq. (25), ``N(L > d) = A d**-D``, fitted to level counts.

Least squares of ``log N(L >= d_k)`` on ``log d_k`` over the levels from 0
to the level just coarser than the most populous one. The most populous
level and the finer ones are the cut-off of eqs. (26)-(27): grains there
are still being made, so they fall below the power law; the coarser levels
have stopped breaking and form the envelope the paper fits (Fig. 5(c)).

If a fitted level has ``N = 0`` (no grain that coarse, e.g. ``a = 2`` where
every full-size grain can break) the fit is NaN; with ``skip_empty=True``
those coarse levels are left out instead: the fit starts at the coarsest
populated level. This is the one definition of "D with or without empty
levels": ``summary.json``'s ``fractal_dimension`` is the default, the
sweep table's ``D_pop`` and the reproduction report use ``skip_empty=True``.

The intercept ``A`` of eq. (25) comes with every fit (:func:`fractal_fits`
per snapshot): the paper asks whether it varies with loading.

Examples
--------
>>> fit = fractal_dimension([0, 2, 4, 8, 16, 1])   # no full-size grain left
>>> fit.D, round(fractal_dimension([0, 2, 4, 8, 16, 1], skip_empty=True).D, 6)
(nan, 2.807355)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trisplit.analysis.grading import number_larger, sizes

__all__ = ["FractalFit", "fractal_dimension", "fractal_fits"]


@dataclass(frozen=True)
class FractalFit:
    """``N(L >= d) = A d**-D`` fitted over ``levels`` (d in units of ``d0``).

    Attributes
    ----------
    D : float
        Fractal dimension (NaN when there is no fit).
    A : float
        Intercept of eq. (25), a count.
    levels : tuple of int
        First and last level fitted.
    r2 : float
        Coefficient of determination of the log-log fit.
    """

    D: float
    A: float
    levels: tuple[int, int]
    r2: float


def _nan_fit(first: int, last: int) -> FractalFit:
    return FractalFit(float("nan"), float("nan"), (first, last), float("nan"))


def fractal_dimension(counts: np.ndarray, first: int = 0, last: int | None = None,
                      skip_empty: bool = False) -> FractalFit:
    """Fit eq. (25) to one row of per-level counts.

    Parameters
    ----------
    counts : array_like
        ``(n_levels,)`` grains per level.
    first, last : int
        Levels fitted; ``last`` defaults to ``argmax(counts) - 1`` (module
        docstring). At least three levels are needed, else ``D`` is NaN.
    skip_empty : bool
        Start the range at the coarsest level with ``N > 0`` instead of
        returning NaN when coarse levels are empty.

    Returns
    -------
    FractalFit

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
        return _nan_fit(first, last)
    n_all = number_larger(counts)
    nonzero = np.flatnonzero(n_all > 0)
    if skip_empty and nonzero.size:
        first = max(first, int(nonzero[0]))  # log N needs N > 0 (module docstring)
        if last - first + 1 < 3:
            return _nan_fit(first, last)
    k = np.arange(first, last + 1)
    n = n_all[first : last + 1]
    if not (n > 0).all():  # no grains that coarse: no power law to fit (e.g. all scavenged)
        return _nan_fit(first, last)
    x = np.log(sizes(counts.size)[first : last + 1])
    y = np.log(n)
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    r2 = 1.0 - resid.var() / y.var() if y.var() > 0 else float("nan")
    return FractalFit(float(-slope), float(np.exp(intercept)), (int(k[0]), int(k[-1])), float(r2))


def fractal_fits(level_counts: np.ndarray, skip_empty: bool = False) -> list[FractalFit]:
    """:func:`fractal_dimension` of each row (snapshot) of ``level_counts``.

    Parameters
    ----------
    level_counts : array_like
        ``(n, n_levels)`` grains per level, one row per snapshot.
    skip_empty : bool
        As in :func:`fractal_dimension`.

    Returns
    -------
    list of FractalFit

    Examples
    --------
    >>> fits = fractal_fits([[50, 0, 0, 0, 0], [20, 20, 40, 80, 10]])  # N doubles per level
    >>> [round(f.D, 3) for f in fits]
    [nan, 2.0]
    """
    return [fractal_dimension(row, skip_empty=skip_empty) for row in np.asarray(level_counts)]
