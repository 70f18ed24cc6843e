"""Grain columns to integer vertices in one compiled pass (the file format's geometry).

:func:`lattice_vertices` gives exactly :func:`trisplit.engine.lattice.vertices`
(``R, P, Q`` with ``P = R + v + rot90(v)``, ``Q = R + v - rot90(v)``, paper
Fig. 4), but as one numba loop instead of a dozen numpy temporaries: at 10^7
grains 0.2 s and 48 bytes per grain instead of 4.7 s and about 200. It is a
reading of the documented columns of ``grains.npz`` and the snapshots, written
again here, so the validator does not run the engine's own code.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.errors import DepthLimitError, RunDirError

__all__ = ["lattice_vertices"]

# unit steps of the eight compass directions, counter-clockwise from east
_DX = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
_DY = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)


@nb.njit(cache=True, nogil=True)
def _fill(rx, ry, dirs, levels, S, dx, dy, out):
    for i in range(rx.size):
        k = np.int64(levels[i])
        shift = S - 1 - (k // 2)
        # numpy's left_shift gives 0 for a shift outside 0..63; so does this
        mag = (np.int64(1) << shift) if 0 <= shift < 64 else np.int64(0)
        d = np.int64(dirs[i])
        vx, vy = dx[d] * mag, dy[d] * mag
        x, y = np.int64(rx[i]), np.int64(ry[i])
        out[i, 0, 0], out[i, 0, 1] = x, y
        out[i, 1, 0], out[i, 1, 1] = x + vx - vy, y + vy + vx
        out[i, 2, 0], out[i, 2, 1] = x + vx + vy, y + vy - vx
    return out


def lattice_vertices(rx, ry, dirs, levels, S: int) -> np.ndarray:
    """``(n, 3, 2)`` int64 vertices ``R, P, Q`` of grains on the lattice of ``S``.

    Examples
    --------
    >>> lattice_vertices(np.array([8]), np.array([0]), np.array([3]), np.array([0]), 3).tolist()
    [[[8, 0], [0, 0], [8, 8]]]

    Raises
    ------
    DepthLimitError
        A level deeper than the lattice holds (``2 S - 1``), as the engine's.
    RunDirError
        A direction outside ``0..7`` or a negative level (a damaged or crafted file).
    """
    rx, ry = np.ascontiguousarray(rx), np.ascontiguousarray(ry)
    dirs, levels = np.ascontiguousarray(dirs), np.ascontiguousarray(levels)
    if not rx.shape == ry.shape == dirs.shape == levels.shape or rx.ndim != 1:
        raise ValueError(f"columns: expected four 1-D arrays of one length, got shapes "
                         f"{rx.shape}, {ry.shape}, {dirs.shape}, {levels.shape}")
    if levels.size and int(levels.max()) > 2 * S - 1:
        raise DepthLimitError(f"level {int(levels.max())} exceeds the exact lattice limit "
                              f"{2 * S - 1} (scale exponent S={S}); set a comminution limit "
                              f"([loading] max_level)")
    # the columns come from files someone may have crafted: a bad value is one line
    if dirs.size and not 0 <= int(dirs.min()) <= int(dirs.max()) <= 7:
        raise RunDirError(f"grain columns: expected directions 0..7, got "
                          f"{int(dirs.min())}..{int(dirs.max())} (a damaged or crafted file)")
    if levels.size and int(levels.min()) < 0:
        raise RunDirError(f"grain columns: expected levels >= 0, got {int(levels.min())} "
                          f"(a damaged or crafted file)")
    out = np.empty((rx.size, 3, 2), dtype=np.int64)
    return _fill(rx, ry, dirs, levels, np.int64(S), _DX, _DY, out)
