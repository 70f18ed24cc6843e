"""The 3D recorder: the 2D :class:`~trisplit.engine.records.Recorder`, with 3D geometry in snapshots."""

from __future__ import annotations

from trisplit.engine.records import Recorder

__all__ = ["Recorder3"]


class Recorder3(Recorder):
    """Rows and snapshots as in 2D; a snapshot's geometry is :meth:`Grains3.columns`.

    The snapshot columns are ``node``, ``vertices`` (``(n, 4, 3)`` exact
    lattice integers), ``level``, ``coordination``, ``parent``, ``birth``.
    """

    def __init__(self, snapshot_every: int = 35, geometry: bool = False):
        super().__init__(snapshot_every, False)
        self.geometry3 = bool(geometry)

    def on_increment(self, state, row) -> None:
        """Keep the row (and a snapshot with 3D geometry every ``snapshot_every``)."""
        n = len(self.snapshots)
        super().on_increment(state, row)
        if self.geometry3 and len(self.snapshots) > n:
            self.snapshots[-1].geometry = state.columns()
