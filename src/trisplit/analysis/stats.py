"""Statistics of one quantity over seeds: mean, sample sd, Student-t 95 % interval.

:func:`t95` is the one two-sided 95 % Student-t quantile of the package (the
reproduction report's intervals and the sweep plots' bands both use it):
the exact table for 1 to 30 degrees of freedom, and beyond it the
Cornish-Fisher expansion in ``1/df`` about the normal quantile, which
matches the exact quantile to better than ``1e-4`` there.

Examples
--------
>>> t95(2), t95(31), round(t95(64), 3)
(12.706, 2.042, 1.998)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["T95_TABLE", "t95", "SeedStats", "seed_stats"]

#: Two-sided 95 % Student-t quantiles for 1..30 degrees of freedom.
T95_TABLE = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
             2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
             2.060, 2.056, 2.052, 2.048, 2.045, 2.042)

_Z975 = 1.959963984540054  # the normal 97.5 % quantile


def t95(n: int) -> float:
    """Two-sided 95 % Student-t quantile for ``n`` values (``n - 1`` degrees of freedom).

    Parameters
    ----------
    n : int
        Number of values (seeds).

    Returns
    -------
    float
        The quantile; NaN for ``n < 2``.

    Examples
    --------
    >>> t95(3), t95(1)
    (4.303, nan)
    """
    df = n - 1
    if df < 1:
        return float("nan")
    if df <= len(T95_TABLE):
        return T95_TABLE[df - 1]
    z = _Z975
    return float(z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
                 + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3))


@dataclass(frozen=True)
class SeedStats:
    """Mean, sample sd, count and 95 % t-interval half-width of the mean.

    Attributes
    ----------
    mean, sd : float
        Mean and sample standard deviation (``ddof = 1``).
    n : int
        Finite values used.
    ci95 : float
        Half-width of the 95 % interval of the mean, ``t95(n) sd / sqrt(n)``.
    """

    mean: float
    sd: float
    n: int
    ci95: float

    def __str__(self) -> str:
        return f"{self.mean:.3f} +- {self.sd:.3f} (n={self.n})"


def seed_stats(values) -> SeedStats:
    """Statistics of one quantity over seeds (NaNs dropped).

    Parameters
    ----------
    values : array_like
        One value per seed.

    Returns
    -------
    SeedStats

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
    return SeedStats(float(v.mean()), sd, n, float(t95(n) * sd / np.sqrt(n)))
