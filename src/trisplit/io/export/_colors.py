"""Per-grain colour values shared by images and meshes (size, C, birth stress)."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib import colors as mcolors

from trisplit.io.export._load import Frame

__all__ = ["color_scale", "face_rgba"]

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
        lo, hi = (float(v.min()), float(v.max())) if v.size else (frame.d0, frame.d0)
        if lo == hi:
            lo, hi = lo / 2.0, hi * 2.0
        return v, mcolors.LogNorm(lo, hi), cmap, "grain size d [mm] (log scale)"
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
