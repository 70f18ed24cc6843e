"""A finished 3D run: :class:`~trisplit.model.run.Run` with the 3D measures.

``series`` and ``summary`` have the keys of a 2D run, computed with the 3D
sizes, surface and work equation (:mod:`trisplit.analysis.measures3`);
``summary`` adds ``dim``, ``theory_D_linear`` (eq. 46) and
``theory_q`` (eq. 43 in 3D at the measured ``D``).
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis import measures3 as m3
from trisplit.model.run import Run

__all__ = ["Run3"]


class Run3(Run):
    """A 3D run (``[specimen] dim = 3``)."""

    dim = 3

    @cached_property
    def series(self) -> dict[str, np.ndarray]:
        """Per-increment columns of ``series.csv`` in 3D (area surface, eq. 20 with volumes)."""
        arr = self.recorder.arrays()
        surface = m3.new_surface3(arr["level_splits"])
        sp = self.scene.specimen
        arr["new_surface"] = surface
        arr["voids_ratio"] = m3.voids_ratio3(surface, arr["sigma"], sp.nx * sp.ny * sp.nz,
                                             self.scene.material)
        arr["uniformity"] = m3.uniformity3(arr["level_counts"]) if len(surface) else surface
        return arr

    @cached_property
    def summary(self) -> dict:
        """The content of ``summary.json`` for a 3D run."""
        s = self.series
        counts = self.state.level_counts
        fit = m3.fractal_dimension3(counts)
        deepest = int(np.flatnonzero(counts)[-1]) if counts.any() else 0
        last = lambda key, default: float(s[key][-1]) if len(s[key]) else default  # noqa: E731
        m = self.scene.material.m
        return {
            "dim": 3,
            "grains": int(self.state.n_leaves),
            "sigma": last("sigma", self.sigma_start),
            "sigma_start": self.sigma_start,
            "increments": int(len(s["increment"])),
            "splits": int(s["splits"].sum()),
            "rounds": int(s["rounds"].sum()),
            "fractal_dimension": fit.D,
            "fractal_intercept": fit.A,
            "fractal_levels": list(fit.levels),
            "fractal_r2": fit.r2,
            "compression_index": analysis.compression_index(s["sigma"], s["voids_ratio"]),
            "compression_exponent": analysis.compression_exponent(
                s["sigma"], s["voids_ratio"], every=self.scene.output.snapshot_every),
            "spacing_slope": m3.spacing_slope3(s["sigma"], s["level_counts"]),
            "voids_ratio": last("voids_ratio", self.scene.material.e0),
            "uniformity": last("uniformity", 1.0),
            "deepest_level": deepest,
            "level_counts": [int(c) for c in counts[: deepest + 1]],
            "theory_D_linear": float(m3.linear_D3(m)),
            "theory_q": float(m3.compression_exponent3_theory(fit.D, m)),
            "stop_reason": self.reason,
            "seed": self.scene.seed,
            "scene": self.scene.to_dict(),
            "lattice_scale_exponent": self.state.S,
        }

    def write(self, path: str | Path) -> Path:
        """Write the run directory (:func:`trisplit.io.rundir3.write_run3`)."""
        from trisplit.io.rundir3 import write_run3

        self.path = write_run3(self, path)
        return self.path
