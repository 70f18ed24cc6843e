"""Checkpoints: everything a run needs to continue exactly where it was.

:class:`Checkpointer` is an observer of :func:`trisplit.engine.loading.crush`. After
every ``every`` increments, or once ``seconds`` have passed since the last
checkpoint, it writes the folder ``checkpoint/``
(:mod:`trisplit.io.checkpoint_store`: append-only segments, arrays written
whole, a manifest written last and atomically), holding

* the grain state, in its dimension's encoding (:mod:`trisplit.io.checkpoint_state`:
  a 2D state's node columns, a 3D state's split history and live grains'
  contact lists), of which each checkpoint appends only what was made since
  the last one (the small or mutable arrays, such as the 3D lists, are
  written whole);
* the recorder's increment rows and snapshots so far (a snapshot's grains
  written once);
* the random generator's ``bit_generator.state``, the next increment, the
  wall time so far and the scene as run (JSON in ``meta``).

So a checkpoint costs what changed since the last one, in time and on disk,
and needs a buffer of at most :data:`~trisplit.io.checkpoint_store.CHUNK_BYTES`,
asked of the run's memory :class:`~trisplit.engine.memory.Budget` first.
A run continued from it (:func:`restore`, then ``crush(...,
first_increment=next_increment)``) draws the same numbers and splits the
same grains as the run that was stopped, so its files are byte-identical
to an uninterrupted run's (``timing.json`` apart). Checkpoints only read
the state: a run writes the same results with or without them.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> from trisplit.engine.specimen import Specimen
>>> from trisplit.engine.grains import Grains
>>> from trisplit.engine.records import Recorder
>>> from trisplit.model.run import run_id
>>> from trisplit.model.scene import Scene
>>> scene = Scene.from_dict({"specimen": {"nx": 2, "ny": 1}}).to_dict()
>>> rng = np.random.default_rng(4)
>>> path = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
>>> _ = save(path, Grains(Specimen(2, 1)), rng, Recorder(), next_increment=1, scene=scene,
...          run_id=run_id(scene))
>>> cp = load(path, Specimen(2, 1))
>>> cp.next_increment, cp.state.n_leaves, cp.rng.random() == rng.random()
(1, 4, True)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trisplit.engine.memory import Budget
from trisplit.engine.records import Recorder, Snapshot
from trisplit.errors import CapacityError, RunDirError
from trisplit.io import checkpoint_check, checkpoint_store
from trisplit.io.checkpoint_state import ENCODINGS as _ENCODINGS
from trisplit.io.checkpoint_store import MANIFEST, Rows, Store

__all__ = ["CHECKPOINT", "LEGACY", "Checkpoint", "Checkpointer", "save", "load", "exists",
           "recorder_arrays", "restore_recorder", "rng_of", "read_parts", "write_parts"]

CHECKPOINT = "checkpoint"
#: The one-file checkpoint of trisplit <= 0.4 (format 2), which this version does not read.
LEGACY = "checkpoint.npz"
_ROWS = ("increment", "sigma", "grains", "splits", "rounds", "level_splits", "level_counts")


def exists(path) -> bool:
    """Whether the checkpoint folder ``path`` holds a complete checkpoint (its manifest)."""
    return (Path(path) / MANIFEST).is_file()


def _list_rows(values: list, dtype, shape: tuple = ()) -> Rows:
    """The rows of a recorder's list (one per increment, never changed once made), a chunk at a time."""
    return Rows(len(values), dtype, shape,
                lambda lo, hi: np.asarray(values[lo:hi], dtype).reshape(hi - lo, *shape))


def recorder_arrays(recorder: Recorder, append: dict, whole: dict, n_levels: int) -> list[dict]:
    """Put the recorder's rows and snapshots (both append-only) into the arrays; their ``meta``.

    ``n_levels``: the length of a row of counts per level (the state's).
    """
    for k in _ROWS:
        per_level = k in ("level_splits", "level_counts")
        append[f"r_{k}"] = _list_rows(getattr(recorder, k), np.float64 if k == "sigma" else
                                      np.int64, (n_levels,) if per_level else ())
    append.update({f"r_m_{k}": _list_rows(v, np.float64) for k, v in recorder.measured.items()})
    snaps = []
    for i, sn in enumerate(recorder.snapshots):
        append[f"s{i}_level_counts"] = Rows.of(sn.level_counts)
        for k, v in (sn.geometry or {}).items():  # a snapshot never changes: append-only
            append[f"s{i}_geom_{k}"] = Rows.of(v)
        snaps.append({"label": sn.label, "increment": sn.increment, "sigma": sn.sigma,
                      "geometry": sn.geometry is not None})
    return snaps


