"""Fast text formatting of many numbers into a repeated template (numba).

Python's ``%`` formats about 10^6 floats a second; a text export of 10^6
grains has 6 x 10^6 coordinates. :func:`fill_template` writes fixed-point
decimals (integers scaled by ``10**dec``, trailing zeros dropped) straight
into a byte buffer, about 20x faster.
"""

from __future__ import annotations

from collections.abc import Iterator

import numba as nb
import numpy as np

__all__ = ["fill_template", "to_fixed"]

_CHUNK = 100_000
_jit = nb.njit(cache=True, nogil=True)


@_jit
def _fill(pieces, offs, values, dec, out):
    n, k = values.shape
    digits = np.empty(24, np.uint8)
    scale = 1
    for _ in range(dec):
        scale *= 10
    pos = 0
    for i in range(n):
        for j in range(k + 1):
            for b in range(offs[j], offs[j + 1]):
                out[pos] = pieces[b]
                pos += 1
            if j == k:
                break
            v = values[i, j]
            if v < 0:
                out[pos] = 45  # '-'
                pos += 1
                v = -v
            ip, fp = v // scale, v % scale
            nd = 0
            if ip == 0:
                digits[0] = 48
                nd = 1
            while ip > 0:
                digits[nd] = 48 + ip % 10
                ip //= 10
                nd += 1
            for d in range(nd - 1, -1, -1):
                out[pos] = digits[d]
                pos += 1
            if fp > 0:
                out[pos] = 46  # '.'
                pos += 1
                width = dec
                while fp % 10 == 0:
                    fp //= 10
                    width -= 1
                for d in range(width - 1, -1, -1):
                    digits[d] = 48 + fp % 10
                    fp //= 10
                for d in range(width):
                    out[pos] = digits[d]
                    pos += 1
    return pos


def to_fixed(values: np.ndarray, dec: int) -> np.ndarray:
    """Floats as int64 ``round(values * 10**dec)`` for :func:`fill_template`."""
    return np.round(np.asarray(values, dtype=np.float64) * 10.0 ** dec).astype(np.int64)


def fill_template(pieces: list[str], values: np.ndarray, dec: int = 0) -> Iterator[bytes]:
    """Bytes of ``pieces[0] v0 pieces[1] v1 ... v_{k-1} pieces[k]`` for every row of ``values``.

    ``values`` is ``(n, k)`` int64 fixed-point with ``dec`` decimals.

    Examples
    --------
    >>> b"".join(fill_template(["<", ",", ">"], np.array([[15, -2500], [0, 7]]), dec=3))
    b'<0.015,-2.5><0,0.007>'
    """
    values = np.ascontiguousarray(values, dtype=np.int64).reshape(len(values), -1)
    if values.shape[1] != len(pieces) - 1:
        raise ValueError(f"values: expected {len(pieces) - 1} per row, got {values.shape[1]}")
    raw = [p.encode() for p in pieces]
    flat = np.frombuffer(b"".join(raw), dtype=np.uint8) if any(raw) else np.zeros(0, np.uint8)
    offs = np.concatenate([[0], np.cumsum([len(r) for r in raw])]).astype(np.int64)
    per = int(offs[-1]) + values.shape[1] * 24
    for s in range(0, values.shape[0], _CHUNK):
        part = values[s:s + _CHUNK]
        out = np.empty(part.shape[0] * per, dtype=np.uint8)
        yield out[:_fill(flat, offs, part, int(dec), out)].tobytes()
