"""The breakage rules on tetrahedral grains (``[specimen] dim = 3``).

``paper``: eq. (13) with ``w = 3``,

    Ps = exp(-(d/d0)**3 (sigma/sigma0)**m / (C - 3)**a).

In 3D the minimum coordination of a grain is 4 (four faces, each touching
a grain or a wall), the counterpart of 3 for triangles, so ``C - 3`` plays
the part of the 2D ``C - 2``: an initial grain has ``(C - 3)**a = 1`` and the
start stress of eq. (21) is unchanged, ``(ln(1/0.98))**(1/m)``. With the
size convention ``(d/d0)**3 = 2**-k`` (:mod:`trisplit.engine3d.lattice3`) the
rule is the 2D :class:`~trisplit.engine.breakage.PaperRule` with ``w = 3``
(one log-space function for both, :func:`trisplit.engine.breakage.log_load`):

    ln x = -k ln 2 + m ln sigma - a ln(C - 3),    Pf = -expm1(-exp(ln x)).

``weibull``: ``a = 0`` (eq. 5 with ``w = 3``: size and stress, no neighbours).

The rules of section 1 that choose their grains themselves read, in 3D:

``epstein``
    Unchanged: every grain splits with probability ``p`` once per
    increment, whatever its size, coordination or history (the rule knows
    no dimension). A split halves the volume, so after ``g`` generations the
    mass by level is ``Binomial(g, p)`` as in 2D.
``palmer-sanderson``
    Unchanged: each grain of the finest order present splits with
    probability ``p`` per generation; an order is a level (half the volume
    of the one before), so ``n = 2`` fragments per split and eq. (29) with
    ``w = 3`` gives ``D = 3 (1 + ln p / ln 2)``.
``sammis``
    A grain splits when it touches a grain of its own size: in 3D, a grain
    sharing a face region of positive area (a contact of
    :mod:`trisplit.engine3d.contacts3`; edge or corner contacts do not count)
    with a grain *of the same level*, i.e. the same volume and the same one of
    the three similarity classes (``k mod 3``), whatever its orientation. The
    stress sets the finest loaded order with ``(d/d0)**3 sigma**m >=
    ln(1/start_survival)``, i.e. ``2**-k sigma**m >= f`` as in 2D (eq. 31 with
    ``w = 3`` and the 3D size convention). As in 2D the two halves of a split
    are equal neighbours (they share the new face).

``max_level`` is the comminution limit; ``min_size`` maps to the deepest
level whose size ``d0 2**(-k/3)`` is still ``>= min_size`` (as in 2D).

Examples
--------
>>> r = PaperRule3(5.0, 5.0)
>>> round(float(r.probability(0, 4, r.start_stress())), 12)   # eq. (21)
0.02
>>> round(float(r.probability(3, 4, r.start_stress())), 6)    # half the size, 1/8 the volume
0.002522
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from trisplit.engine.breakage import PaperRule, log_load
from trisplit.engine.rules import DEFAULT_P, EpsteinRule, PalmerSandersonRule, SammisRule
from trisplit.errors import SceneError

__all__ = ["PaperRule3", "SammisRule3", "log_load3", "make_rule3", "MIN_COORD3", "RULES3"]

#: The least ``C`` of a tetrahedral grain (module docstring).
MIN_COORD3 = 4
#: The rules the 3D engine runs (module docstring).
RULES3 = ("paper", "weibull", "epstein", "palmer-sanderson", "sammis")


def log_load3(levels, coordination, sigma: float, m: float, a: float) -> np.ndarray:
    """``ln x`` of eq. (13) with ``w = 3``: ``-k ln 2 + m ln sigma - a ln(C - 3)``."""
    return log_load(levels, coordination, sigma, m, a, 3)


@dataclass(frozen=True)
class PaperRule3(PaperRule):
    """Eq. (13) with ``w = 3`` and ``C - 3``; ``max_level`` the comminution limit."""

    w: int = field(default=3, init=False)


@nb.njit(cache=True, nogil=True)
def _equal3(leaves, n_leaves, finest, level, head, nxt, oth, out):
    n = 0
    for p in range(n_leaves):
        g = leaves[p]
        k = level[g]
        if k > finest:
            continue
        e = head[g]
        while e >= 0:
            if level[oth[e]] == k:
                out[n] = p
                n += 1
                break
            e = nxt[e]
    return n


def equal_neighbours3(state, finest: int) -> np.ndarray:
    """Positions of live grains at level ``<= finest`` with a face neighbour of their level."""
    out = np.empty(state.n_leaves, np.int64)
    n = _equal3(state.leaves, state.n_leaves, np.int64(finest), state.level, state.head,
                state.nxt, state.oth, out)
    return out[:n]


@dataclass(frozen=True)
class SammisRule3(SammisRule):
    """Sammis et al. on tetrahedra: equal neighbours are face neighbours of the same level."""

    def endangered(self, state, sigma: float) -> np.ndarray:
        """Positions of loaded grains touching a grain of the same level (module docstring)."""
        return equal_neighbours3(state, self.finest_loaded(sigma))


def make_rule3(scene):
    """The 3D rule of a scene's ``[breakage] rule`` (module docstring)."""
    rule = scene.breakage.rule
    mat, lo = scene.material, scene.loading
    if rule not in RULES3:
        raise SceneError(f"breakage.rule: expected one of {list(RULES3)} when dim = 3, "
                         f"got {rule!r}")
    max_level = lo.comminution_level_in(3)  # min_size with the 3D sizes 2**(-k/3)
    p = DEFAULT_P.get(rule) if scene.breakage.p is None else scene.breakage.p
    if rule == "epstein":
        return EpsteinRule(p, mat.m, max_level)
    if rule == "palmer-sanderson":
        return PalmerSandersonRule(p, mat.m, max_level)
    if rule == "sammis":
        return SammisRule3(p, mat.m, lo.start_survival, max_level)
    return PaperRule3(mat.m, 0.0 if rule == "weibull" else mat.a, max_level)