def restore_recorder(z: dict, meta: dict, recorder: Recorder | None) -> Recorder:
    """The recorder of :func:`recorder_arrays`' arrays (into ``recorder`` if given)."""
    rec = recorder if recorder is not None else Recorder()
    for k in _ROWS:
        rows = z[f"r_{k}"]
        getattr(rec, k)[:] = [r.copy() for r in rows] if rows.ndim == 2 else rows.tolist()
    for k in rec.measured:  # the scene's per-increment measures (Recorder.measures)
        if f"r_m_{k}" not in z or z[f"r_m_{k}"].shape != (len(rec.increment),):
            raise RunDirError(f"checkpoint: expected the measure {k!r} of every increment "
                              f"recorded (array r_m_{k}), got none or another length")
        rec.measured[k][:] = z[f"r_m_{k}"].tolist()
    rec.snapshots = []
    for i, sn in enumerate(meta["snapshots"]):
        geometry = None
        if sn["geometry"]:
            prefix = f"s{i}_geom_"
            geometry = {k[len(prefix):]: v for k, v in z.items() if k.startswith(prefix)}
        rec.snapshots.append(Snapshot(sn["label"], sn["increment"], sn["sigma"],
                                      z[f"s{i}_level_counts"], geometry))
    rec.recount()
    return rec


def rng_of(path: Path, meta: dict) -> np.random.Generator:
    """The random generator whose state ``meta["rng"]`` holds."""
    try:
        bitgen = getattr(np.random, meta["rng"]["bit_generator"])()  # one of RNG_NAMES
        bitgen.state = meta["rng"]
    except (TypeError, ValueError, KeyError, OverflowError, AttributeError) as exc:
        raise RunDirError(f"checkpoint {str(path)!r}: expected a random generator state, "
                          f"got {type(exc).__name__}: {exc}") from None
    return np.random.Generator(bitgen)


def save(path, state, rng, recorder: Recorder, next_increment: int,
         elapsed: float = 0.0, scene: dict | None = None, run_id: str | None = None,
         store: Store | None = None) -> Store:
    """Write a checkpoint of a run between increments; the :class:`Store` to write the next with.

    The state goes in as its geometry's encoding (:data:`_ENCODINGS`). With
    ``store`` (the last checkpoint's) only what was made since is appended;
    without, the folder ``path`` is written afresh. The buffer it needs
    (:meth:`Store.buffer_bytes`, the records' arrays) is asked of
    ``state.budget`` first.

    Raises
    ------
    CapacityError
        The buffer does not fit beside the state under the memory cap; the
        last checkpoint is kept.
    """
    store = store if store is not None else Store(path)
    encoding = _ENCODINGS[state.specimen.dim]
    append, whole = encoding.append(state), encoding.whole(state)
    snaps = recorder_arrays(recorder, append, whole, state.level_counts.size)
    need = store.buffer_bytes(append, whole) + encoding.pending_bytes(state)
    budget = state.budget
    if not budget.fits_beside(state.nbytes, need):
        limit, why = budget.limit()
        raise CapacityError(
            f"memory: expected the checkpoint's buffer ({need / 1e6:.3g} MB), beside the grain "
            f"state ({state.nbytes / 1e9:.3g} GB) and records ({budget.held / 1e9:.3g} GB), to "
            f"fit in {limit / 1e9:.3g} GB ({why}); the last checkpoint is kept; allow more "
            f"({budget.more})")
    meta = {**encoding.meta, "next_increment": int(next_increment),
            "rng": rng.bit_generator.state, "elapsed": float(elapsed),
            "snapshots": snaps, "scene": scene, "run_id": run_id}
    store.write(append, whole, meta)
    return store


