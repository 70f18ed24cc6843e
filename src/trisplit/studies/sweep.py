"""Parameter sweeps on Dask's distributed scheduler.

A sweep file (:mod:`trisplit.studies.sweep_file`) expands into runs; each run is a
task on a Dask cluster and streams back into a results table, one row each.

**Tasks.** Each run is submitted with an explicit Dask key built from a hash
of its resolved scene (seed included), so identical scenes share a key and
different seeds never do.

**Table.** ``results.csv`` (always; ``results.parquet`` too when pyarrow is
installed) in the output directory, rewritten atomically at most once a
second while runs arrive and once at the end. Rerunning the sweep into the
same directory skips every run already in the table. A worker that dies
loses only the runs it held; Dask reschedules them (and a run that kills
``distributed.scheduler.allowed-failures`` workers is resubmitted once more).
``sweep.json`` records the sweep as resolved; ``timing.json`` the wall time.

Columns: ``run_id``, one per axis (the resolved scene value), ``seed``,
``grains``, ``increments``, ``sigma``, ``stop_reason``, ``D``, ``A``,
``D_levels``, ``D_r2`` (eq. 25 fit, :func:`trisplit.analysis.fractal.fractal_dimension`,
exactly as in the run's ``summary.json``), ``D_pop`` (the same fit with
``skip_empty=True``, started at the coarsest populated level: defined after
every full-size grain has broken), ``Lambda``, ``Lambda_lnsigma_from``,
``Lambda_lnsigma_to`` (compression index ``-de/d ln sigma`` and the
``ln sigma`` range it is fitted over, :func:`trisplit.analysis.compression.compression_fit`:
over ``sigma/sigma0 >= 1``, exactly the run's ``summary.json``
``compression_index``), ``e`` (final voids
ratio), ``U`` (final uniformity), ``wall_time_s``, ``set`` and ``error``
(a run the model refuses, e.g. a depth-limit error, is kept as a row with the
message and no figures: it would fail again).
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.errors import TrisplitError
from trisplit.io.files import atomic_write, read_table, read_text, write_json
from trisplit.model.scene import Scene
from trisplit.studies.sweep_file import COLUMNS, Run, Sweep, SweepError, load_sweep

__all__ = ["SweepError", "Sweep", "Run", "SweepResult", "load_sweep", "run_sweep",
           "connect", "read_table", "COLUMNS"]

_FLUSH_SECONDS = 1.0


def _shared_scene(scene: dict, share_gb: float | None) -> dict:
    """``scene`` with the worker's share of the sweep's memory as its cap, if it has none."""
    from trisplit.engine.memory import ENV_MAX_MEMORY

    out = scene.get("output", {})
    if share_gb is None or out.get("max_memory_gb") is not None or os.environ.get(ENV_MAX_MEMORY):
        return scene
    return {**scene, "output": {**out, "max_memory_gb": share_gb}}


def _run_task(scene: dict, meta: dict) -> dict:
    """Run one scene on a worker and return its table row.

    Every exception becomes the row's ``error`` (the sweep goes on); a
    :class:`~trisplit.errors.CapacityError` under a cap the sweep set (its
    share of the machine's memory) is marked transient, to be retried.
    """
    from trisplit.model.run import simulate

    meta = dict(meta)
    share = meta.pop("share_gb", None)
    row = {**meta}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e < 0 is in the table (e); not a worker's log
            result = simulate(Scene.from_dict(_shared_scene(scene, share), meta.get("name", "scene")))
            s = result.summary
    except Exception as exc:  # noqa: BLE001 - one bad row must not end the sweep
        row.update({c: "" for c in COLUMNS if c not in ("set",)})
        kind = type(exc).__name__ if isinstance(exc, TrisplitError) else \
            f"unexpected {type(exc).__name__}"
        row.update(error=f"{kind}: {str(exc)[:500]}", wall_time_s=time.perf_counter() - t0)
        if isinstance(exc, MemoryError) and not (scene.get("output", {}).get("max_memory_gb")):
            row["_transient"] = True
        return row
    series = result.series
    lam, lo, hi = analysis.compression_fit(series["sigma"], series["voids_ratio"])
    row.update({
        "grains": s["grains"], "increments": s["increments"], "sigma": s["sigma"],
        "stop_reason": s["stop_reason"], "D": s["fractal_dimension"],
        "A": s["fractal_intercept"], "D_levels": "{}-{}".format(*s["fractal_levels"]),
        "D_r2": s["fractal_r2"],
        "D_pop": result.geometry.fractal_dimension(s["level_counts"], skip_empty=True).D,
        "Lambda": lam, "Lambda_lnsigma_from": lo,
        "Lambda_lnsigma_to": hi, "e": s["voids_ratio"], "U": s["uniformity"],
        "wall_time_s": round(result.wall_time, 4), "error": "",
    })
    return row


def _cell(value) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


class _Table:
    """The results table: rows by run id, written whole and atomically."""

    def __init__(self, out: Path, columns: list[str], order: dict[str, int]):
        self.csv = out / "results.csv"
        self.columns = columns
        self.order = order
        self.rows: dict[str, dict] = {}
        self.dirty = False
        self.last = 0.0
        existing = [r for r in read_table(self.csv) if r.get("run_id")]
        if existing and list(existing[0]) != columns:
            raise SweepError(f"{self.csv}: expected columns {columns}, got {list(existing[0])}; "
                             f"this directory holds a different sweep (pass another out directory)")
        for row in existing:
            self.rows[row["run_id"]] = row

    def add(self, row: dict) -> None:
        self.rows[row["run_id"]] = row
        self.dirty = True
        if time.monotonic() - self.last >= _FLUSH_SECONDS:
            self.flush()

    def flush(self, parquet: bool = False) -> None:
        if self.dirty or not self.csv.exists():
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(self.columns)
            rank = lambda rid: (self.order.get(rid, len(self.order)), rid)  # noqa: E731
            for rid in sorted(self.rows, key=rank):
                w.writerow([_cell(self.rows[rid].get(c, "")) for c in self.columns])
            atomic_write(self.csv, buf.getvalue().encode())
            self.dirty = False
            self.last = time.monotonic()
        if parquet:
            _write_parquet(self.csv)


def _write_parquet(csv_path: Path) -> Path | None:
    try:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError:
        return None
    table = pacsv.read_csv(csv_path, convert_options=pacsv.ConvertOptions(
        column_types={"run_id": "string", "D_levels": "string", "set": "string",
                      "error": "string", "stop_reason": "string"}))
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return atomic_write(csv_path.with_suffix(".parquet"), buf.getvalue())


@contextmanager
def connect(address: str | None = None, n_workers: int | None = None):
    """A Dask client, as a context manager.

    To ``address``, to dask's ``scheduler-address`` config
    (``DASK_SCHEDULER_ADDRESS``), or else to a local cluster started here with
    one single-threaded worker process per core (``n_workers``).

    Connecting gives up after dask's ``distributed.comm.timeouts.connect``.
    """
    import dask
    from dask.distributed import Client, LocalCluster

    address = address or dask.config.get("scheduler-address", None)
    if address:
        try:
            client = Client(address)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"address {address!r}: expected a reachable Dask scheduler, "
                             f"got {type(exc).__name__}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    out: Path
    table: Path
    total: int
    skipped: int
    ran: int
    resubmitted: int
    wall_time: float
    workers: int


def run_sweep(sweep: Sweep, out: str | Path, client=None, address: str | None = None,
              n_workers: int | None = None, progress: bool = False,
              on_result: Callable[[dict, int, int], None] | None = None,
              max_resubmits: int = 1) -> SweepResult:
    """Run every run of ``sweep`` not yet in ``out/results.csv`` on Dask.

    Parameters
    ----------
    sweep : Sweep
    out : directory for ``results.csv``, ``results.parquet``, ``sweep.json``
        and ``timing.json``
    client : an existing ``distributed.Client``; else :func:`connect` is used
        with ``address`` and ``n_workers``
    progress : show a tqdm bar of finished runs on stderr
    on_result : called as ``on_result(row, finished, total)`` after each run
    max_resubmits : resubmissions of a run whose workers all died
        (``KilledWorker``)
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"out {str(out)!r}: expected a directory, got a file")
    out.mkdir(parents=True, exist_ok=True)
    manifest = sweep.manifest()
    old = out / "sweep.json"
    if old.exists():
        try:
            previous = json.loads(read_text(old, 64 << 20))
        except (OSError, ValueError, RecursionError) as exc:
            raise SweepError(f"{str(old)!r}: expected the sweep.json of a sweep, got "
                             f"{type(exc).__name__}: {str(exc)[:200]}") from None
        if not isinstance(previous, dict) or previous.get("base_scene") != manifest["base_scene"]:
            raise SweepError(f"{old}: expected the base scene of this sweep, got a different "
                             f"one (pass another out directory)")
    runs = sweep.runs()
    table = _Table(out, sweep.columns, {r.run_id: r.index for r in runs})
    write_json(old, manifest)
    todo = [r for r in runs if r.run_id not in table.rows]
    skipped = len(runs) - len(todo)
    t0 = time.perf_counter()
    if not todo:
        counts = (0, 0, 0)
        table.flush(parquet=True)
    elif client is None:
        with connect(address, n_workers) as own:
            counts = _execute(own, sweep, todo, table, skipped, len(runs), progress,
                              on_result, max_resubmits, local=True)
    else:
        counts = _execute(client, sweep, todo, table, skipped, len(runs), progress,
                          on_result, max_resubmits)
    wall = time.perf_counter() - t0
    ran, resubmitted, workers = counts
    write_json(out / "timing.json", {"wall_time_s": round(wall, 2), "runs": ran,
                                     "skipped": skipped, "workers": workers})
    return SweepResult(out, table.csv, len(runs), skipped, ran, resubmitted, wall, workers)


