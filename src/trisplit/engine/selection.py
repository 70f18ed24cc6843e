"""Which grains a round selects: compiled loops over the live grains.

Two schemes (``[loading] scheme``):

* ``"paper"`` (section 3): every grain draws a fresh ``u ~ U(0, 1)`` each
  round and is selected if ``u <= Pf``;
* ``"quenched"``: every grain draws its strength once, when it is born, as
  ``t = -ln u`` (so ``P(t < x) = 1 - exp(-x)``, the same marginal law as
  eq. 13) and breaks whenever its load ``x(d, C, sigma)`` reaches ``t``.

Both look up the rule's value per ``(level, C)`` in a table; grains whose
``C`` lies beyond the table come back as ``tail`` for the caller to decide
with the rule's exact vectorised formula.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.classes import W, _cls
from trisplit.errors import CapacityError

__all__ = ["select_fresh", "select_quenched", "track_classes"]

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _select(score, leaves, n_leaves, level, cnt, table, per_node, out, tail):
    n_out = 0
    n_tail = 0
    ncols = table.shape[1]
    for i in range(n_leaves):
        g = leaves[i]
        c = cnt[g, 0] + cnt[g, 1] + cnt[g, 2]
        s = score[g] if per_node else score[i]
        if c >= ncols:
            tail[n_tail] = i
            n_tail += 1
        elif s <= table[level[g], c]:
            out[n_out] = i
            n_out += 1
    return n_out, n_tail


@_jit
def _select_cached(score, leaves, n_leaves, leaf_class, w, table, per_node, out, tail):
    """:func:`_select` reading the classes from the cache: one pass in ``leaves`` order."""
    n_out = 0
    n_tail = 0
    for i in range(n_leaves):
        cl = leaf_class[i]
        k = cl // w
        c = cl - k * w
        s = score[leaves[i]] if per_node else score[i]
        if c == w - 1:
            tail[n_tail] = i
            n_tail += 1
        elif s <= table[k, c]:
            out[n_out] = i
            n_out += 1
    return n_out, n_tail


@_jit
def _fill_classes(leaves, n_leaves, level, cnt, w, leaf_class, leaf_pos):
    for i in range(n_leaves):
        g = leaves[i]
        leaf_class[i] = _cls(g, level, cnt, w)
        leaf_pos[g] = i


def track_classes(state) -> bool:
    """Keep each live grain's (level, C) class in ``leaves`` order from now on.

    The per-grain sampler's round then reads one small array in order
    instead of each grain's level and counts at random places in the node
    columns (the selections are the same). Derived from the columns, never
    saved; :func:`trisplit.engine.contacts.apply_splits` keeps it, with each
    grain's place in ``leaves`` in the state's ``slot`` field. Returns
    False, keeping nothing, if the cache (2 bytes per grain) does not fit
    the memory budget or the state's split kernel keeps no such cache.
    """
    if not state.KEEPS_CLASS_CACHE:
        return False
    wide = state.level_counts.size * W >= np.iinfo(np.int16).max
    try:
        if "leaf_class" not in state.leaf_aux:
            state.add_leaf_aux("leaf_class", np.int32 if wide else np.int16)
    except CapacityError:
        return False
    _fill_classes(state.leaves, state.n_leaves, state.level, state.cnt, W,
                  state.leaf_aux["leaf_class"], state.slot)
    return True


def _run(state, score, table, per_node):
    n = state.n_leaves
    out = np.empty(n, dtype=np.int64)
    tail = np.empty(n, dtype=np.int64)
    table = np.ascontiguousarray(table, dtype=np.float64)
    if "leaf_class" in state.leaf_aux and table.shape[1] == W - 1:
        n_out, n_tail = _select_cached(score, state.leaves, n, state.leaf_aux["leaf_class"], W,
                                       table, per_node, out, tail)
    else:
        n_out, n_tail = _select(score, state.leaves, n, state.level, state.cnt,
                                table, per_node, out, tail)
    return out[:n_out], tail[:n_tail]


def select_fresh(state, u: np.ndarray, pf_table: np.ndarray):
    """Positions with ``u[i] <= Pf[level, C]``, and the tail positions.

    One ``u`` per live grain, in ``state.leaves`` order.
    """
    return _run(state, u, pf_table, False)


def select_quenched(state, ln_strength: np.ndarray, lnx_table: np.ndarray):
    """Positions whose ``ln t <= ln x[level, C]`` (``ln_strength`` per node)."""
    return _run(state, ln_strength, lnx_table, True)