def read_parts(path) -> tuple[dict, dict]:
    """A checkpoint's arrays and ``meta`` as on disk (tests, tools: only the digests are checked)."""
    m = checkpoint_store.read_manifest(path)
    return checkpoint_store.read_arrays(path, m), m["meta"]


def write_parts(path, z: dict, meta: dict, redigest: bool = True) -> None:
    """Write arrays and ``meta`` as a checkpoint afresh (a crafted one, in tests).

    Each array keeps the kind it has in the checkpoint at ``path`` (new ones are
    append-only); without ``redigest`` the ``meta`` digest is kept as given.
    """
    try:
        kinds = {k: e["kind"] for k, e in checkpoint_store.read_manifest(path)["arrays"].items()}
    except (OSError, ValueError):
        kinds = {}
    parts = {"append": {}, "whole": {}}
    for k, v in z.items():
        parts[kinds.get(k, "append")][k] = Rows.of(np.asarray(v))
    Store(path).write(parts["append"], parts["whole"], meta, redigest=redigest)


@dataclass
class Checkpoint:
    """A run rebuilt from its checkpoint, ready to continue."""

    state: object
    rng: np.random.Generator
    recorder: Recorder
    next_increment: int
    elapsed: float
    scene: dict | None
    run_id: str | None = None
    manifest: dict | None = None  # what is on disk: a resumed run appends to it


def _read(path: Path, budget: Budget | None) -> tuple[dict, dict, dict]:
    budget = budget if budget is not None else Budget()
    limit, why = budget.limit()
    try:
        m = checkpoint_store.read_manifest(path)
        meta = m["meta"]
        fmt = meta.get("format")
        if type(fmt) is not int or fmt != checkpoint_store.FORMAT:
            raise RunDirError(f"checkpoint {str(path)!r}: expected format "
                              f"{checkpoint_store.FORMAT}, got {str(fmt)[:40]!r} "
                              f"(a checkpoint of another trisplit version: run the scene again)")
        checkpoint_check.check_header(path, meta)  # both dimensions, before any array is read
        z = checkpoint_store.read_arrays(path, m, limit)
    except checkpoint_store.DigestError:
        raise RunDirError(f"checkpoint {str(path)!r}: expected a checkpoint of this run, got "
                          f"one whose digest does not match its content (damaged or edited)"
                          ) from None
    except MemoryError as exc:
        raise RunDirError(f"checkpoint {str(path)!r}: expected a checkpoint that fits in "
                          f"memory ({why}), got {exc}") from None
    except (OSError, KeyError, ValueError, TypeError, EOFError, RecursionError) as exc:
        raise RunDirError(f"checkpoint {str(path)!r}: expected a trisplit checkpoint, "
                          f"got an unreadable one ({type(exc).__name__}: {exc})") from None
    return m, z, meta


def load(path, specimen, recorder: Recorder | None = None,
         budget: Budget | None = None, capacity: int | None = None) -> Checkpoint:
    """Read a checkpoint written by :func:`save`, check it, and rebuild the run from it.

    ``capacity`` (live grains, e.g. the scene's ``max_grains``) reserves
    room in a rebuilt 2D state (:meth:`Grains.from_columns`).

    Every array is checked before it is used (a 2D state's by
    :func:`trisplit.io.checkpoint_check.check_arrays`: dtypes, shapes,
    ranges, the split tree, rows, snapshot labels; then ``child``, the live
    grains and their contact counts are rebuilt from the tree; a 3D state
    by bisecting its split history and rebuilding the saved contact lists,
    each contact face-tested, :mod:`trisplit.engine3d.rebuild3`, or a history
    alone by replaying it through the split kernel), and every segment
    against its digest (:mod:`trisplit.io.checkpoint_store`).

    Raises
    ------
    RunDirError
        The file is missing, truncated, damaged, crafted, of the other
        dimension, or not a trisplit checkpoint.
    """
    path = Path(path)
    manifest, z, meta = _read(path, budget)
    encoding = _ENCODINGS[specimen.dim]
    if meta.get("dim", 2) != specimen.dim:
        raise RunDirError(f"checkpoint {str(path)!r}: expected a checkpoint of a "
                          f"{specimen.dim}D run, got one of a {meta.get('dim', 2)}D run")
    state = encoding.state(path, z, meta, specimen, budget, capacity)
    encoding.check_rows(path, state, z, meta)
    try:
        rec = restore_recorder(z, meta, recorder)
        rows = rec.arrays()
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise RunDirError(f"checkpoint {str(path)!r}: expected a consistent checkpoint, got "
                          f"unreadable records ({type(exc).__name__}: {exc})") from None
    encoding.check_records(path, state, rows, z)
    return Checkpoint(state, rng_of(path, meta), rec, int(meta["next_increment"]),
                      float(meta["elapsed"]), meta.get("scene"), meta.get("run_id"), manifest)


