"""Grain outlines as SVG and DXF, streamed: one closed polygon per grain.

Both writers fill a repeated text template with compiled number formatting
(:func:`trisplit.io.export._fmt.fill_template`) and stream it through
:func:`atomic_stream`, so 10^6 grains take seconds, not the minutes
``trimesh.path`` needed.

SVG: coordinates are integers in units of ``d0 / 2**E`` (``E`` the finest
level's lattice exponent, at most 24: exact down to level 46, finer
grains rounded to 3e-8 d0), with y pointing down (SVG's convention: the
specimen's bottom row is at the bottom of the picture); ``width`` and
``height`` are in mm, the specimen's longer side drawn :data:`SVG_DRAWN_MM`
long (a page's text width; the true 2.5 mm of the paper's specimen was a
9-pixel speck in a browser), the scale said in the ``<title>``. Grains
are grouped by colour (the ``color`` option, the scale of the PNG export)
and level; each group ``<g>`` has its fill and a dark stroke a twentieth of
its grains' size, so outlines stay visible at any zoom and never swamp
fine grains.

DXF: ASCII R12 (every CAD reader takes it), one closed ``POLYLINE`` per
grain on layer ``LEVEL_<k>``, coordinates in mm (``$INSUNITS`` 4) to 12
decimals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.io.export._colors import face_rgba
from trisplit.io.export._fmt import fill_template, to_fixed
from trisplit.io.export._load import Frame
from trisplit.io.export._registry import ExportOptions
from trisplit.io.files import atomic_stream

__all__ = ["write_svg_outlines", "write_dxf_outlines", "svg_scale", "SVG_DRAWN_MM"]

SVG_DRAWN_MM = 160.0  # the SVG's drawn length of the specimen's longer side, mm

_DXF_DECIMALS = 12  # mm: 1e-12 mm, below the float64 resolution of a 2.5 mm specimen


def svg_scale(levels: np.ndarray) -> int:
    """The exponent ``E``: SVG user units are ``d0 / 2**E``."""
    kmax = int(np.max(levels)) if np.size(levels) else 0
    return min(kmax // 2 + 1, 24)


def write_svg_outlines(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write ``frame``'s grains as filled, stroked SVG polygons, y down, atomically."""
    E = svg_scale(frame.cells["level"])
    if options.roi is not None:
        x0, y0, x1, y1 = options.roi
    else:
        x0, y0, x1, y1 = 0.0, 0.0, frame.nx * frame.d0, frame.ny * frame.d0
    unit = frame.d0 / 2.0 ** E
    X0, Y1 = int(np.floor(x0 / unit)), int(np.ceil(y1 / unit))
    Wu, Hu = int(np.ceil(x1 / unit)) - X0, Y1 - int(np.floor(y0 / unit))
    shift = frame.S - E
    lat = frame.lattice
    if shift >= 0:  # integer, exact (round half up below the grid)
        ix = (lat[..., 0] + (1 << shift >> 1)) >> shift if shift else lat[..., 0]
        iy = (lat[..., 1] + (1 << shift >> 1)) >> shift if shift else lat[..., 1]
    else:
        ix, iy = lat[..., 0] << -shift, lat[..., 1] << -shift
    pts = np.stack([ix - X0, Y1 - iy], axis=-1)           # y down
    rgba = face_rgba(frame, options.color)
    level = np.asarray(frame.cells["level"], dtype=np.int64)
    colour = (rgba[:, 0].astype(np.int64) << 16) | (rgba[:, 1].astype(np.int64) << 8) | rgba[:, 2]
    group = colour * 256 + level
    order = np.argsort(group, kind="stable")
    bounds = np.flatnonzero(np.diff(group[order])) + 1
    zoom = SVG_DRAWN_MM / max(x1 - x0, y1 - y0)  # the specimen's longer side at a page's width
    with atomic_stream(out) as fh:
        fh.write((f'<?xml version="1.0" encoding="UTF-8"?>\n'
                  f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" '
                  f'width="{(x1 - x0) * zoom:.6g}mm" height="{(y1 - y0) * zoom:.6g}mm" '
                  f'viewBox="0 0 {Wu} {Hu}">\n'
                  f'<title>trisplit {frame.label}: {frame.n} grains, sigma/sigma0 = {frame.sigma:.6g}; '
                  f'1 unit = d0/2^{E} = {unit:.6g} mm of the specimen, y down; drawn at {zoom:.6g}:1 '
                  f'({SVG_DRAWN_MM:g} mm for its {max(x1 - x0, y1 - y0):.6g} mm)</title>\n'
                  f'<g stroke="#1a1a1a" stroke-linejoin="round">\n').encode())
        for part in np.split(order, bounds) if order.size else []:
            k = int(level[part[0]])
            c = int(colour[part[0]])
            width = 2.0 ** (E - k / 2.0) / 60.0  # a sixtieth of the leg
            fh.write(f'<g fill="#{c:06x}" stroke-width="{width:.4g}">\n'.encode())
            for block in fill_template(['<polygon points="', ",", " ", ",", " ", ",", '"/>\n'],
                                       pts[part].reshape(-1, 6)):
                fh.write(block)
            fh.write(b"</g>\n")
        fh.write(b"</g>\n</svg>\n")
    return [Path(out)]


