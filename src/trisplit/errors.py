"""Exceptions raised by trisplit.

Every error a user can cause derives from :class:`TrisplitError`; its message
names what was wrong, what was expected and what was given. Only the CLI turns
these into exit codes.
"""

from __future__ import annotations

import difflib

__all__ = ["TrisplitError", "SceneError", "DepthLimitError", "CapacityError", "RunDirError",
           "ExportError", "SweepError", "did_you_mean"]


def did_you_mean(name: str, options) -> str:
    """`` (did you mean 'x'?)`` for the option closest to ``name``, or ``""``.

    Examples
    --------
    >>> did_you_mean("materal", ["seed", "material"])
    " (did you mean 'material'?)"
    >>> did_you_mean("zzz", ["seed"])
    ''
    """
    close = difflib.get_close_matches(name, [str(o) for o in options], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


class TrisplitError(Exception):
    """Base class of every error trisplit raises on purpose."""


class SceneError(TrisplitError, ValueError):
    """A scene file, a ``set`` override or a scene value is invalid."""


class DepthLimitError(TrisplitError):
    """A grain would split below what the exact integer lattice can hold."""


class CapacityError(TrisplitError, MemoryError):
    """A run would need more memory than the machine (or the scene) allows."""


class RunDirError(TrisplitError):
    """A run directory is missing, unreadable or not a trisplit run."""


class ExportError(TrisplitError):
    """An export was asked for in a form trisplit cannot write."""


class SweepError(TrisplitError, ValueError):
    """A sweep file, sweep directory or cluster is unusable."""
