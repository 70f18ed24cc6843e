"""The state of a 3D run: every tetrahedron ever made, as numpy columns, plus contact lists.

Nodes of the split tree are ``0 .. n_nodes-1``; the initial grains are
nodes ``0 .. 6 nx ny nz - 1`` (:mod:`trisplit.engine3d.specimen3`) and the two
children of a split are appended together. ``leaves[:n_leaves]`` lists the
live grains in draw order (a split puts its first child in the parent's
slot and appends the second), as in the 2D :class:`~trisplit.engine.grains.Grains`,
whose interface the loop and the selection kernels use (``leaves``,
``level``, ``cnt``, ``level_counts``, ``extra``, ``add_column``).

Columns (bytes per node): ``V`` 4 x 3 int32 vertices (48: every coordinate
is below ``2**29``, :mod:`~trisplit.engine3d.lattice3`; the kernels compute
in int64), the face normals ``pcode`` 4 x int8 (the offsets are computed),
``child, parent`` int32 and ``level`` int8 in one 64-byte record (``_HOT``),
``birth``, ``head`` int32, ``cnt`` 3 x int32: 84 bytes per node; the contact
pool holds two entries (``nxt, oth, twin``, int32, 12 bytes each) per
contact, the freed ones linked through ``nxt``.
"""

from __future__ import annotations

import numpy as np

from trisplit.engine.memory import Budget
from trisplit.engine.state import GrainState
from trisplit.engine3d.contacts3 import build_contacts
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.errors import CapacityError

__all__ = ["Grains3", "BYTES_PER_NODE3"]

# What a split reads of a neighbour (its vertices and face normals) and a walk up or down
# the tree reads, side by side in one 64-byte record aligned to a cache line: a
# neighbour costs one cache miss, not one per column. ``state.V`` etc. are views of it.
_HOT = np.dtype({"names": ["V", "pcode", "child", "parent", "level"],
                 "formats": [("<i4", (4, 3)), ("i1", (4,)), "<i4", "<i4", "i1"],
                 "offsets": [0, 48, 52, 56, 60], "itemsize": 64})
_NODE = {"birth": np.int32, "head": np.int32}
BYTES_PER_NODE3 = _HOT.itemsize + 12 + sum(np.dtype(t).itemsize for t in _NODE.values())
_BYTES_PER_ENTRY = 12
# list entries are int32 too
_MAX_ENTRIES = np.iinfo(np.int32).max
_MAX_NODES = np.iinfo(np.int32).max - 2


def _aligned(n: int) -> np.ndarray:
    """``n`` empty records, the first at a 64-byte boundary (so each is one cache line)."""
    raw = np.empty((n + 1) * _HOT.itemsize, np.uint8)
    skip = -raw.ctypes.data % _HOT.itemsize
    return raw[skip : skip + n * _HOT.itemsize].view(_HOT)


