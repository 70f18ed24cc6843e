"""How a checkpoint holds the grain state: one encoding per geometry, as declarations.

:mod:`trisplit.io.checkpoint` writes what every checkpoint holds (records,
random generator, next increment, scene, run id) and leaves the state to
the encoding of its dimension, chosen by ``specimen.dim``. An encoding
declares

* :meth:`append`: its *append-only* arrays, whose rows never change once
  made (a node's lattice position, level, parent and birth; a split's
  parent), as :class:`~trisplit.io.checkpoint_store.Rows`: a checkpoint
  writes only the rows made since the last one
  (:mod:`trisplit.io.checkpoint_store`);
* :meth:`whole`: its small or mutable arrays, written whole every time;
* :meth:`state`: how the state is rebuilt from them, after the checks.

Per-node columns change in two ways only, and each has one rule here
(:data:`_EXTRA`, shared by both dimensions): set when the node is made
(``birth``: quenched strengths, one row per node) or set when the node
splits, and never after (``split``: the avalanche a split belongs to, the
contact counts a grain had when it split: one row per split, gathered at
the split's grain, the live grains holding the column's value before).
A column an encoding does not know is written whole.

* Triangles (:class:`_NodeColumns`): the node columns ``g_rx, g_ry, g_dirs,
  g_level, g_parent, g_birth`` (26 bytes a node), the counts of each split
  grain ``g_cnt_split`` (12 bytes a split) and the scheme's columns;
  ``child``, the live list in its draw order and the live grains' contact
  counts are rebuilt from the tree (:func:`~trisplit.engine.contacts.rebuild_tree`, after
  :func:`~trisplit.io.checkpoint_check.check_arrays`). A sampler that keeps
  its own lists (per-class) orders the live grains its own way: its list,
  ``g_leaves``, is written whole.
* Tetrahedra (:class:`_SplitHistory`): appended, the split history,
  ``t_parent`` and ``t_birth`` (int32, one per split, in order), and the
  scheme's columns as ``x_<name>``; written whole, the live grains in the
  state's order ``t_leaves`` and their contact lists in list order,
  ``t_degree``/``t_contacts`` (:func:`trisplit.engine3d.rebuild3.lists`,
  made only as they are written: :meth:`pending_bytes`); ``meta["dim"] = 3``.
  Loading bisects the tree in one pass and rebuilds the lists from the saved
  ones (:func:`trisplit.engine3d.rebuild3.rebuild`: no split is made again,
  every array is checked, each contact by the exact face test), so the
  vertices, lists, live-grain order and counts are those of the state that
  was saved, and checks the result against the records' last row. That is
  8 bytes per split, 8 per live grain and 4 per list entry (plus the
  scheme's columns) instead of the state's 97 bytes per node and its
  12-byte entries. A checkpoint holding the history alone (no ``t_contacts``)
  is replayed through the split kernel (:mod:`trisplit.engine3d.replay3`).

A new encoding is a class with these four methods (a few declarations and
its rebuild). A run continued from either draws the same numbers on the same
grains as the uninterrupted one: its files are byte-identical
(``timing.json`` apart).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.errors import RunDirError
from trisplit.io import checkpoint_check
from trisplit.io.checkpoint_store import Rows

__all__ = ["ENCODINGS"]

# the per-node columns a scheme adds (trisplit.engine.loading, sampler, cascade):
# name -> (dtype, when it is set, the value of a node not split yet)
_EXTRA = {"ln_strength": (np.dtype(np.float64), "birth", None),
          "avalanche": (np.dtype(np.float64), "split", -1.0)}


def _split_parents(state) -> np.ndarray:
    """The grain of each split, in order (a view): the children of split ``i`` are ``n0 + 2i``, ``+ 1``."""
    return state.parent[state.specimen.n_grains : state.n_nodes : 2]


def _extra_rows(state, prefix: str, parents) -> tuple[dict, dict]:
    """The scheme's columns: ``(append, whole)`` by :data:`_EXTRA`'s rule."""
    append, whole = {}, {}
    for name, col in state.extra.items():
        kind = _EXTRA.get(name, (None, None))[1]
        if kind == "birth":
            append[prefix + name] = Rows.of(col[: state.n_nodes])
        elif kind == "split":
            append[f"{prefix}{name}_split"] = Rows.at(col, parents)
        else:
            whole[prefix + name] = Rows.of(col[: state.n_nodes])
    return append, whole


def _restore_extras(z: dict, prefix: str, state, parents) -> None:
    """Put the scheme's columns (checked: ``check_extras``) into ``state``."""
    for key in [k for k in z if k.startswith(prefix)]:
        name, col = key[len(prefix):], z.pop(key)
        if name.endswith("_split") and _EXTRA.get(name[:-6], (0, ""))[1] == "split":
            dtype, _, before = _EXTRA[name[:-6]]
            out = state.add_column(name[:-6], dtype)
            out[: state.n_nodes] = before
            out[parents] = col
        else:
            state.add_column(name, col.dtype)[: state.n_nodes] = col


