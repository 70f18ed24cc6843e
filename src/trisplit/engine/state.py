"""What the loop, the records and the writers ask of a grain state, in either dimension.

:class:`~trisplit.engine.grains.Grains` (triangles) and
:class:`~trisplit.engine3d.grains3.Grains3` (tetrahedra) keep every grain ever
made as numpy columns (``level``, ``child``, ``parent``, ``birth``, ``cnt``
with ``C = cnt.sum(axis=1)``, the live list ``leaves[:n_leaves]``, the
per-level ``level_counts`` and ``level_splits``, the scheme's ``extra``
columns) and share the views below. ``C`` is ``cnt.sum(axis=1)`` in both, but the
three columns of ``cnt`` are each engine's own bookkeeping: bodies touched
along each of a triangle's three sides in 2D (so a side on a wall counts 1),
``(grain neighbours, walls touched, 0)`` in 3D; only their sum is read above
the engine. Each adds its geometry (``vertices``),
:meth:`GrainState.grain_columns` (a snapshot's columns), ``columns`` (what
``grains.npz`` keeps), ``specimen_record`` and
``equal_level_neighbours`` (the ``sammis`` rule's walk).
"""

from __future__ import annotations

import numpy as np

__all__ = ["GrainState"]


class GrainState:
    """The views every grain state has (module docstring)."""

    #: Bytes per grain of :meth:`grain_columns` (what a snapshot with geometry holds).
    GRAIN_COLUMN_BYTES: int = 0
    #: Whether the split kernels keep the per-grain class cache
    #: (:func:`~trisplit.engine.selection.track_classes`); without it the loop reads each
    #: grain's level and C.
    KEEPS_CLASS_CACHE: bool = False

    # -- the live-grain list: kept, or detached to a sampler that keeps its own lists --
    @property
    def leaves(self) -> np.ndarray:
        """Node ids of the live grains in draw order (``[:n_leaves]``).

        A sampler that keeps its own lists (:mod:`trisplit.engine.classes`)
        detaches this array (:meth:`detach_leaves`); it is then rebuilt from
        the sampler when read.
        """
        if self._leaves is None:
            self._leaves = self._leaf_source()
        return self._leaves

    @leaves.setter
    def leaves(self, value: np.ndarray) -> None:
        self._leaves = value

    def detach_leaves(self, source) -> None:
        """Stop keeping :attr:`leaves`; ``source()`` rebuilds it (int32, ``n_leaves`` long)."""
        self._leaf_source = source
        self._leaves = None

    def leaves_changed(self) -> None:
        """Forget a rebuilt detached :attr:`leaves` (the sampler's lists changed)."""
        if self._leaf_source is not None:
            self._leaves = None

    def leaf_ids(self) -> np.ndarray:
        """Node ids of the live grains, in draw order."""
        return self.leaves[: self.n_leaves]

    @property
    def leaves_kept(self) -> bool:
        """Whether :attr:`leaves` is the split order's (not detached by a sampler's lists)."""
        return self._leaf_source is None

    @property
    def leaves_pending_bytes(self) -> int:
        """Bytes reading :attr:`leaves` allocates now (detached and not yet rebuilt: 4 a grain)."""
        return 0 if self._leaves is not None else 4 * self.n_leaves

    def levels(self) -> np.ndarray:
        """Level ``k`` of each live grain, in draw order."""
        return self.level[self.leaf_ids()]

    def coordination(self) -> np.ndarray:
        """Coordination number ``C`` of each live grain: grains and walls touched."""
        return self.cnt[self.leaf_ids()].sum(axis=1)

    def grain_columns(self) -> dict[str, np.ndarray]:
        """The live grains' columns, enough to rebuild each grain (a snapshot's)."""
        raise NotImplementedError
