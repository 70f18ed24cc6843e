"""Exceptions raised by trisplit.

Every error a user can cause derives from :class:`TrisplitError`; its message
names what was wrong, what was expected and what was given. Only the CLI turns
these into exit codes.
"""

from __future__ import annotations

__all__ = ["TrisplitError", "SceneError", "DepthLimitError", "CapacityError", "RunDirError",
           "ExportError", "SweepError", "FitDataError", "did_you_mean"]


def did_you_mean(name: str, options) -> str:
    """`` (did you mean 'x'?)`` for the option closest to ``name``, or ``""``.

    Examples
    --------
    >>> did_you_mean("materal", ["seed", "material"])
    " (did you mean 'material'?)"
    >>> did_you_mean("zzz", ["seed"])
    ''
    """
    import difflib  # only when a name is wrong

    close = difflib.get_close_matches(name, [str(o) for o in options], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


_NONE = object()  # no value given


class TrisplitError(Exception):
    """Base class of every error trisplit raises on purpose.

    Parameters
    ----------
    message : str
        The whole message; with ``argument``, what follows ``argument=value:``.
    argument : str, optional
        The function argument (or scene key) the error is about; the message
        then begins with it, ``argument=value: message`` (``value`` given) or
        ``argument: message``.
    value : object, optional
        The value given for ``argument``, shown by its ``repr``; without an
        argument, the message begins with it (a path: ``'/x': expected ...``).
    spaced : bool
        Begin with the argument and its value apart, as a name is written
        rather than a keyword (``resume '/x': expected ...``).
    remedy : (str, str), optional
        How to get past the error, said in the library's terms and the command
        line's (``named`` uses the second), appended after a semicolon.

    Attributes
    ----------
    argument, value, detail
        The argument (None: the error names none), its value (None if not
        shown) and the message after them; :meth:`named` writes another
        name (a command-line flag) in place of the argument's.

    Examples
    --------
    >>> exc = TrisplitError("expected a snapshot label, got none", argument="at", value="Z")
    >>> str(exc)
    "at='Z': expected a snapshot label, got none"
    >>> exc.argument, exc.named("--at")
    ('at', "--at 'Z': expected a snapshot label, got none")
    """

    def __init__(self, message: str = "", *args, argument: str | None = None, value=_NONE,
                 spaced: bool = False, remedy: tuple[str, str] | None = None):
        self.argument = argument
        self.value = None if value is _NONE else value
        self.detail = message
        self.remedy = remedy
        self._shown = value is not _NONE
        self._sep = " " if spaced else "="
        text = self._text(argument, self._sep) if argument else \
            f"{self.value!r}: {message}" if self._shown else message
        super().__init__(text + (f"; {remedy[0]}" if remedy else ""), *args)

    def _text(self, name: str, sep: str) -> str:
        return f"{name}{sep}{self.value!r}: {self.detail}" if self._shown else f"{name}: {self.detail}"

    def named(self, name: str) -> str:
        """The message with ``name`` for the argument: ``--at 'Z': ...`` for ``at='Z': ...``.

        A ``remedy`` (``(library form, command-line form)``, e.g.
        ``("overwrite=True replaces it", "--overwrite replaces it")``) ends the
        message in its command-line form.
        """
        if not self.argument:
            return str(self)
        return self._text(name, " ") + (f"; {self.remedy[1]}" if self.remedy else "")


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


class FitDataError(TrisplitError, ValueError):
    """A data file for ``trisplit fit`` is unreadable or inconsistent."""
