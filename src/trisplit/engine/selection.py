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

__all__ = ["select_fresh", "select_quenched"]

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


def _run(state, score, table, per_node):
    n = state.n_leaves
    out = np.empty(n, dtype=np.int64)
    tail = np.empty(n, dtype=np.int64)
    n_out, n_tail = _select(score, state.leaves, n, state.level, state.cnt,
                            np.ascontiguousarray(table, dtype=np.float64), per_node, out, tail)
    return out[:n_out], tail[:n_tail]


def select_fresh(state, u: np.ndarray, pf_table: np.ndarray):
    """Positions with ``u[i] <= Pf[level, C]``, and the tail positions.

    One ``u`` per live grain, in ``state.leaves`` order.
    """
    return _run(state, u, pf_table, False)


def select_quenched(state, ln_strength: np.ndarray, lnx_table: np.ndarray):
    """Positions whose ``ln t <= ln x[level, C]`` (``ln_strength`` per node)."""
    return _run(state, ln_strength, lnx_table, True)