class Grains3(GrainState):
    """Columns of the 3D split tree, the live-grain list and the contact lists.

    Examples
    --------
    >>> g = Grains3(Specimen3(2, 2, 2))
    >>> g.n_leaves, sorted(set(g.coordination().tolist()))
    (48, [4])
    """

    dim = 3

    def __init__(self, specimen: Specimen3, capacity: int | None = None,
                 budget: Budget | None = None):
        self.specimen = specimen
        self.S = specimen.S
        self.budget = budget if budget is not None else Budget()
        self.extra: dict[str, np.ndarray] = {}
        self.aux: dict[str, np.ndarray] = {}       # always empty (KEEPS_CLASS_CACHE)
        self.leaf_aux: dict[str, np.ndarray] = {}
        self.memo: dict = {}  # small derived facts a rule caches between rounds (never saved)
        self.side_bytes = 0  # bytes held outside the columns (the per-class sampler's lists)
        self._leaf_source = None
        self._slot = None
        self.increment, self.round = 1, 0
        n0 = specimen.n_grains
        cap = max(n0, min(int(capacity or 0), _MAX_NODES // 2))
        self._check(2 * cap, 8 * cap)
        self._alloc(2 * cap)
        self.leaves = np.empty(cap, np.int32)
        self.V[:n0] = specimen.roots()
        self.level[:n0] = 0
        self.child[:n0] = -1
        self.parent[:n0] = -1
        self.birth[:n0] = 0
        self.head[:n0] = -1
        self.leaves[:n0] = np.arange(n0, dtype=np.int32)
        self.n_nodes = self.n_leaves = n0
        self._alloc_pool(max(64, 16 * cap))
        build_contacts(self)
        self.level_counts = np.zeros(specimen.max_level + 2, np.int64)
        self.level_counts[0] = n0
        self.level_splits = np.zeros_like(self.level_counts)

    # -- storage ---------------------------------------------------------
    def _alloc(self, n: int) -> None:
        self._bind(_aligned(n))
        self.cnt = np.zeros((n, 3), np.int32)
        for name, dtype in _NODE.items():
            setattr(self, name, np.empty(n, dtype))

    def _bind(self, hot: np.ndarray) -> None:
        """Hold the record array and expose its fields as columns."""
        self._hot = hot
        for name in _HOT.names:
            setattr(self, name, hot[name])

    def _alloc_pool(self, n: int) -> None:
        self.nxt = np.empty(n, np.int32)
        self.oth = np.empty(n, np.int32)
        self.twin = np.empty(n, np.int32)
        self.ptr = np.array([0, -1], np.int64)  # next unused entry, last entry freed (-1: none)

    @property
    def node_capacity(self) -> int:
        """Nodes the columns hold before they must grow."""
        return self.V.shape[0]

    def _check(self, nodes: int, entries: int) -> None:
        per_node = BYTES_PER_NODE3 + sum(a.dtype.itemsize for a in self.extra.values())
        per_node += 0 if self._slot is None else 4
        need = nodes * per_node + entries * _BYTES_PER_ENTRY + nodes * 2 + self.side_bytes
        if not self.budget.fits(need):
            limit, why = self.budget.limit()
            raise CapacityError(
                f"memory: expected the 3D grain state to fit in {limit / 1e9:.3g} GB ({why}), "
                f"got a projected {need / 1e9:.3g} GB for {nodes} tree nodes; stop earlier "
                f"([loading] max_grains or sigma_max) or allow more ({self.budget.more})")

    def reserve(self, n_splits: int, n_entries: int = 0) -> None:
        """Room for ``n_splits`` more splits taking up to ``n_entries`` new list entries."""
        need_nodes = self.n_nodes + 2 * n_splits
        if need_nodes > _MAX_NODES:
            raise CapacityError(f"a run can hold at most {_MAX_NODES // 2} grains (int32 "
                                f"node ids); this round would make {self.n_leaves + n_splits}")
        need_entries = int(self.ptr[0]) + n_entries  # ignoring the free list: an upper bound
        if need_entries > _MAX_ENTRIES:
            raise CapacityError(f"a 3D run can hold at most {_MAX_ENTRIES} contact list entries "
                                f"(int32); this round could need {need_entries}")
        if need_nodes > self.node_capacity:
            new = max(need_nodes, int(self.node_capacity * 1.5))
            self._check(new, max(need_entries, self.nxt.shape[0]))
            n = self.n_nodes
            hot = _aligned(new)
            hot[:n] = self._hot[:n]
            self._bind(hot)
            for name in ("cnt", *_NODE):
                old = getattr(self, name)
                grown = np.empty((new, *old.shape[1:]), old.dtype)
                grown[:n] = old[:n]
                setattr(self, name, grown)
            for name, old in self.extra.items():
                grown = np.empty(new, old.dtype)
                grown[:n] = old[:n]
                self.extra[name] = grown
            if self._slot is not None:
                grown = np.empty(new, np.int32)
                grown[:n] = self._slot[:n]
                self._slot = grown
        if self._leaf_source is not None:
            self._leaves = None  # detached: rebuilt from the sampler on demand
        elif self.n_leaves + n_splits > self.leaves.shape[0]:
            grown = np.empty(max(self.n_leaves + n_splits, int(self.leaves.shape[0] * 1.5)),
                             np.int32)
            grown[: self.n_leaves] = self.leaves[: self.n_leaves]
            self.leaves = grown
        if need_entries > self.nxt.shape[0]:
            new = min(max(need_entries, int(self.nxt.shape[0] * 1.5)), _MAX_ENTRIES)
            self._check(self.node_capacity, new)
            used = int(self.ptr[0])
            for name in ("nxt", "oth", "twin"):
                old = getattr(self, name)
                grown = np.empty(new, old.dtype)
                grown[:used] = old[:used]
                setattr(self, name, grown)

    def add_column(self, name: str, dtype) -> np.ndarray:
        """A per-node column only some schemes need (quenched strengths)."""
        self.extra[name] = np.empty(self.node_capacity, dtype=dtype)
        return self.extra[name]

    @property
    def nbytes(self) -> int:
        """Bytes held by the state's arrays (capacity included)."""
        names = ("_hot", "cnt", *_NODE, "nxt", "oth", "twin")
        held = sum(getattr(self, n).nbytes for n in names) + sum(a.nbytes for a in self.extra.values())
        held += 0 if self._leaves is None else self._leaves.nbytes
        return held + (0 if self._slot is None else self._slot.nbytes) + self.side_bytes

    @property
    def slot(self) -> np.ndarray:
        """Each live grain's place in its class block: the per-class sampler's field (never saved).

        Allocated on first use (the per-grain sampler has none), then grown with the columns.
        """
        if self._slot is None:
            self._slot = np.empty(0, np.int32)  # counted in the projection
            try:
                self._check(self.node_capacity, self.nxt.shape[0])
            except CapacityError:
                self._slot = None
                raise
            self._slot = np.empty(self.node_capacity, np.int32)
        return self._slot

    def split_order(self, sel: np.ndarray) -> np.ndarray:
        """The per-class sampler's split order (:func:`~.classes3.split_order`)."""
        from trisplit.engine3d.classes3 import split_order

        return split_order(self, sel)

    def class_chunks(self, sel, increment, sizes, buffer):
        """The per-class sampler's splits and class moves (:func:`~.classes3.class_chunks`)."""
        from trisplit.engine3d.classes3 import class_chunks

        return class_chunks(self, sel, increment, sizes, buffer)

    # -- views of the live grains ---------------------------------------
    def vertices(self, ids: np.ndarray | None = None) -> np.ndarray:
        """Exact lattice vertices of grains ``ids`` (default: live), ``(n, 4, 3)`` int64."""
        ids = self.leaf_ids() if ids is None else np.asarray(ids)
        return self.V[ids].astype(np.int64)

    def vertices_float(self, d0: float = 1.0, ids: np.ndarray | None = None) -> np.ndarray:
        """Vertices in length units (``d0`` per cube side)."""
        return self.vertices(ids).astype(np.float64) * (d0 / float(1 << self.S))

    GRAIN_COLUMN_BYTES = 4 + 96 + 1 + 4 + 4 + 4
    KEEPS_CLASS_CACHE = False  # the 3D split kernel keeps no class cache

    def columns(self) -> dict[str, np.ndarray]:
        """The live grains' columns: what ``grains.npz`` keeps of a 3D state."""
        return self.grain_columns()

    def split(self, positions: np.ndarray, increment: int) -> None:
        """Split the live grains at ``positions`` of ``leaves`` (:func:`~.split3.split_batch`)."""
        from trisplit.engine3d.split3 import split_batch

        split_batch(self, positions, increment)

    def neighbours(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grains touching live grains ``nodes``: ``(g, h)`` node-id pairs, walls left out."""
        from trisplit.engine3d.contacts3 import neighbour_pairs

        return neighbour_pairs(self, nodes)

    def equal_level_neighbours(self, finest: int) -> np.ndarray:
        """Positions of live grains at level ``<= finest`` with a face neighbour of their level."""
        from trisplit.engine3d.rules3 import equal_neighbours3

        return equal_neighbours3(self, finest)

    def specimen_record(self) -> np.ndarray:
        """``[nx, ny, nz, S]``: the specimen as ``grains.npz`` keeps it."""
        sp = self.specimen
        return np.array([sp.nx, sp.ny, sp.nz, self.S], np.int64)

    def grain_columns(self) -> dict[str, np.ndarray]:
        """The live grains' columns (what snapshots keep)."""
        ids = self.leaf_ids()
        return {"node": ids.copy(), "vertices": self.vertices(ids), "level": self.level[ids],
                "coordination": self.coordination().astype(np.int32),
                "parent": self.parent[ids], "birth": self.birth[ids]}
