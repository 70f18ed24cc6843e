"""How a checkpoint holds the grain state: one encoding per geometry.

:mod:`trisplit.io.checkpoint` writes what every checkpoint holds (records,
random generator, next increment, scene, run id, digest) and leaves the
state to the encoding of its dimension, chosen by ``specimen.dim``:

* triangles (:class:`_NodeColumns`): every node column of the split tree
  (:meth:`Grains.columns <trisplit.engine.grains.Grains.columns>`, ``extra``
  columns such as quenched strengths included) and the per-level counts,
  as ``g_<name>``; every array is checked before a kernel sees it
  (:mod:`trisplit.io.checkpoint_check`), and the state is rebuilt from them;
* tetrahedra (:class:`_SplitHistory`): the split history, ``t_parent`` and
  ``t_birth`` (int32, one per split, in order; it only grows), the live
  grains in the state's order ``t_leaves`` and their contact lists
  ``t_degree``/``t_contacts`` (:func:`trisplit.engine3d.rebuild3.saved`), and
  the scheme's per-node columns as ``x_<name>``, with ``meta["dim"] = 3``.
  Loading rebuilds the tree by bisection and the lists from the saved ones
  (:mod:`trisplit.engine3d.rebuild3`: no split is replayed, and every saved
  array is checked, each contact by the exact face test), so the vertices,
  lists, live-grain order and counts are those of the state that was saved,
  and checks the result against the records' last row. That is 8 bytes per
  split, 8 per live grain and 4 per list entry (plus 8 per node for the
  quenched scheme) instead of the state's 97 bytes per node and its 12-byte
  entries. A checkpoint holding the history alone (before the lists were
  kept) is replayed through the split kernel (:mod:`trisplit.engine3d.replay3`).

A run continued from either draws the same numbers on the same grains as
the uninterrupted one: its files are byte-identical (``timing.json`` apart).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trisplit.errors import RunDirError
from trisplit.io import checkpoint_check

__all__ = ["ENCODINGS"]


class _NodeColumns:
    """A 2D state as its node columns (module docstring)."""

    meta: dict = {}

    @staticmethod
    def arrays(state) -> dict:
        arrays = {f"g_{k}": v for k, v in state.columns().items()}
        arrays["g_level_counts"] = state.level_counts
        arrays["g_level_splits"] = state.level_splits
        return arrays

    @staticmethod
    def state(path: Path, z: dict, meta: dict, specimen, budget, capacity):
        from trisplit.engine.grains import _MAX_NODES, Grains

        checkpoint_check.check_arrays(path, z, meta, specimen, _MAX_NODES)
        # the columns leave z, and each is freed once the state holds it: the
        # file's arrays and the state are never both whole in memory
        columns = {k[2:]: z.pop(k) for k in list(z)
                   if k.startswith("g_") and k not in ("g_level_counts", "g_level_splits")}
        state = Grains.from_columns(specimen, columns, z["g_level_counts"], z["g_level_splits"],
                                    budget, capacity, consume=True)
        checkpoint_check.check_contacts(path, state)
        return state

    @staticmethod
    def check_rows(path: Path, state, z: dict, meta: dict) -> None:
        """Nothing: :func:`~trisplit.io.checkpoint_check.check_arrays` checked the rows with the tree."""

    @staticmethod
    def check_records(path: Path, state, rows: dict, z: dict) -> None:
        """Nothing beyond :func:`~trisplit.io.checkpoint_check.check_arrays`' checks of the rows."""


# the per-node columns a scheme adds (trisplit.engine.loading): name -> dtype
_EXTRA = {"ln_strength": np.dtype(np.float64), "avalanche": np.dtype(np.float64)}


def _bad(path: Path, what: str) -> RunDirError:
    return RunDirError(f"checkpoint {str(path)!r}: expected a consistent 3D checkpoint, got "
                       f"{what}")


class _SplitHistory:
    """A 3D state as the splits that made it (module docstring)."""

    meta: dict = {"dim": 3}

    @staticmethod
    def arrays(state) -> dict:
        from trisplit.engine3d.rebuild3 import saved

        parents, births, leaves, degree, contacts = saved(state)
        arrays = {"t_parent": parents, "t_birth": births, "t_leaves": leaves,
                  "t_degree": degree, "t_contacts": contacts}
        arrays.update({f"x_{k}": v[: state.n_nodes] for k, v in state.extra.items()})
        return arrays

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
        for k, v in z.items():
            if k.startswith("x_"):
                if _EXTRA.get(k[2:]) != v.dtype or v.ndim != 1 or v.size != state.n_nodes \
                        or not np.isfinite(v).all():
                    raise _bad(path, f"column {k!r} of {v.size} {v.dtype} entries for "
                                     f"{state.n_nodes} nodes (all finite)")
                state.add_column(k[2:], v.dtype)[: state.n_nodes] = v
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
