"""``column[ids]`` on all cores, the rows asked for ahead.

Numpy's fancy indexing waits for each scattered row in turn; a checkpoint
gathers a column at every new split's grain (:mod:`trisplit.io.checkpoint_state`:
the counts a grain had when it split), rows scattered over the whole tree.
Asking for the rows a few iterations early (:mod:`trisplit.engine.prefetch`)
and splitting the ids between the cores makes it several times faster; the
result is numpy's, byte for byte.

Examples
--------
>>> import numpy as np
>>> col = np.arange(12, dtype=np.int32).reshape(6, 2)
>>> gather(col, np.array([5, 0, 3], np.int32)).tolist()
[[10, 11], [0, 1], [6, 7]]
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.parallel import on_all_cores
from trisplit.engine.prefetch import prefetch

__all__ = ["gather"]

_AHEAD = 16


@nb.njit(cache=True, nogil=True, parallel=True)
def _gather(col, ids, out):
    n = ids.shape[0]
    n_chunks = 64
    size = (n + n_chunks - 1) // n_chunks
    for c in nb.prange(n_chunks):
        lo = min(c * size, n)
        hi = min(lo + size, n)
        for j in range(lo, hi):
            if j + _AHEAD < hi:
                prefetch(col, ids[j + _AHEAD])
            out[j] = col[ids[j]]


def gather(column: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """``column[ids]`` (1-D or 2-D ``column``, integer ``ids`` in range: not checked)."""
    out = np.empty((ids.shape[0], *column.shape[1:]), column.dtype)
    flat = column.reshape(column.shape[0], -1) if column.ndim > 1 else column[:, None]
    on_all_cores(_gather, flat, ids, out.reshape(ids.shape[0], -1), items=ids.shape[0])
    return out