def _memory_share(workers: int) -> float | None:
    """Each worker's share (GB) of the memory free now, so that together they fit (16.3).

    Only for workers on this machine (a local cluster); ``None`` when the
    memory is unknown or a cap is set in the environment.
    """
    from trisplit.engine.memory import ENV_MAX_MEMORY, available_bytes

    avail = available_bytes()
    if avail is None or os.environ.get(ENV_MAX_MEMORY) or workers < 1:
        return None
    return max(avail / workers / 1e9, 1e-3)


def _execute(client, sweep, todo, table, skipped, total, progress, on_result, max_resubmits,
             local=False):
    from dask.distributed import as_completed
    from distributed import KilledWorker

    workers = len(client.scheduler_info().get("workers", {}))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=skipped, unit="run", desc=f"sweep {sweep.name}",
                   dynamic_ncols=True)

    share = _memory_share(workers) if local else None

    def submit(run: Run, attempt: int):
        meta = {"run_id": run.run_id, **run.values, "seed": run.seed,
                "set": " ".join(run.set_args), "name": sweep.base_name,
                # a retry is judged against the memory free then, not the share
                "share_gb": share if attempt == 0 else None}
        key = run.key if attempt == 0 else f"{run.key}-resubmit{attempt}"
        return client.submit(_run_task, run.scene, meta, key=key)

    by_key = {}
    pending = {}
    attempts: dict[str, int] = {}
    for run in todo:
        fut = submit(run, 0)
        by_key[fut.key] = run
        pending[fut.key] = fut
    done = skipped
    ran = resubmitted = 0
    queue = as_completed(list(pending.values()))
    try:
        for fut in queue:
            run = by_key.pop(fut.key)
            pending.pop(fut.key, None)
            n = attempts.get(run.run_id, 0)
            if fut.status == "error":
                exc = fut.exception()
                row = {"run_id": run.run_id, **run.values, "seed": run.seed,
                       "set": " ".join(run.set_args), "_transient": isinstance(exc, KilledWorker),
                       "error": f"failed on a worker: {type(exc).__name__}: {str(exc)[:300]}"}
            else:
                row = fut.result()
            if row.pop("_transient", False) and n < max_resubmits:
                attempts[run.run_id] = n + 1
                resubmitted += 1
                again = submit(run, n + 1)
                by_key[again.key] = run
                pending[again.key] = again
                queue.add(again)
                continue
            row.pop("name", None)
            fut.release()
            table.add(row)
            done += 1
            ran += 1
            if bar is not None:
                bar.update(1)
            if on_result is not None:
                on_result(row, done, total)
    finally:
        if pending:
            client.cancel(list(pending.values()))
        table.flush(parquet=True)
        if bar is not None:
            bar.close()
    return ran, resubmitted, workers
