"""Eq. (13) with ``w = 3``: the paper's rule for tetrahedral grains.

    Ps = exp(-(d/d0)**3 (sigma/sigma0)**m / (C - 3)**a)

In 3D the minimum coordination of a grain is 4 (four faces, each touching
a grain or a wall), the counterpart of 3 for triangles, so ``C - 3`` plays
the part of the 2D ``C - 2``: an initial grain has ``(C - 3)**a = 1`` and the
start stress of eq. (21) is unchanged, ``(ln(1/0.98))**(1/m)``. With the
size convention ``(d/d0)**3 = 2**-k`` (:mod:`trisplit.engine3d.lattice3`) the
rule is evaluated in log space as in :mod:`trisplit.engine.breakage`:

    ln x = -k ln 2 + m ln sigma - a ln(C - 3),    Pf = -expm1(-exp(ln x)).

``a = 0`` is the unconstrained Weibull rule (eq. 5 with ``w = 3``).

Examples
--------
>>> r = PaperRule3(5.0, 5.0)
>>> round(float(r.probability(0, 4, r.start_stress())), 12)   # eq. (21)
0.02
>>> round(float(r.probability(3, 4, r.start_stress())), 6)    # half the size, 1/8 the volume
0.002522
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trisplit.engine.breakage import start_stress
from trisplit.errors import SceneError

__all__ = ["PaperRule3", "log_load3", "make_rule3", "MIN_COORD3"]

_LN2 = float(np.log(2.0))
#: The least ``C`` of a tetrahedral grain (module docstring).
MIN_COORD3 = 4


def log_load3(levels, coordination, sigma: float, m: float, a: float) -> np.ndarray:
    """``ln x`` of eq. (13) with ``w = 3``: ``-k ln 2 + m ln sigma - a ln(C - 3)``."""
    k = np.asarray(levels, dtype=np.float64)
    c = np.asarray(coordination, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        coord = np.where(a == 0, 0.0, a * np.log(c - 3.0))
    return -k * _LN2 + m * np.log(sigma) - coord


@dataclass(frozen=True)
class PaperRule3:
    """Eq. (13) with ``w = 3`` and ``C - 3``; ``max_level`` the comminution limit."""

    m: float = 5.0
    a: float = 5.0
    max_level: int | None = None

    def start_stress(self, survival: float = 0.98) -> float:
        """Eq. (21): a full-size grain with ``C = 4`` survives with ``survival``."""
        return start_stress(self.m, survival)

    def log_load(self, levels, coordination, sigma: float) -> np.ndarray:
        """``ln x``; ``-inf`` at and below the comminution limit."""
        lnx = log_load3(levels, coordination, sigma, self.m, self.a)
        if self.max_level is not None:
            lnx = np.where(np.asarray(levels) >= self.max_level, -np.inf, lnx)
        return lnx

    def probability(self, levels, coordination, sigma: float) -> np.ndarray:
        """``Pf = 1 - Ps`` per grain."""
        with np.errstate(over="ignore"):
            return -np.expm1(-np.exp(self.log_load(levels, coordination, sigma)))

    def _grid(self, fn, sigma, n_levels, n_coord):
        k = np.arange(n_levels)[:, None]
        c = np.maximum(np.arange(n_coord)[None, :], MIN_COORD3)
        out = np.broadcast_to(fn(k, c, sigma), (n_levels, n_coord)).copy()
        out[:, :MIN_COORD3] = np.nan  # C < 4 cannot occur
        return out

    def table(self, sigma: float, n_levels: int, n_coord: int) -> np.ndarray:
        """``Pf[level, C]`` on a grid (NaN for ``C < 4``)."""
        return self._grid(self.probability, sigma, n_levels, n_coord)

    def log_table(self, sigma: float, n_levels: int, n_coord: int) -> np.ndarray:
        """``ln x[level, C]`` on the grid of :meth:`table`."""
        return self._grid(self.log_load, sigma, n_levels, n_coord)


def make_rule3(scene) -> PaperRule3:
    """The 3D rule of a scene: ``paper`` (eq. 13, w = 3) or ``weibull`` (``a = 0``)."""
    rule = scene.breakage.rule
    mat, lo = scene.material, scene.loading
    if rule not in ("paper", "weibull"):
        raise SceneError(f"breakage.rule: expected 'paper' or 'weibull' when dim = 3, got {rule!r}")
    max_level = lo.max_level
    if lo.min_size is not None:
        # d = d0 2**(-k/3) <= min_size  <=>  k >= -3 log2(min_size)
        k = int(np.ceil(-3.0 * np.log2(lo.min_size) - 1e-9))
        max_level = k if max_level is None else min(max_level, k)
    return PaperRule3(mat.m, 0.0 if rule == "weibull" else mat.a, max_level)
