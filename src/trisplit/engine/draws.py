"""The per-class sampler's draws: Binomial counts, Fisher-Yates samples, heap tops.

Compiled loops over the class lists of :mod:`trisplit.engine.classes`, for
:mod:`trisplit.engine.sampler`: how many grains of each (level, C) class a
round of the paper's scheme selects (``Binomial(n_class, Pf)``, eq. 13),
which ones (a partial Fisher-Yates shuffle of the class's block: the draws,
then the swaps), and, for the quenched scheme, the grains at the top of each
class's min-heap whose strength the load reaches. The draws come from the
run's generator (numba's ``Generator`` support), so a seed fixes them.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.prefetch import prefetch

# compiled helpers for sampler.py; no public names
__all__: list[str] = []

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _class_counts(rng, pf, w, size, m_out):
    """``Binomial(n_class, Pf)`` per table class (the tail column stays 0)."""
    total = 0
    for k in range(pf.shape[0]):
        for C in range(w - 1):
            c = k * w + C
            s = size[c]
            m = 0
            if s > 0:
                p = pf[k, C]
                if p >= 1.0:
                    m = s
                elif p > 0.0:
                    m = rng.binomial(s, p)
            m_out[c] = m
            total += m
    return total


@_jit
def _draws(rng, m_in, size, rows):
    """The draws of a partial Fisher-Yates shuffle of ``m_in[c]`` members of each class.

    A row is ``(class, j, r)``: swap members ``j`` and ``r`` of the class's
    block, and member ``j`` is drawn. The draws need the classes' sizes only,
    so they are made while the last class moves of a round are still being
    made (:meth:`PerClassFresh.select`): the same numbers in the same order.
    """
    n = 0
    for c in range(m_in.shape[0]):
        m = m_in[c]
        s = size[c]
        for j in range(m):
            rows[n, 0] = c
            rows[n, 1] = j
            rows[n, 2] = j + rng.integers(0, s - j)
            n += 1


@_jit
def _swaps(rows, pool, start, slot, out):
    """Make the swaps ``rows`` (:func:`_draws`) in order; ``out`` gets the drawn grains.

    The members and their ``slot`` are asked for ahead: each is a cache miss
    in a large pool.
    """
    n = rows.shape[0]
    for k in range(n):
        if k + 16 < n:
            prefetch(pool, start[rows[k + 16, 0]] + rows[k + 16, 2])
        if k + 8 < n:
            b8 = start[rows[k + 8, 0]]
            prefetch(slot, pool[b8 + rows[k + 8, 2]])
            prefetch(slot, pool[b8 + rows[k + 8, 1]])
        b = start[rows[k, 0]]
        j = rows[k, 1]
        r = rows[k, 2]
        a = pool[b + j]
        z = pool[b + r]
        pool[b + j] = z
        pool[b + r] = a
        slot[z] = j
        slot[a] = r
        out[k] = z


@_jit
def _reached(lnx, w, key, pool, start, size, out, fill):
    """Grains whose ``ln t <= ln x[level, C]``: the top of each class's heap.

    Those form a subtree at the heap's root, found by a depth-first walk
    (a stack of heap depth); counts them, and writes them when ``fill``.
    """
    stack = np.empty(256, np.int64)
    n = 0
    for k in range(lnx.shape[0]):
        for C in range(w - 1):
            c = k * w + C
            s = size[c]
            if s == 0:
                continue
            t = lnx[k, C]
            b = start[c]
            if not key[pool[b]] <= t:
                continue
            top = 0
            stack[0] = 0
            top = 1
            while top > 0:
                top -= 1
                i = stack[top]
                if fill:
                    out[n] = pool[b + i]
                n += 1
                for j in (2 * i + 1, 2 * i + 2):
                    if j < s and key[pool[b + j]] <= t:
                        stack[top] = j
                        top += 1
    return n
