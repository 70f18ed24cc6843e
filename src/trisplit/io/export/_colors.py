"""Per-grain colour values shared by images, meshes and ``trisplit figures``.

One scale per quantity, defined here only: size is viridis on a log scale of
``d`` in mm from the smallest to the largest grain present (dark = fine,
yellow = coarse), used by ``export --format png/image-svg/glb/ply``
(:func:`color_scale`) and by the fractured-array figure
(:func:`trisplit.plots.paper.fractured_array`, through :func:`size_scale`).
"""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib import colors as mcolors

from trisplit.io.export._load import Frame

__all__ = ["SIZE_LABEL", "size_scale", "color_scale", "face_rgba"]

SIZE_LABEL = "grain size d [mm] (log scale)"


def size_scale(sizes_mm):
    """``(norm, cmap, label)`` of the shared size colour scale for these sizes (mm).

    Examples
    --------
    >>> norm, cmap, label = size_scale(np.array([0.5, 0.25]))
    >>> float(norm(0.5)), float(norm(0.25)), cmap.name
    (1.0, 0.0, 'viridis')
    """
    v = np.asarray(sizes_mm, dtype=np.float64)
    lo, hi = (float(v.min()), float(v.max())) if v.size else (1.0, 1.0)
    if lo == hi:
        lo, hi = lo / 2.0, hi * 2.0
    return mcolors.LogNorm(lo, hi), colormaps[_CMAPS["size"]], SIZE_LABEL

_CMAPS = {"size": "viridis", "coordination": "plasma", "birth": "magma"}


def color_scale(frame: Frame, color: str):
    """``(values, norm, cmap, label)`` for colouring ``frame`` by ``color``.

    Size uses a log scale (sizes halve in area per level); coordination is
    discrete, one colour per integer ``C``; birth stress is linear from 0
    (the initial grains) to the frame's stress.
    """
    cmap = colormaps[_CMAPS[color]]
    if color == "size":
        v = np.asarray(frame.cells["size_mm"], dtype=np.float64)
        norm, cmap, label = size_scale(v if v.size else np.array([frame.d0]))
        return v, norm, cmap, label
    if color == "coordination":
        v = np.asarray(frame.cells["coordination"], dtype=np.float64)
        lo, hi = (int(v.min()), int(v.max())) if v.size else (3, 3)
        bounds = np.arange(lo, hi + 2) - 0.5
        return v, mcolors.BoundaryNorm(bounds, cmap.N), cmap, "coordination number C"
    v = np.asarray(frame.cells["birth_stress"], dtype=np.float64)
    return v, mcolors.Normalize(0.0, max(float(frame.sigma), 1e-300)), cmap, \
        "birth stress sigma/sigma0 (0 = initial grain)"


def face_rgba(frame: Frame, color: str) -> np.ndarray:
    """``(n, 4)`` uint8 RGBA colours of the grains of ``frame``."""
    v, norm, cmap, _ = color_scale(frame, color)
    return (cmap(norm(v)) * 255).round().astype(np.uint8)
