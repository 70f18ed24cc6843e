"""Checkpoints of 3D runs: the split history, from which the state is rebuilt exactly.

A 3D state (:class:`~trisplit.engine3d.grains3.Grains3`) is a function of
the splits made on it (:mod:`trisplit.engine3d.replay3`), so
``checkpoint.npz`` of a 3D run keeps, besides what every checkpoint keeps
(the recorder's rows and snapshots, the random generator's state, the next
increment, the wall time, the scene and run id, a SHA-256 digest;
:mod:`trisplit.io.checkpoint`):

* ``t_parent``, ``t_birth`` (int32, one per split): the parent and the
  increment of each split, in order;
* ``x_<name>`` (one per node): the scheme's extra columns (the quenched
  scheme's ``ln_strength``);
* ``meta["dim"] = 3``.

Loading replays the splits through the engine's own split kernel, so the
rebuilt vertices, contact lists, live-grain order and counts are those of
the state that was saved (the replay refuses a history no run can make),
and checks the result against the recorder's last row (grains and per-level
counts). A resumed run then draws the same numbers on the same grains as
the uninterrupted one: its files are byte-identical (``timing.json``
apart; tests/test_3d_resume.py kills a real ``trisplit run``).

The history is 8 bytes per split (plus 8 per node for the quenched
scheme) instead of the state's 165 bytes per node and its contact pool
(snapshots with geometry, as in 2D, usually outweigh it). Loading costs
about what the run's splits cost, since it makes them again:
``scripts/bench_3d.py`` measured, at 10^6 tetrahedra (load 2.8), a run of
8.6 s, a save of 0.06 s and a load of 10.0 s.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trisplit.engine.memory import Budget
from trisplit.engine3d.grains3 import _MAX_NODES, Grains3
from trisplit.engine3d.replay3 import ReplayError, replay, split_history
from trisplit.errors import RunDirError
from trisplit.io import checkpoint_check
from trisplit.io.checkpoint import _FORMAT, Checkpoint, _read, recorder_arrays, restore_recorder, rng_of
from trisplit.io.files import write_npz

__all__ = ["save", "load"]

# the per-node columns a scheme adds (trisplit.engine.loading): name -> dtype
_EXTRA = {"ln_strength": np.dtype(np.float64)}


def save(path, state: Grains3, rng, recorder, next_increment: int, elapsed: float = 0.0,
         scene: dict | None = None, run_id: str | None = None) -> Path:
    """Write a 3D checkpoint between increments (atomically; module docstring)."""
    parents, births = split_history(state)
    arrays = {"t_parent": parents, "t_birth": births}
    arrays.update({f"x_{k}": v[: state.n_nodes] for k, v in state.extra.items()})
    snaps = recorder_arrays(recorder, arrays)
    meta = {"format": _FORMAT, "dim": 3, "next_increment": int(next_increment),
            "rng": rng.bit_generator.state, "elapsed": float(elapsed),
            "snapshots": snaps, "scene": scene, "run_id": run_id}
    meta["digest"] = checkpoint_check.digest(arrays, meta)
    arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
    return write_npz(path, arrays, compress=False)


def _bad(path: Path, what: str) -> RunDirError:
    return RunDirError(f"checkpoint {str(path)!r}: expected a consistent 3D checkpoint, got "
                       f"{what}")


def _history(path: Path, z: dict) -> tuple[np.ndarray, np.ndarray]:
    out = []
    for name in ("t_parent", "t_birth"):
        a = z.get(name)
        if a is None or a.ndim != 1 or a.dtype.kind not in "iu":
            raise _bad(path, f"array {name!r} missing or not 1-D integers")
        out.append(a)
    if out[0].size != out[1].size or out[0].size > _MAX_NODES // 2:
        raise _bad(path, f"split arrays of {out[0].size} and {out[1].size} entries")
    return out[0], out[1]


def load(path, specimen, recorder=None, budget: Budget | None = None) -> Checkpoint:
    """Read a 3D checkpoint written by :func:`save` and rebuild the run from it.

    Raises
    ------
    RunDirError
        The file is missing, truncated, damaged, crafted, of a 2D run, or its
        history does not replay to the state its records describe.
    """
    path = Path(path)
    z, meta = _read(path, budget)
    if meta.get("dim") != 3:
        raise _bad(path, "a checkpoint of a 2D run")
    parents, births = _history(path, z)
    state = Grains3(specimen, budget=budget)
    try:
        replay(state, parents, births)
    except ReplayError as exc:
        raise _bad(path, f"a split history no run makes ({exc})") from None
    for k, v in z.items():
        if k.startswith("x_"):
            if _EXTRA.get(k[2:]) != v.dtype or v.ndim != 1 or v.size != state.n_nodes:
                raise _bad(path, f"column {k!r} of {v.size} {v.dtype} entries for "
                                 f"{state.n_nodes} nodes")
            state.add_column(k[2:], v.dtype)[: state.n_nodes] = v
    try:
        rec = restore_recorder(z, meta, recorder)
        last = rec.arrays()
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise _bad(path, f"unreadable records ({type(exc).__name__}: {exc})") from None
    if last["grains"].size:
        counts = last["level_counts"][-1]
        same = (int(last["grains"][-1]) == state.n_leaves and counts.size == state.level_counts.size
                and (counts == state.level_counts).all())
        if not same:
            raise _bad(path, f"a split history giving {state.n_leaves} grains where the records "
                             f"end with {int(last['grains'][-1])}")
    elif parents.size:
        raise _bad(path, f"{parents.size} splits but no increment recorded")
    return Checkpoint(state, rng_of(path, meta), rec, int(meta["next_increment"]),
                      float(meta["elapsed"]), meta.get("scene"), meta.get("run_id"))
