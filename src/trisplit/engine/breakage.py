"""Breakage rules: the failure probability of a grain, paper eqs. (13), (14), (21).

The paper's rule (eq. 13, with ``a = alpha * m``, eq. 14) is

    Pf = 1 - exp(-x),    x = (d/d0)**2 (sigma/sigma0)**m / (C - 2)**a

evaluated in log space so that no ``m``, ``a``, stress or
depth overflows, underflows to a wrong 0 or gives NaN:

    ln x = 2 ln(d/d0) + m ln(sigma/sigma0) - a ln(C - 2),    Pf = -expm1(-exp(ln x)).

For small ``x`` this gives ``Pf = x`` to full precision (where the naive
``1 - exp(-x)`` returns 0 below ``x ~ 1e-16``); for large ``x`` it gives 1.

A rule (:class:`BreakageRule`) gives ``Pf`` per grain, vectorised and exact
(``probability``), the same values on a ``(level, C)`` grid that the loading
loop looks up per grain (``table``), the grain's load ``ln x`` for the
quenched scheme (``log_load`` / ``log_table``) and the stress at which a
loading starts (``start_stress``). A rule that needs more than ``(level, C)``
may also define ``select(state, sigma, rng) -> positions``, which the loop
then calls instead of the table look-up. The other comminution models of
section 1 (Weibull without coordination, Epstein, Palmer-Sanderson, Sammis)
are in :mod:`trisplit.engine.rules`, which also picks a scene's rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from trisplit.errors import SceneError

__all__ = [
    "BreakageRule",
    "PaperRule",
    "log_load",
    "failure_probability",
    "start_stress",
]

_LN2 = float(np.log(2.0))


def log_load(levels, coordination, sigma: float, m: float, a: float, w: int = 2) -> np.ndarray:
    """``ln x`` of eq. (13) for grains of the given levels and ``C``.

    ``d/d0 = 2**(-k/2)``, so ``2 ln(d/d0) = -k ln 2``. ``sigma`` is normalised
    by ``sigma0``. ``w`` is the dimension (eq. 5): with ``w = 3`` (tetrahedra,
    :mod:`trisplit.engine3d`) ``(d/d0)**3 = 2**-k`` by the 3D size convention,
    so the size term is the same, and the least ``C`` is ``w + 1 = 4``, so the
    coordination term is ``(C - w)**a``: ``C - 3`` in 3D as ``C - 2`` in 2D.
    """
    k = np.asarray(levels, dtype=np.float64)
    c = np.asarray(coordination, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        coord_term = np.where(a == 0, 0.0, a * np.log(c - float(w)))
    return -k * _LN2 + m * np.log(sigma) - coord_term


def failure_probability(levels, coordination, sigma: float, m: float, a: float) -> np.ndarray:
    """Eq. (13): ``Pf = 1 - Ps``, exact in log space; always in ``[0, 1]``.

    Examples
    --------
    >>> round(float(failure_probability(0, 3, start_stress(5.0), 5.0, 5.0)), 12)  # eq. (21)
    0.02
    """
    lnx = log_load(levels, coordination, sigma, m, a)
    with np.errstate(over="ignore"):
        return -np.expm1(-np.exp(lnx))


def start_stress(m: float, survival: float = 0.98) -> float:
    """Eq. (21): the stress at which a full-size grain with ``C = 3`` survives ``survival``.

    That is ``(ln(1/survival))**(1/m)``.

    Examples
    --------
    >>> round(start_stress(5.0), 6)
    0.458228
    """
    if not 0.0 < survival < 1.0:
        raise SceneError(f"loading.start_survival: expected a number in (0, 1), got {survival!r}")
    return float(np.exp(np.log(-np.log(survival)) / m))


class BreakageRule(Protocol):
    """What the loading loop asks of a breakage rule."""

    def start_stress(self, survival: float) -> float:
        """Stress of increment 1 (eq. 21)."""

    def probability(self, levels, coordination, sigma: float) -> np.ndarray:
        """``Pf`` per grain at ``sigma``."""

    def table(self, sigma: float, n_levels: int, n_coord: int) -> np.ndarray:
        """``Pf`` per (level, C) at ``sigma``."""

    def log_load(self, levels, coordination, sigma: float) -> np.ndarray:
        """``ln x`` per grain (the quenched scheme)."""

    def log_table(self, sigma: float, n_levels: int, n_coord: int) -> np.ndarray:
        """``ln x`` per (level, C) at ``sigma``."""


def _grid(fn, sigma: float, n_levels: int, n_coord: int, fill: float,
          w: int = 2) -> np.ndarray:
    k = np.arange(n_levels)[:, None]
    c = np.arange(n_coord)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        p = fn(k, np.maximum(c, w + 1), sigma)
    p = np.broadcast_to(p, (n_levels, n_coord)).copy()
    p[:, : w + 1] = fill  # C < w + 1 cannot occur
    return p


@dataclass(frozen=True)
class PaperRule:
    """The paper's rule, eq. (13) with ``a = alpha m`` (eq. 14).

    ``max_level`` is the comminution limit: grains at or below it in size
    (level >= max_level) no longer split. ``w`` is the dimension
    (:func:`log_load`; 3 for :mod:`trisplit.engine3d`).
    """

    m: float = 5.0
    a: float = 5.0
    max_level: int | None = None
    w: int = 2

    def start_stress(self, survival: float = 0.98) -> float:
        """Eq. (21) for this rule's ``m``."""
        return start_stress(self.m, survival)

    def log_load(self, levels, coordination, sigma: float) -> np.ndarray:
        """``ln x`` of eq. (13); ``-inf`` at and below the comminution limit."""
        lnx = log_load(levels, coordination, sigma, self.m, self.a, self.w)
        if self.max_level is not None:
            lnx = np.where(np.asarray(levels) >= self.max_level, -np.inf, lnx)
        return lnx

    def probability(self, levels, coordination, sigma: float) -> np.ndarray:
        """Eq. (13): ``Pf = 1 - exp(-x)`` per grain."""
        with np.errstate(over="ignore"):
            return -np.expm1(-np.exp(self.log_load(levels, coordination, sigma)))

    def table(self, sigma: float, n_levels: int, n_coord: int) -> np.ndarray:
        """``Pf[level, C]`` for ``0 <= level < n_levels``, ``0 <= C < n_coord``.

        Entries for ``C < w + 1`` (which cannot occur) are NaN.
        """
        return _grid(self.probability, sigma, n_levels, n_coord, np.nan, self.w)

    def log_table(self, sigma: float, n_levels: int, n_coord: int) -> np.ndarray:
        """``ln x[level, C]`` on the same grid as :meth:`table`."""
        return _grid(self.log_load, sigma, n_levels, n_coord, np.nan, self.w)