_DXF_HEAD = ("0\nSECTION\n2\nHEADER\n9\n$ACADVER\n1\nAC1009\n9\n$INSUNITS\n70\n4\n"
             "9\n$EXTMIN\n10\n{x0}\n20\n{y0}\n9\n$EXTMAX\n10\n{x1}\n20\n{y1}\n0\nENDSEC\n"
             "0\nSECTION\n2\nTABLES\n0\nTABLE\n2\nLAYER\n70\n{nl}\n{layers}0\nENDTAB\n0\nENDSEC\n"
             "0\nSECTION\n2\nENTITIES\n")
_DXF_LAYER = "0\nLAYER\n2\nLEVEL_{k}\n70\n0\n62\n{c}\n6\nCONTINUOUS\n"


def write_dxf_outlines(frame: Frame, out: str | Path, options: ExportOptions) -> list[Path]:
    """Write ``frame``'s grains as closed R12 polylines in mm, one layer per level, atomically."""
    level = np.asarray(frame.cells["level"], dtype=np.int64)
    v = frame.verts_mm()
    present = np.unique(level).tolist()
    layers = "".join(_DXF_LAYER.format(k=k, c=1 + k % 254) for k in present)
    lo = v.reshape(-1, 2).min(axis=0) if frame.n else np.zeros(2)
    hi = v.reshape(-1, 2).max(axis=0) if frame.n else np.zeros(2)
    order = np.argsort(level, kind="stable")
    bounds = np.flatnonzero(np.diff(level[order])) + 1
    with atomic_stream(out) as fh:
        fh.write(_DXF_HEAD.format(x0=repr(float(lo[0])), y0=repr(float(lo[1])), x1=repr(float(hi[0])),
                                  y1=repr(float(hi[1])), nl=len(present), layers=layers).encode())
        for part in np.split(order, bounds) if order.size else []:
            lay = f"LEVEL_{int(level[part[0]])}"
            head = f"0\nPOLYLINE\n8\n{lay}\n66\n1\n10\n0.0\n20\n0.0\n30\n0.0\n70\n1\n"
            vert = f"0\nVERTEX\n8\n{lay}\n10\n"
            pieces = [head + vert, "\n20\n", "\n30\n0.0\n" + vert, "\n20\n", "\n30\n0.0\n" + vert,
                      "\n20\n", f"\n30\n0.0\n0\nSEQEND\n8\n{lay}\n"]
            for block in fill_template(pieces, to_fixed(v[part].reshape(-1, 6), _DXF_DECIMALS),
                                       _DXF_DECIMALS):
                fh.write(block)
        fh.write(b"0\nENDSEC\n0\nEOF\n")
    return [Path(out)]
