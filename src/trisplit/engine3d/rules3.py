"""The breakage rules on tetrahedral grains (``[specimen] dim = 3``).

``paper``: eq. (13) with ``w = 3``,

    Ps = exp(-(d/d0)**3 (sigma/sigma0)**m / (C - 3)**a).

In 3D the minimum coordination of a grain is 4 (four faces, each touching
a grain or a wall), the counterpart of 3 for triangles, so ``C - 3`` plays
the part of the 2D ``C - 2``: an initial grain has ``(C - 3)**a = 1`` and the
start stress of eq. (21) is unchanged, ``(ln(1/0.98))**(1/m)``. With the
size convention ``(d/d0)**3 = 2**-k`` (:mod:`trisplit.engine3d.lattice3`) the
rule is :class:`~trisplit.engine.breakage.PaperRule` with ``w = 3``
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

The rules themselves are those of :mod:`trisplit.engine.rules`, built with
``w = 3`` (:class:`~trisplit.engine.rules.RuleParams`); this module holds the
one part that walks the 3D state: the equal-level face neighbours of
``sammis`` (:meth:`Grains3.equal_level_neighbours`).

Examples
--------
>>> from trisplit.engine.breakage import PaperRule
>>> r = PaperRule(5.0, 5.0, w=3)
>>> round(float(r.probability(0, 4, r.start_stress())), 12)   # eq. (21)
0.02
>>> round(float(r.probability(3, 4, r.start_stress())), 6)    # half the size, 1/8 the volume
0.002522
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["equal_neighbours3"]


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