class _NodeColumns:
    """A 2D state as its node columns (module docstring)."""

    meta: dict = {}
    _KEPT = ("rx", "ry", "dirs", "level", "parent", "birth")

    @staticmethod
    def append(state) -> dict:
        n, parents = state.n_nodes, _split_parents(state)
        out = {f"g_{k}": Rows.of(getattr(state, k)[:n]) for k in _NodeColumns._KEPT}
        out["g_cnt_split"] = Rows.at(state.cnt, parents)
        out.update(_extra_rows(state, "g_", parents)[0])
        return out

    @staticmethod
    def whole(state) -> dict:
        out = {"g_level_counts": Rows.of(state.level_counts),
               "g_level_splits": Rows.of(state.level_splits)}
        if not state.leaves_kept:  # a sampler's own order, not the tree's
            out["g_leaves"] = Rows(state.n_leaves, np.int32, (),
                                   lambda lo, hi: state.leaf_ids()[lo:hi], cost=0)
        out.update(_extra_rows(state, "g_", _split_parents(state))[1])
        return out

    @staticmethod
    def pending_bytes(state) -> int:
        """Bytes the arrays of :meth:`whole` allocate when read (a detached live list)."""
        return 0 if state.leaves_kept else state.leaves_pending_bytes

    @staticmethod
    def state(path: Path, z: dict, meta: dict, specimen, budget, capacity):
        from trisplit.engine.grains import _MAX_NODES, Grains

        checkpoint_check.check_arrays(path, z, meta, specimen, _MAX_NODES)
        n0, n = specimen.n_grains, z["g_rx"].shape[0]
        split_cnt = z.pop("g_cnt_split")
        counts, splits = z.pop("g_level_counts"), z.pop("g_level_splits")
        saved_leaves = "g_leaves" in z
        # the columns leave z, and each is freed once the state holds it: the
        # file's arrays and the state are never both whole in memory
        columns = {k[2:]: z.pop(k) for k in [f"g_{c}" for c in _NodeColumns._KEPT]}
        columns.update({k[2:]: z.pop(k) for k in [k for k in z if k.startswith("g_")
                                                  and not k.endswith("_split")
                                                  and k != "g_leaves"]})  # a node's columns
        if saved_leaves:
            columns["leaves"] = z.pop("g_leaves")
        state = Grains.from_columns(specimen, columns, counts, splits, budget, capacity,
                                    consume=True, n_leaves=n - (n - n0) // 2)
        _restore_extras(z, "g_", state, _split_parents(state))
        from trisplit.engine.contacts import rebuild_tree  # numba kernels: when a state is rebuilt

        rebuild_tree(state, split_cnt, leaves=not saved_leaves)
        return state

    @staticmethod
    def check_rows(path: Path, state, z: dict, meta: dict) -> None:
        """Nothing: :func:`~trisplit.io.checkpoint_check.check_arrays` checked the rows with the tree."""

    @staticmethod
    def check_records(path: Path, state, rows: dict, z: dict) -> None:
        """Nothing beyond :func:`~trisplit.io.checkpoint_check.check_arrays`' checks of the rows."""


def _bad(path: Path, what: str) -> RunDirError:
    return RunDirError(f"checkpoint {str(path)!r}: expected a consistent 3D checkpoint, got "
                       f"{what}")


class _SplitHistory:
    """A 3D state as the splits that made it (module docstring)."""

    meta: dict = {"dim": 3}

    @staticmethod
    def append(state) -> dict:
        parents = _split_parents(state)
        births = state.birth[state.specimen.n_grains : state.n_nodes : 2]
        out = {"t_parent": Rows.of(parents), "t_birth": Rows.of(births)}
        out.update(_extra_rows(state, "x_", parents)[0])
        return out

    @staticmethod
    def whole(state) -> dict:
        from trisplit.engine3d.rebuild3 import lists, n_entries

        made = []  # the lists, made when the first of them is written (after the guard's check)

        def part(i):
            def get(lo, hi):
                if not made:
                    made.extend(lists(state))
                return made[i][lo:hi]
            return get

        n = state.n_leaves
        out = {"t_leaves": Rows(n, np.int32, (), part(0), cost=0),
               "t_degree": Rows(n, np.int32, (), part(1), cost=0),
               "t_contacts": Rows(n_entries(state), np.int32, (), part(2), cost=0)}
        out.update(_extra_rows(state, "x_", _split_parents(state))[1])
        return out

    @staticmethod
    def pending_bytes(state) -> int:
        """Bytes the arrays of :meth:`whole` allocate when written: the lists, a detached live list."""
        from trisplit.engine3d.rebuild3 import n_entries

        return 4 * (state.n_leaves + n_entries(state)) + state.leaves_pending_bytes

    @staticmethod
    def _history(path: Path, z: dict) -> tuple[np.ndarray, np.ndarray]:
        from trisplit.engine3d.grains3 import _MAX_NODES

        out = []
        for name in ("t_parent", "t_birth"):
            a = z.get(name)
            if a is None or a.ndim != 1 or a.dtype.kind not in "iu":
                raise _bad(path, f"array {name!r} missing or not 1-D integers")
            out.append(a)
        if out[0].size != out[1].size or out[0].size > _MAX_NODES // 2:
            raise _bad(path, f"split arrays of {out[0].size} and {out[1].size} entries")
        return out[0], out[1]

    @classmethod
    def state(cls, path: Path, z: dict, meta: dict, specimen, budget, capacity):
        from trisplit.engine3d.grains3 import Grains3
        from trisplit.engine3d.rebuild3 import RebuildError, rebuild
        from trisplit.engine3d.replay3 import ReplayError, replay

        parents, births = cls._history(path, z)
        nxt = meta["next_increment"]  # checked (checkpoint_check.check_header)
        # a graded or mixed start splits grains at increment 0, before loading (model.initial)
        scene = meta.get("scene") or {}
        first = 0 if "grading" in (scene.get("specimen") or {}) or scene.get("species") else 1
        if births.size and not (int(births.min()) >= first and int(births.max()) < nxt
                                and (np.diff(births.astype(np.int64)) >= 0).all()):
            raise _bad(path, f"split births outside {first}..next_increment - 1 = {nxt - 1}, or "
                             f"out of order")
        state = Grains3(specimen, budget=budget)
        try:
            if "t_contacts" in z:
                rebuild(state, parents, births, z.get("t_leaves"), z.get("t_degree"),
                        z["t_contacts"])
            else:  # a checkpoint of the split history alone (before the lists were kept)
                replay(state, parents, births)
        except (ReplayError, RebuildError) as exc:
            raise _bad(path, f"a state no run makes ({exc})") from None
        for k in ("t_leaves", "t_degree", "t_contacts"):
            z.pop(k, None)  # used: freed
        n = state.n_nodes
        for k, v in z.items():
            if k.startswith("x_"):
                name = k[2:-6] if k.endswith("_split") else k[2:]
                rows = parents.size if k.endswith("_split") else n
                if _EXTRA.get(name, (None,))[0] != v.dtype or v.ndim != 1 or v.size != rows \
                        or not np.isfinite(v).all():
                    raise _bad(path, f"column {k!r} of {v.size} {v.dtype} entries for "
                                     f"{rows} {'splits' if rows != n else 'nodes'} (all finite)")
        _restore_extras(z, "x_", state, parents)
        return state

    @staticmethod
    def check_rows(path: Path, state, z: dict, meta: dict) -> None:
        """The records and snapshots, by a 2D checkpoint's checks (one path), against the history rebuilt."""
        counts = state.level_counts
        checkpoint_check.check_records(path, z, meta, counts.size, state.n_leaves, counts)
        checkpoint_check.check_snapshots3(path, z, meta, state)

    @staticmethod
    def check_records(path: Path, state, last: dict, z: dict) -> None:
        """The records' last row must count the grains the history rebuilt."""
        if last["grains"].size:
            counts = last["level_counts"][-1]
            same = (int(last["grains"][-1]) == state.n_leaves
                    and counts.size == state.level_counts.size
                    and (counts == state.level_counts).all())
            if not same:
                raise _bad(path, f"a split history giving {state.n_leaves} grains where the "
                                 f"records end with {int(last['grains'][-1])}")
        elif z["t_parent"].size:
            raise _bad(path, f"{z['t_parent'].size} splits but no increment recorded")


#: The state encoding of each dimension (``specimen.dim``).
ENCODINGS = {2: _NodeColumns, 3: _SplitHistory}
