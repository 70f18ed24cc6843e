"""The export format registry: one entry per format, added by its own module.

A format module ends with one call, as meshio's do::

    register_format("vtu", [".vtu", ".pvd"], write_vtu, at="all", multi=True)

``writer(frames, out, options)`` (``multi=True``: all frames at once) or
``writer(frame, out, options)`` writes files and returns their paths.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from trisplit.errors import ExportError

__all__ = ["Format", "ExportOptions", "register_format", "formats", "get_format", "COLORS"]

COLORS = ("size", "coordination", "birth")


@dataclass(frozen=True)
class ExportOptions:
    """What every writer may look at besides the frames.

    ``color`` picks the per-grain value images and meshes are coloured by;
    ``flat`` makes trimesh exports one flat triangle per grain instead of a
    prism; ``width`` is the image size in pixels (PNG) or the figure width
    basis (SVG); ``roi`` (mm) is the region the frames were cut to;
    ``conforming`` makes VTU cells polygons carrying every boundary vertex.
    """

    color: str = "size"
    flat: bool = False
    width: int = 1600
    roi: tuple[float, float, float, float] | None = None
    conforming: bool = False

    def __post_init__(self):
        if self.color not in COLORS:
            raise ExportError(f"color={self.color!r}: expected one of {list(COLORS)}, "
                              f"got {self.color!r}")
        if not isinstance(self.width, int) or not 320 <= self.width <= 20000:
            raise ExportError(f"width: expected an integer in 320..20000, got {self.width!r}")


@dataclass(frozen=True)
class Format:
    name: str
    extensions: tuple[str, ...]
    writer: Callable
    at: str = "last"
    multi: bool = False
    description: str = ""
    stem: str = "crushing"


_FORMATS: dict[str, Format] = {}


def register_format(name: str, extensions: list[str], writer: Callable, at: str = "last",
                    multi: bool = False, description: str = "", stem: str = "crushing") -> None:
    """Add a format to the registry.

    ``name`` is what ``export(fmt=...)`` and ``trisplit export --format`` take;
    ``extensions`` the file extensions (the first is the default; ``multi``
    formats default to the last), ``at`` the default frames, ``stem`` the
    default file name under ``RUN_DIR/export/``.
    """
    _FORMATS[name] = Format(name, tuple(extensions), writer, at, multi, description, stem)


def formats() -> dict[str, Format]:
    """Registered formats by name, in registration order."""
    return dict(_FORMATS)


def get_format(name: str | None, out: str | Path | None = None) -> Format:
    """The format named ``name``, or the one whose extension ``out`` has."""
    if name is None:
        if out is None:
            raise ExportError("fmt: expected a format name, or an out path with a known "
                              f"extension; got neither; formats: {sorted(_FORMATS)}")
        ext = "".join(Path(out).suffixes[-1:]).lower()
        for fmt in _FORMATS.values():
            if ext in fmt.extensions:
                return fmt
        raise ExportError(f"out={str(out)!r}: expected an extension of one of "
                          f"{sorted(e for f in _FORMATS.values() for e in f.extensions)}, got {ext!r}")
    if name not in _FORMATS:
        raise ExportError(f"unknown format {name!r}: pick one of {sorted(_FORMATS)}")
    return _FORMATS[name]
