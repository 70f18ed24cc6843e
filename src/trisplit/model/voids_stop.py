"""The optional stop of ``[loading] stop_at_negative_e``: when e (eq. 24) falls below 0.

Eq. (24) has no floor: with a low Weibull modulus (m = 0.5) or a long
stress-free run the voids ratio goes negative, and everything from there on
describes no real packing. Every run records the first such
increment (``summary.json`` ``voids_ratio_negative_from``); a scene with
``stop_at_negative_e = true`` also stops there, with stop reason
``"voids_ratio"``.

:class:`VoidsRatioStop` follows e increment by increment with the same
arithmetic as :func:`trisplit.analysis.compression.voids_ratio` (``e0``
plus the running sum of the increments' ``de``).
"""

from __future__ import annotations

import numpy as np

from trisplit.analysis import measures as analysis

__all__ = ["VoidsRatioStop", "STOP_REASON"]

STOP_REASON = "voids_ratio"


class VoidsRatioStop:
    """Observer: :attr:`hit` turns true after the first increment with e < 0."""

    def __init__(self, scene):
        self.scene = scene
        self.total = 0.0
        self.hit = False

    def on_increment(self, state, row) -> None:
        """Add the increment's ``de`` (eqs. 20, 24)."""
        sp, ma = self.scene.specimen, self.scene.material
        surface = analysis.new_surface(np.asarray(row.level_splits)[None, :])
        de = analysis.voids_ratio(surface, np.array([row.sigma]), sp.nx * sp.ny, ma)[0] - ma.e0
        self.total += de
        self.hit = self.hit or ma.e0 + self.total < 0

    def replay(self, recorder) -> None:
        """Follow e again through a restored recorder's rows (a resumed run)."""
        self.total, self.hit = 0.0, False
        row = type("Row", (), {})()
        for row.level_splits, row.sigma in zip(recorder.level_splits, recorder.sigma):
            self.on_increment(None, row)

    def on_end(self, state, reason: str) -> None:
        """Nothing."""
