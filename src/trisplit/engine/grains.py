"""The state of a crushing run: every grain ever made, as numpy columns.

Nodes of the split tree are indexed ``0 .. n_nodes-1``; the initial grains
are nodes ``0 .. 2*nx*ny - 1`` (numbered as in :mod:`trisplit.engine.specimen`) and
the two children of a split are appended together. A node is a live grain
(a *leaf*) while ``child[node] == -1``. ``leaves[:n_leaves]`` lists the live
grains; its order is deterministic (a split puts its first child in the
parent's slot and appends the second), so the random draw of a round is
tied to the same grain for the same seed. The per-class sampler keeps its
own class lists instead and rebuilds ``leaves`` from them when it is read
(:meth:`GrainState.detach_leaves <trisplit.engine.state.GrainState.detach_leaves>`).

Columns (bytes per node): ``rx, ry`` int64 (16), ``dirs`` int8 (1),
``level`` int8 (1), ``child``, ``parent``, ``birth`` int32 (12) and
``cnt`` 3 x int32 (12), plus a sampler's ``slot`` int32 (4, never saved):
46 bytes per node (all but ``birth``, ``cnt`` and ``slot`` packed in one
26-byte record per node, see ``_HOT``), about 92 per live grain since a
tree with ``N`` leaves has ``2N - N0`` nodes, plus 4 for ``leaves``.
Every growth is projected from these figures and checked against a memory
:class:`~trisplit.engine.memory.Budget` first; :meth:`Grains.from_columns`
rebuilds a state from :meth:`Grains.columns` (checkpoints). The views every
state shares (live ids, levels, C) are :class:`~trisplit.engine.state.GrainState`'s.
"""

from __future__ import annotations

import numpy as np

from trisplit.engine import pages
from trisplit.engine.lattice import to_float, vertices
from trisplit.engine.memory import Budget
from trisplit.engine.specimen import Specimen
from trisplit.engine.state import GrainState
from trisplit.errors import CapacityError, RunDirError

__all__ = ["Grains", "BYTES_PER_NODE", "BYTES_PER_LEAF"]

_NODE_COLUMNS = {"rx": np.int64, "ry": np.int64, "dirs": np.int8, "level": np.int8,
                 "child": np.int32, "parent": np.int32, "birth": np.int32}
# The columns a point location reads, node by node down or up the tree, live
# side by side in one packed (unaligned) record, so a visited node costs one
# cache line instead of one per column (random node visits several times
# cheaper: docs/speed.md). ``state.rx`` etc. are strided views of it, so to
# numpy and numba they are still plain columns.
# ``slot`` is a sampler's working field, never saved: a live grain's place in
# the list the sampler draws from (its class block, or ``leaves``). It has a
# column of its own: the per-class sampler's class moves write it on another
# thread while the splits read the records (in the record, those writes took
# the cache lines from under the splits), and most of the slots a move writes
# are of the newest nodes, side by side.
_HOT = np.dtype([("rx", "<i8"), ("ry", "<i8"), ("child", "<i4"), ("parent", "<i4"),
                 ("dirs", "i1"), ("level", "i1")])
_COLD = [name for name in _NODE_COLUMNS if name not in _HOT.names]
_WORK = ["slot"]
BYTES_PER_NODE = sum(np.dtype(t).itemsize for t in _NODE_COLUMNS.values()) + 3 * 4 + 4
BYTES_PER_LEAF = 4
# int32 node ids and int8 levels bound the tree
_MAX_NODES = np.iinfo(np.int32).max - 2


