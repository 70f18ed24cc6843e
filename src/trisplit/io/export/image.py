"""Pictures of the fractured array (paper Fig. 7): PNG and SVG with a colour bar.

Grains are coloured by size (log scale), coordination number or birth
stress. Drawing stays fast and readable at 10^6 grains because grains
smaller than :data:`FINE_PIXELS` pixels are not drawn as polygons: their
area-weighted colours are summed into a raster (one ``numpy.bincount`` per
channel, a box filter) shown with one ``imshow``; the larger grains go into
a single :class:`~matplotlib.collections.PolyCollection` with thin outlines,
rasterized in SVG when there are more than :data:`SVG_VECTOR_MAX` of them.
A region of interest (``roi``, mm) sets the axes to it; the frame passed
in already holds only the grains meeting it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from trisplit.io.export._colors import color_scale
from trisplit.io.export._load import LENGTH_UNIT, Frame
from trisplit.io.export._registry import ExportOptions, register_format
from trisplit.io.files import atomic_write

__all__ = ["FINE_PIXELS", "SVG_VECTOR_MAX", "render", "write_png", "write_svg"]

FINE_PIXELS = 2.0        # grains with legs below this many pixels are rasterized in bulk
SVG_VECTOR_MAX = 50_000  # more polygons than this are rasterized inside an SVG
_MARGIN = {"left": 80, "right": 120, "bottom": 60, "top": 46}  # pixels
_DPI = 100


def _splat(verts, rgba, size, x0, y0, px, nxp, nyp) -> np.ndarray:
    """Area-weighted mean colour of sub-pixel grains per pixel.

    Opaque where any fall; larger grains drawn on top cover the rest of a
    shared pixel.
    """
    c = verts.mean(axis=1)
    ix = np.floor((c[:, 0] - x0) / px).astype(np.int64)
    iy = np.floor((c[:, 1] - y0) / px).astype(np.int64)
    ok = (ix >= 0) & (ix < nxp) & (iy >= 0) & (iy < nyp)
    flat = iy[ok] * nxp + ix[ok]
    w = 0.5 * size[ok] ** 2
    area = np.bincount(flat, weights=w, minlength=nxp * nyp)
    img = np.zeros((nxp * nyp, 4))
    for ch in range(3):
        img[:, ch] = np.bincount(flat, weights=w * rgba[ok, ch], minlength=nxp * nyp)
    has = area > 0
    img[has, :3] /= area[has, None]
    img[:, 3] = has
    return img.reshape(nyp, nxp, 4)


def _fill_gaps(img: np.ndarray, inside: np.ndarray, passes: int = 3) -> np.ndarray:
    """Give empty pixels inside the specimen the mean colour of their filled 4-neighbours.

    Grains of one or two pixels may leave a pixel with no centroid. Pixels
    under larger grains are covered by their polygons.
    """
    for _ in range(passes):
        has = img[..., 3] > 0
        todo = ~has & inside
        if not todo.any():
            break
        acc = np.zeros(img.shape[:2] + (3,))
        cnt = np.zeros(img.shape[:2])
        for axis, step in ((0, 1), (0, -1), (1, 1), (1, -1)):
            acc += np.roll(img[..., :3] * has[..., None], step, axis=axis)
            cnt += np.roll(has, step, axis=axis)
        fill = todo & (cnt > 0)
        img[fill, :3] = acc[fill] / cnt[fill, None]
        img[fill, 3] = 1.0
    return img


def render(frame: Frame, options: ExportOptions, fmt: str = "png") -> bytes:
    """The picture of ``frame`` as PNG or SVG bytes."""
    if options.roi is not None:
        x0, y0, x1, y1 = options.roi
    else:
        x0, y0, x1, y1 = 0.0, 0.0, frame.nx * frame.d0, frame.ny * frame.d0
    ax_w = options.width - _MARGIN["left"] - _MARGIN["right"]
    ax_h = max(16, int(round(ax_w * (y1 - y0) / (x1 - x0))))
    W, H = options.width, ax_h + _MARGIN["bottom"] + _MARGIN["top"]
    fig = Figure(figsize=(W / _DPI, H / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((_MARGIN["left"] / W, _MARGIN["bottom"] / H, ax_w / W, ax_h / H))
    cax = fig.add_axes(((_MARGIN["left"] + ax_w + 16) / W, _MARGIN["bottom"] / H, 18 / W, ax_h / H))
    values, norm, cmap, label = color_scale(frame, options.color)
    rgba = cmap(norm(values)) if values.size else np.zeros((0, 4))
    verts = frame.verts_mm()
    size = np.asarray(frame.cells["size_mm"], dtype=np.float64)
    px = (x1 - x0) / ax_w
    fine = size < FINE_PIXELS * px
    if fine.any():
        img = _splat(verts[fine], rgba[fine], size[fine], x0, y0, px, ax_w, ax_h)
        cx = x0 + (np.arange(ax_w) + 0.5) * px
        cy = y0 + (np.arange(ax_h) + 0.5) * px
        inside = ((cy >= 0) & (cy <= frame.ny * frame.d0))[:, None] & \
            ((cx >= 0) & (cx <= frame.nx * frame.d0))[None, :]
        img = _fill_gaps(img, inside)
        ax.imshow(img, extent=(x0, x0 + ax_w * px, y0, y0 + ax_h * px), origin="lower",
                  interpolation="nearest", zorder=1)
    coarse = ~fine
    n_coarse = int(coarse.sum())
    if n_coarse:
        line = 0.6 if n_coarse < 2000 else 0.25
        coll = PolyCollection(verts[coarse], facecolors=rgba[coarse], edgecolors="0.1",
                              linewidths=line, zorder=2)
        if fmt == "svg" and n_coarse > SVG_VECTOR_MAX:
            coll.set_rasterized(True)
        ax.add_collection(coll)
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
    meta = {"Date": None} if fmt == "svg" else {}
    fig.savefig(buf, format=fmt, dpi=_DPI, metadata=meta)
    return buf.getvalue()


def write_png(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write the picture of ``frame`` as a PNG at ``out``, atomically."""
    return [atomic_write(out, render(frame, options, "png"))]


def write_svg(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write the picture of ``frame`` as an SVG at ``out``, atomically."""
    return [atomic_write(out, render(frame, options, "svg"))]


register_format("png", [".png"], write_png, description="image coloured by the color option, colour bar")
register_format("image-svg", [".svg"], write_svg, description="the same image as SVG",
                stem="crushing-image")
