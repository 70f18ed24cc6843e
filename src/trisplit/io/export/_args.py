"""Checks of :func:`trisplit.io.export.export`'s arguments; errors name the argument.

Messages begin with ``arg=value:`` (or ``arg:``), never with a command-line
flag; the CLI writes its own flag in front instead
(:func:`trisplit.cli._common.as_flags`).
"""

from __future__ import annotations

import math

from trisplit.errors import ExportError

__all__ = ["check_at", "check_roi"]


def check_at(at) -> None:
    """Refuse an ``at`` that names no frame (``None`` and ``""`` mean the format's default).

    Examples
    --------
    >>> check_at("A,last")
    >>> check_at(",")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    trisplit.errors.ExportError: at=',': expected 'last', 'all', a snapshot label or ...
    """
    if at is None or at == "":
        return
    if not isinstance(at, str):
        raise ExportError(f"expected a string such as 'last', 'all' or 'A,C', "
                          f"got {type(at).__name__}", argument="at", value=at)
    if not any(w.strip() for w in at.split(",")):
        raise ExportError("expected 'last', 'all', a snapshot label or a "
                          "comma-separated list of them, got no frame name", argument="at", value=at)


def check_roi(roi) -> tuple[float, float, float, float] | None:
    """``roi`` as ``(x0, y0, x1, y1)`` in mm with ``x0 < x1``, ``y0 < y1``.

    ``roi`` is such a sequence or the text ``"x0,y0,x1,y1"``; ``None`` is no region.

    Examples
    --------
    >>> check_roi("0,0,0.5,1")
    (0.0, 0.0, 0.5, 1.0)
    >>> check_roi((0, 1, 1, 0))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    trisplit.errors.ExportError: roi=(0, 1, 1, 0): expected x0,y0,x1,y1 in mm with x0 < x1 ...
    """
    if roi is None:
        return None
    try:
        items = roi.split(",") if isinstance(roi, str) else list(roi)
        vals = tuple(float(v) for v in items)
    except (TypeError, ValueError):
        vals = ()
    if len(vals) != 4 or not all(map(math.isfinite, vals)) or vals[0] >= vals[2] or vals[1] >= vals[3]:
        raise ExportError(f"expected x0,y0,x1,y1 in mm with x0 < x1 "
                          f"and y0 < y1, got {roi!r}", argument="roi", value=roi)
    return vals  # type: ignore[return-value]