class Checkpointer:
    """Observer writing :func:`save` checkpoints by count or by time.

    Parameters
    ----------
    path : path of the checkpoint folder (``checkpoint/`` of a run directory)
    rng : the run's generator (its state is saved, never drawn from)
    recorder : the run's :class:`~trisplit.engine.records.Recorder`
    every : int
        Checkpoint after every ``every``-th increment; 0 = not by count.
    seconds : float
        Checkpoint when this much wall time has passed since the last one,
        and 9 times what the last one took to write; 0 = not by time.
    elapsed : float
        Wall time of the run before this session (a resumed run).
    scene : dict, optional
        The scene as run, stored to check a resume against ``scene.toml``.
    run_id : str, optional
        The run's id (:func:`trisplit.model.run.run_id`), stored likewise.
    manifest : dict, optional
        The manifest of the checkpoint a resumed run was loaded from
        (:attr:`Checkpoint.manifest`): the checkpoints of this session append
        to it. Without, the first one writes the folder afresh.
    """

    def __init__(self, path, rng, recorder: Recorder, every: int = 0, seconds: float = 0.0,
                 elapsed: float = 0.0, scene: dict | None = None, clock=time.monotonic,
                 run_id: str | None = None, manifest: dict | None = None):
        self.path, self.rng, self.recorder = Path(path), rng, recorder
        self.store = Store(self.path, manifest)
        self.run_id = run_id
        self.every, self.seconds = int(every), float(seconds)
        self.clock, self.scene = clock, scene
        self.elapsed0 = float(elapsed)
        self.t0 = self.last = clock()
        self.cost = 0.0  # seconds the last save took
        self.written = 0
        self.stop_signal = None  # set by trisplit.io.interrupt: save and stop after this increment

    def on_increment(self, state, row) -> None:
        """Save a checkpoint if ``every`` increments or ``seconds`` have passed."""
        now = self.clock()
        by_count = self.every > 0 and row.increment % self.every == 0
        # by time: at least ``seconds`` apart, and at least 9x the last save's
        # own time, so that saving a big state (~9 GB at 10^8 grains) never
        # takes more than a tenth of the run
        by_time = self.seconds > 0 and now - self.last >= max(self.seconds, 9 * self.cost)
        if by_count or by_time:
            save(self.path, state, self.rng, self.recorder, row.increment + 1,
                 self.elapsed0 + now - self.t0, self.scene, self.run_id, self.store)
            self.last = self.clock()
            self.cost = self.last - now
            self.written += 1
        if self.stop_signal is not None:
            self._stop(state, row, saved=by_count or by_time)

    def _stop(self, state, row, saved: bool) -> None:
        """Checkpoint after ``row`` (unless just done), then raise ``RunInterrupted``."""
        from trisplit.io.interrupt import RunInterrupted

        if not saved:
            try:
                save(self.path, state, self.rng, self.recorder, row.increment + 1,
                     self.elapsed0 + self.clock() - self.t0, self.scene, self.run_id, self.store)
            except (OSError, MemoryError, CapacityError) as exc:
                raise RunInterrupted(self.stop_signal, f"trisplit: interrupted after increment "
                                     f"{row.increment}: no checkpoint could be written ({exc}); the "
                                     f"last one, if any, is kept") from None
        raise RunInterrupted(self.stop_signal, f"trisplit: interrupted after increment {row.increment}: "
                             f"checkpoint written to {str(self.path)!r}; continue with: trisplit run "
                             f"--resume {str(self.path.parent)!r}")

    def on_end(self, state, reason: str) -> None:
        """Nothing: a finished run removes its checkpoint."""
