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
        fit = m3.fractal_dimension3(self.state.level_counts)
        m = self.scene.material.m
        theory = {"theory_D_linear": float(m3.linear_D3(m)),
                  "theory_q": float(m3.compression_exponent3_theory(fit.D, m))}
        return {"dim": 3, **self._summary_of(fit, m3.spacing_slope3(s["sigma"], s["level_counts"]),
                                             theory)}

    def write(self, path: str | Path) -> Path:
        """Write the run directory (:func:`trisplit.io.rundir3.write_run3`)."""
        from trisplit.io.rundir3 import write_run3

        self.path = write_run3(self, path)
        return self.path
