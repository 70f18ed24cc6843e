"""Pictures of the fractured array (paper Fig. 7): PNG and SVG with a colour bar.

Grains are coloured by size (log scale), coordination number or birth
stress, on the scales of :mod:`trisplit.io.export._colors` (the size scale
is the one ``trisplit figures`` uses). The grains are rasterised directly,
one compiled pass (:func:`trisplit.io.export.raster.rasterize`: pixel-centre
fill, area-weighted splats of sub-pixel grains, outlines on large grains),
and matplotlib adds only the axes, the title and the colour bar around one
``imshow``: O(n + pixels). An SVG of at most :data:`SVG_VECTOR_MAX` grains
draws them as vector polygons instead. A region of interest (``roi``, mm)
sets the axes to it; the frame passed in already holds only the grains
meeting it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from trisplit.io.export._colors import color_table
from trisplit.io.export._load import LENGTH_UNIT, Frame
from trisplit.io.export._registry import ExportOptions
from trisplit.io.export.raster import blit, rasterize
from trisplit.io.files import atomic_write

__all__ = ["SVG_VECTOR_MAX", "render", "write_png", "write_svg"]

SVG_VECTOR_MAX = 50_000  # an SVG of more grains than this embeds them as one raster
_MARGIN = {"left": 80, "right": 120, "bottom": 60, "top": 46}  # pixels
_DPI = 100


# bytes a picture holds per pixel while it is drawn: the float RGBA raster (32), Agg's
# page and its copy (8), masks and the encoder's rows
_BYTES_PER_PIXEL = 48


def _check_memory(width: int, height: int) -> None:
    """Refuse a picture whose pixels would not fit the memory guard, before drawing it."""
    from trisplit.io.files import guard_bytes

    need, guard = _BYTES_PER_PIXEL * width * height, guard_bytes()
    if guard is not None and need > guard:
        from trisplit.errors import CapacityError

        raise CapacityError(f"expected a picture that fits the memory guard ({guard / 1e9:.3g} GB, "
                            f"TRISPLIT_MAX_MEMORY_GB or MemAvailable), got {width} x {height} "
                            f"pixels, about {need / 1e9:.3g} GB to draw; a smaller width or an "
                            f"roi", argument="width", value=width)


def render(frame: Frame, options: ExportOptions, fmt: str = "png") -> bytes:
    """The picture of ``frame`` as PNG or SVG bytes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    if options.roi is not None:
        x0, y0, x1, y1 = options.roi
    else:
        x0, y0, x1, y1 = 0.0, 0.0, frame.nx * frame.d0, frame.ny * frame.d0
    ax_w = options.width - _MARGIN["left"] - _MARGIN["right"]
    ax_h = max(16, int(round(ax_w * (y1 - y0) / (x1 - x0))))
    W, H = options.width, ax_h + _MARGIN["bottom"] + _MARGIN["top"]
    _check_memory(W, H)
    fig = Figure(figsize=(W / _DPI, H / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((_MARGIN["left"] / W, _MARGIN["bottom"] / H, ax_w / W, ax_h / H))
    cax = fig.add_axes(((_MARGIN["left"] + ax_w + 16) / W, _MARGIN["bottom"] / H, 18 / W, ax_h / H))
    # one colour per value present (level, C or birth stress), not per grain
    index, table, norm, cmap, label = color_table(frame, options.color)
    px = (x1 - x0) / ax_w
    img = None
    if fmt == "svg" and frame.n <= SVG_VECTOR_MAX:
        line = 0.6 if frame.n < 2000 else 0.25
        ax.add_collection(PolyCollection(frame.verts_mm(), facecolors=table[index], edgecolors="0.1",
                                         linewidths=line))
    elif frame.n:  # straight from the integer lattice: no float copy of the vertices
        img = rasterize(frame.lattice, table, (x0, y0, x1, y1), ax_w, ax_h,
                        (frame.nx * frame.d0, frame.ny * frame.d0), index=index, S=frame.S,
                        d0=frame.d0)
    if img is not None and fmt == "svg":  # a PNG gets the pixels directly, below
        # row 0 is the top; the raster may pass y1 by under a pixel (rounded axes height)
        # "none": Agg draws the pixels as they are, no resampling
        ax.imshow(img, extent=(x0, x0 + ax_w * px, y0, y0 + ax_h * px), origin="upper",
                  interpolation="none")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [{LENGTH_UNIT}]")
    ax.set_ylabel(f"y [{LENGTH_UNIT}]")
    where = "" if options.roi is None else "  (region of interest)"
    ax.set_title(f"{frame.label}: sigma/sigma0 = {frame.sigma:.4g}, increment {frame.increment}, "
                 f"{frame.n} grains{where}", fontsize=10)
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, label=label)
    if options.color == "coordination":
        bar.locator = MaxNLocator(nbins=12, integer=True)
        bar.update_ticks()
    buf = io.BytesIO()
    if fmt == "svg":
        fig.savefig(buf, format=fmt, dpi=_DPI, metadata={"Date": None})
        return buf.getvalue()
    # PNG: matplotlib draws the frame, axes and colour bar; the grains' pixels
    # go straight into its buffer under the axes (no resampling), PIL encodes
    from PIL import Image

    canvas = fig.canvas
    canvas.draw()
    page = np.asarray(canvas.buffer_rgba()).copy()
    if img is not None:
        blit(img, page, _MARGIN["top"], _MARGIN["left"])
    Image.fromarray(page, "RGBA").save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def write_png(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write the picture of ``frame`` as a PNG at ``out``, atomically."""
    return [atomic_write(out, render(frame, options, "png"))]


def write_svg(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write the picture of ``frame`` as an SVG at ``out``, atomically."""
    return [atomic_write(out, render(frame, options, "svg"))]