class Grains(GrainState):
    """Columns of the split tree plus the live-grain list.

    Parameters
    ----------
    specimen : Specimen
        The initial array.
    capacity : int, optional
        Live grains to reserve room for up front (avoids regrowth copies);
        a hint, cut down to what the memory budget allows.
    budget : Budget, optional
        Memory the state may hold (:mod:`trisplit.engine.memory`); every growth is
        projected first and a step that does not fit raises
        :class:`~trisplit.errors.CapacityError` before allocating.

    Examples
    --------
    >>> g = Grains(Specimen(2, 1))
    >>> g.n_leaves, g.coordination().tolist()
    (4, [3, 3, 3, 3])
    """

    def __init__(self, specimen: Specimen, capacity: int | None = None,
                 budget: Budget | None = None):
        self.specimen = specimen
        self.S = specimen.S
        self.budget = budget if budget is not None else Budget()
        self.extra: dict[str, np.ndarray] = {}
        # per-node working arrays a sampler keeps (grown and budgeted with the
        # columns, never saved: derivable from them)
        self.aux: dict[str, np.ndarray] = {}
        # per-live-grain working arrays, in ``leaves`` order (grown and budgeted
        # with it, never saved): the per-grain sampler's class cache
        self.leaf_aux: dict[str, np.ndarray] = {}
        # bytes held outside the per-node columns (a sampler's class lists)
        self.side_bytes = 0
        # small derived facts a rule caches between rounds (never saved)
        self.memo: dict = {}
        self._leaf_source = None
        self._leaves = None
        # the loop's clock: the increment being run and the round within it
        # (0 = first). Set by trisplit.engine.loading before every round, so a
        # rule reads "first round of a stress" from the state, not from memory
        # of its own; derived from the loop's position, so never saved.
        self.increment, self.round = 1, 0
        n0 = specimen.n_grains
        self._check_fits(2 * n0, n0)
        cap = max(n0, min(int(capacity or 0), _MAX_NODES // 2))
        if cap > n0 and not self.budget.fits(self._projected(2 * cap, cap)):
            cap = n0
        self._alloc_nodes(2 * cap)
        self.leaves = np.empty(cap, dtype=np.int32)
        rx, ry, dirs = specimen.roots()
        self.rx[:n0], self.ry[:n0], self.dirs[:n0] = rx, ry, dirs
        self.level[:n0] = 0
        self.child[:n0] = -1
        self.parent[:n0] = -1
        self.birth[:n0] = 0
        self.cnt[:n0] = 1
        self.leaves[:n0] = np.arange(n0, dtype=np.int32)
        self.n_nodes = n0
        self.n_leaves = n0
        self.level_counts = np.zeros(specimen.max_level + 2, dtype=np.int64)
        self.level_counts[0] = n0
        self.level_splits = np.zeros_like(self.level_counts)
        self.specimen_arrays = (
            np.int64(specimen.nx), np.int64(specimen.ny), np.int64(self.S),
            bool(specimen.periodic), specimen.diagonals(),
        )

    # -- storage ---------------------------------------------------------
    def _alloc_nodes(self, n: int) -> None:
        self._bind(np.empty(n, dtype=_HOT))
        for name in _COLD:
            setattr(self, name, np.empty(n, dtype=_NODE_COLUMNS[name]))
        self.slot = np.empty(n, dtype=np.int32)
        self.cnt = np.empty((n, 3), dtype=np.int32)

    def _bind(self, hot: np.ndarray) -> None:
        """Hold the packed record array and expose its fields as columns."""
        self._hot = hot
        for name in _HOT.names:
            setattr(self, name, hot[name])

    @property
    def node_capacity(self) -> int:
        """Nodes the columns hold before they must grow."""
        return self.rx.shape[0]

    def reserve(self, n_splits: int) -> None:
        """Make room for ``n_splits`` more splits (two nodes, one leaf each)."""
        need_nodes = self.n_nodes + 2 * n_splits
        need_leaves = self.n_leaves + n_splits
        if need_nodes > _MAX_NODES:
            raise CapacityError(
                f"a run can hold at most {_MAX_NODES // 2} grains (int32 node ids); "
                f"this round would make {need_leaves}"
            )
        leaf_cap = self.n_leaves if self._leaf_source is not None else self.leaves.shape[0]
        if need_nodes > self.node_capacity or need_leaves > leaf_cap:
            self._check_fits(max(need_nodes, self.node_capacity), max(need_leaves, leaf_cap))
        if need_nodes > self.node_capacity:
            new = min(_MAX_NODES, max(need_nodes, int(self.node_capacity * 1.5)))
            if not self.budget.fits(self._projected(new, max(need_leaves, leaf_cap))):
                new = need_nodes  # grow only as far as the budget allows
            self._bind(self._grow(self._hot, new))
            for name in (*_COLD, *_WORK, "cnt"):
                setattr(self, name, self._grow(getattr(self, name), new))
            for name, old in self.extra.items():
                self.extra[name] = self._grow(old, new)
            for name, old in self.aux.items():
                self.aux[name] = self._grow(old, new)
        if self._leaf_source is not None:
            self._leaves = None  # detached: rebuilt from the sampler on demand
        elif need_leaves > self.leaves.shape[0]:
            new_leaves = max(need_leaves, int(self.leaves.shape[0] * 1.5))
            grown = np.empty(new_leaves, dtype=np.int32)
            grown[: self.n_leaves] = self.leaves[: self.n_leaves]
            self.leaves = grown
            for name, old in self.leaf_aux.items():
                col = np.empty(new_leaves, dtype=old.dtype)
                col[: self.n_leaves] = old[: self.n_leaves]
                self.leaf_aux[name] = col

    def fault_ahead(self, nodes: int) -> None:
        """Have the pages of the columns up to node ``nodes`` faulted in now, on an idle thread.

        So the splits do not wait for the kernel when they first write there
        (:mod:`trisplit.engine.pages`); within the reserved capacity only.
        :func:`trisplit.engine.split.grow` asks for a few chunks' nodes
        ahead of the ones it makes, so at most that many (12 MB) are resident
        before they are used.
        """
        upto = min(self.node_capacity, nodes)
        for col in self._node_arrays():
            pages.ahead(col, upto)

    def _node_arrays(self):
        """Every array with a row per node (capacity included): record, columns, extra, aux."""
        yield self._hot
        for name in (*_COLD, *_WORK, "cnt"):
            yield getattr(self, name)
        yield from self.extra.values()
        yield from self.aux.values()

    def _projected(self, nodes: int, leaves: int) -> int:
        """Bytes of the state's arrays at ``nodes`` node and ``leaves`` leaf capacity."""
        per_node = BYTES_PER_NODE + sum(a.dtype.itemsize for a in self.extra.values())
        per_node += sum(a.dtype.itemsize for a in self.aux.values())
        per_leaf = BYTES_PER_LEAF + sum(a.dtype.itemsize for a in self.leaf_aux.values())
        return nodes * per_node + leaves * per_leaf + self.side_bytes

    def _check_fits(self, nodes: int, leaves: int) -> None:
        need = self._projected(nodes, leaves)
        if not self.budget.fits(need):
            limit, why = self.budget.limit()
            raise CapacityError(
                f"memory: expected the grain state to fit in {limit / 1e9:.3g} GB ({why}), "
                f"got a projected {need / 1e9:.3g} GB for {leaves} grains ({nodes} tree nodes "
                f"x {self._projected(1, 0)} bytes); stop earlier ([loading] max_grains or "
                f"sigma_max) or allow more ({self.budget.more})"
            )

    def _grow(self, old: np.ndarray, new: int) -> np.ndarray:
        grown = np.empty((new, *old.shape[1:]), dtype=old.dtype)
        grown[: self.n_nodes] = old[: self.n_nodes]
        return grown

    def add_column(self, name: str, dtype) -> np.ndarray:
        """A per-node column only some schemes need (e.g. quenched strengths), checked against the budget."""
        self.extra[name] = np.empty(0, dtype=dtype)  # counted in the projection
        try:
            self._check_fits(self.node_capacity, self.leaves.shape[0])
        except CapacityError:
            del self.extra[name]
            raise
        self.extra[name] = np.empty(self.node_capacity, dtype=dtype)
        return self.extra[name]

    def add_aux(self, name: str, dtype) -> np.ndarray:
        """A per-node working array, grown with the columns but never saved."""
        self.aux[name] = np.empty(0, dtype=dtype)  # counted in the projection
        try:
            self._check_fits(self.node_capacity, self.n_leaves)
        except CapacityError:
            del self.aux[name]
            raise
        self.aux[name] = np.empty(self.node_capacity, dtype=dtype)
        return self.aux[name]

    def add_leaf_aux(self, name: str, dtype) -> np.ndarray:
        """A per-live-grain working array in :attr:`leaves` order, grown with it, never saved."""
        self.leaf_aux[name] = np.empty(0, dtype=dtype)  # counted in the projection
        try:
            self._check_fits(self.node_capacity, self.leaves.shape[0])
        except CapacityError:
            del self.leaf_aux[name]
            raise
        self.leaf_aux[name] = np.empty(self.leaves.shape[0], dtype=dtype)
        return self.leaf_aux[name]

    # -- the live-grain list ---------------------------------------------
    @property
    def nbytes(self) -> int:
        """Bytes held by the state's arrays (capacity included)."""
        base = sum(a.nbytes for a in self._node_arrays())
        base += 0 if self._leaves is None else self._leaves.nbytes
        return base + sum(a.nbytes for a in self.leaf_aux.values()) + self.side_bytes

    # -- views of the live grains ---------------------------------------
    def vertices(self, ids: np.ndarray | None = None) -> np.ndarray:
        """Exact lattice vertices ``R, P, Q`` of grains ``ids`` (default: live)."""
        ids = self.leaf_ids() if ids is None else np.asarray(ids)
        return vertices(self.rx[ids], self.ry[ids], self.dirs[ids], self.level[ids], self.S)

    def vertices_float(self, d0: float = 1.0, ids: np.ndarray | None = None) -> np.ndarray:
        """Vertices in length units (``d0`` per square side), ``(n, 3, 2)`` float64."""
        return to_float(self.vertices(ids), self.S, d0)

    GRAIN_COLUMN_BYTES, KEEPS_CLASS_CACHE = 4 + 8 + 8 + 1 + 1 + 4 + 4 + 4, True

    def split(self, positions: np.ndarray, increment: int) -> None:
        """Split the live grains at ``positions`` of ``leaves`` (:func:`~.contacts.apply_splits`)."""
        from trisplit.engine import contacts  # numba kernels: only when a run splits

        contacts.apply_splits(self, positions, increment)

    def neighbours(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grains touching live grains ``nodes``: ``(g, h)`` node-id pairs, walls left out.

        One row per side segment walked (:func:`~.contacts.contact_pairs`'s walk),
        so a pair appears once per side it touches across (once: convex grains).
        """
        from trisplit.engine import contacts

        nodes = np.ascontiguousarray(nodes, dtype=np.int64)
        out = np.empty((int(self.cnt[nodes].sum()), 3), dtype=np.int64)
        contacts._pairs(nodes, *self.specimen_arrays, self.rx, self.ry, self.dirs, self.level,
                        self.child, self.parent, self.cnt, out)
        out = out[out[:, 2] >= 0]
        return out[:, 0].copy(), out[:, 2].copy()

    def equal_level_neighbours(self, finest: int) -> np.ndarray:
        """Positions of live grains at level ``<= finest`` touching a grain of their own level."""
        from trisplit.engine import equal_level

        return equal_level.equal_neighbours(self, finest)

    def specimen_record(self) -> np.ndarray:
        """``[nx, ny, S, periodic]``: the specimen as ``grains.npz`` keeps it."""
        sp = self.specimen
        return np.array([sp.nx, sp.ny, self.S, int(sp.periodic)], dtype=np.int64)

    def grain_columns(self) -> dict[str, np.ndarray]:
        """Lattice columns of the live grains, enough to rebuild every triangle (a snapshot's)."""
        ids = self.leaf_ids()
        return {"node": ids.copy(), "rx": self.rx[ids], "ry": self.ry[ids], "dirs": self.dirs[ids],
                "level": self.level[ids], "coordination": self.cnt[ids].sum(axis=1).astype(np.int32),
                "parent": self.parent[ids], "birth": self.birth[ids]}

    def columns(self) -> dict[str, np.ndarray]:
        """Every node's columns, trimmed to the nodes in use (for saving)."""
        n = self.n_nodes
        out = {name: getattr(self, name)[:n] for name in (*_NODE_COLUMNS, "cnt")}
        out.update({name: col[:n] for name, col in self.extra.items()})
        out["leaves"] = self.leaf_ids()
        return out

    @classmethod
    def from_columns(cls, specimen: Specimen, columns: dict[str, np.ndarray],
                     level_counts: np.ndarray, level_splits: np.ndarray,
                     budget: Budget | None = None, capacity: int | None = None,
                     consume: bool = False, n_leaves: int | None = None) -> Grains:
        """Rebuild a state saved with :meth:`columns` (a checkpoint).

        Columns not among the node columns and ``leaves`` become
        :attr:`extra` columns. The rebuilt state equals the saved one in
        every column, so a run continued from it draws and splits the same.
        The columns the tree determines (``child``, ``cnt``, ``leaves``) may
        be left out (with ``n_leaves`` given if ``leaves`` is): they are then
        left for :func:`~trisplit.engine.contacts.rebuild_tree`. ``capacity`` (live grains, a hint as in
        :class:`Grains`) reserves room up front, so a resumed run does not
        regrow, holding old and new columns at once, on its way there. With
        ``consume`` each column is removed from ``columns`` once copied, so
        it can be freed at once.

        Examples
        --------
        >>> g = Grains(Specimen(2, 1))
        >>> h = Grains.from_columns(g.specimen, g.columns(), g.level_counts, g.level_splits)
        >>> h.n_leaves, h.n_nodes, h.coordination().tolist()
        (4, 4, [3, 3, 3, 3])
        """
        derived = ("child", "cnt", "leaves")
        names = (*_NODE_COLUMNS, "cnt", "leaves")
        missing = [n for n in names if n not in columns and n not in derived]
        if missing or ("leaves" not in columns and n_leaves is None):
            raise RunDirError(f"checkpoint: expected grain columns {list(names)}, "
                              f"got none for {missing or ['leaves']}")
        n = int(columns["rx"].shape[0])
        n_leaves = int(columns["leaves"].shape[0]) if "leaves" in columns else int(n_leaves)
        if n < specimen.n_grains or any(columns[k].shape[0] != n for k in names[:-1]
                                        if k in columns):
            raise RunDirError(f"checkpoint: expected {n} rows in every node column and at "
                              f"least {specimen.n_grains} nodes, got mismatched columns")
        state = cls(specimen, budget=budget)
        state._check_fits(n, n_leaves)
        # the columns given are held while the state is allocated beside them (under a cap)
        held = sum(int(c.nbytes) for c in columns.values()) if state.budget.max_bytes is not None else 0
        extra = [c.dtype.itemsize for k, c in columns.items() if k not in names]
        per_node = BYTES_PER_NODE + sum(extra)
        need = n * per_node + n_leaves * BYTES_PER_LEAF
        if not state.budget.fits(need + held):
            limit, why = state.budget.limit()
            raise CapacityError(
                f"memory: expected the checkpoint's arrays ({held / 1e9:.3g} GB, held while "
                f"the state is rebuilt) and the grain state of {n_leaves} grains "
                f"({need / 1e9:.3g} GB) to fit in {limit / 1e9:.3g} GB ({why}), got "
                f"{(need + held) / 1e9:.3g} GB; allow more ({state.budget.more_on_resume})")
        cap = min(int(capacity or 0), _MAX_NODES // 2)
        room = (2 * cap) * per_node + cap * BYTES_PER_LEAF
        if cap <= n_leaves or not state.budget.fits(room + held):
            cap = n_leaves
        nodes = max(n, 2 * cap)
        state._alloc_nodes(nodes)
        take = columns.pop if consume else columns.__getitem__
        for name in (*_NODE_COLUMNS, "cnt"):
            if name in columns:
                getattr(state, name)[:n] = take(name)
        state.leaves = np.empty(max(n_leaves, cap), dtype=np.int32)
        if "leaves" in columns:
            state.leaves[:n_leaves] = take("leaves")
        state.n_nodes, state.n_leaves = n, n_leaves
        for name in [k for k in columns if k not in names]:
            col = take(name)
            state.extra[name] = np.empty(nodes, dtype=col.dtype)
            state.extra[name][:n] = col
        state.level_counts = np.array(level_counts, dtype=np.int64)
        state.level_splits = np.array(level_splits, dtype=np.int64)
        return state
