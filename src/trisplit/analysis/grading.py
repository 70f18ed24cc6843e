"""Size distributions of a run's grains: sizes, numbers larger, grading, uniformity.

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
* **Number-median size** ``d50`` (50 % by number larger), read off the
  Fig. 5(a) curve linearly in ``log2 d`` (:func:`size_at_percent_larger`).

Examples
--------
>>> counts = [1, 2, 8]                # masses 1, 1, 2 (units of d0**2 / 2)
>>> number_larger(counts).tolist(), percent_finer_by_mass(counts).tolist()
([1, 3, 11], [100.0, 75.0, 50.0])
"""

from __future__ import annotations

import numpy as np

from trisplit.engine.lattice import leg_length

__all__ = [
    "sizes",
    "number_larger",
    "percent_larger",
    "percent_finer_by_mass",
    "grading_size",
    "uniformity",
    "size_at_percent_larger",
]


def sizes(n_levels: int, d0: float = 1.0) -> np.ndarray:
    """Level sizes ``d_k = d0 2**(-k/2)`` for ``k < n_levels``.

    Parameters
    ----------
    n_levels : int
        Number of levels.
    d0 : float
        Size of a level-0 grain.

    Returns
    -------
    numpy.ndarray
        ``(n_levels,)`` sizes, coarsest first.

    Examples
    --------
    >>> sizes(3).round(4).tolist()
    [1.0, 0.7071, 0.5]
    """
    return leg_length(np.arange(n_levels), d0)


def number_larger(counts: np.ndarray) -> np.ndarray:
    """``N(L >= d_k)``: cumulative counts from the coarsest level (last axis).

    Parameters
    ----------
    counts : array_like
        ``(..., n_levels)`` grains per level.

    Returns
    -------
    numpy.ndarray
        Same shape as ``counts``.
    """
    return np.cumsum(np.asarray(counts), axis=-1)


def percent_larger(counts: np.ndarray) -> np.ndarray:
    """Percentage by number of grains of size ``>= d_k`` (Fig. 5(a)).

    Parameters
    ----------
    counts : array_like
        ``(..., n_levels)`` grains per level.

    Returns
    -------
    numpy.ndarray
        Same shape as ``counts``, in percent.
    """
    counts = np.asarray(counts, dtype=np.float64)
    total = counts.sum(axis=-1, keepdims=True)
    return 100.0 * np.cumsum(counts, axis=-1) / np.where(total > 0, total, 1.0)


def percent_finer_by_mass(counts: np.ndarray) -> np.ndarray:
    """Percentage of mass in grains of size ``<= d_k`` (Fig. 5(d)).

    Parameters
    ----------
    counts : array_like
        ``(..., n_levels)`` grains per level.

    Returns
    -------
    numpy.ndarray
        Same shape as ``counts``, in percent.
    """
    counts = np.asarray(counts, dtype=np.float64)
    mass = counts * np.exp2(-np.arange(counts.shape[-1]))
    total = mass.sum(axis=-1, keepdims=True)
    finer = np.cumsum(mass[..., ::-1], axis=-1)[..., ::-1]
    return 100.0 * finer / np.where(total > 0, total, 1.0)


def grading_size(counts: np.ndarray, percent: float) -> float:
    """Size (units of ``d0``) below which ``percent`` % of the mass lies.

    Interpolates the grading curve linearly in ``log2 d`` (module docstring).

    Parameters
    ----------
    counts : array_like
        ``(n_levels,)`` grains per level.
    percent : float
        Mass percentage, e.g. 60 for ``d60``.

    Returns
    -------
    float
        The size, NaN when there are no grains.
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
    """``U = d60 / d10`` by mass for one count row or each row of a 2-D array.

    Parameters
    ----------
    counts : array_like
        ``(n_levels,)`` or ``(n, n_levels)`` grains per level.

    Returns
    -------
    float or numpy.ndarray
        ``U`` for the row, or ``(n,)`` values for the rows.
    """
    counts = np.asarray(counts)
    if counts.ndim == 1:
        return grading_size(counts, 60.0) / grading_size(counts, 10.0)
    return np.array([uniformity(row) for row in counts])


def size_at_percent_larger(counts: np.ndarray, percent: float = 50.0) -> float:
    """Size (units of ``d0``) at which ``percent`` % of grains by number are larger.

    The Fig. 5(a) curve (:func:`percent_larger` at each level size) is joined
    by straight lines in ``log2 d``; below the coarsest level's percentage the
    answer is ``d0``.

    Parameters
    ----------
    counts : array_like
        ``(n_levels,)`` grains per level.
    percent : float
        Percentage by number.

    Returns
    -------
    float
        The size, NaN when there are no grains.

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
