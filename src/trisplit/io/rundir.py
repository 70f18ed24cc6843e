"""A run directory: the files of one run; :class:`RunDir` alone knows their layout.

The run directory holds (DESIGN.md, product contract):

* ``summary.json``: final figures, the seed and the resolved scene;
* ``series.csv``: one row per increment (``increment, sigma, grains,
  splits, rounds, new_surface, voids_ratio, uniformity``);
* ``levels.csv``: counts per level at each snapshot ``A, B, C, ...``;
* ``distributions.csv``: per snapshot and level, ``d`` (mm), ``N(L >= d)``,
  % by number larger and % finer by mass (Fig. 5(a)-(d));
* ``fits.csv``: per snapshot, ``D`` and ``A`` of eq. (25) and the levels fitted;
* ``snapshots/<label>.npz``: grain geometry at each snapshot, if the scene
  asks for it (``[output] geometry``);
* ``grains.npz``: every node of the split tree (level, parent, birth
  increment, exact lattice geometry), if ``[output] state``;
* ``scene.toml``: the scene as run, written first; ``timing.json``: wall time;
* ``checkpoint/`` while the run is going (:mod:`trisplit.io.checkpoint`),
  removed once ``summary.json`` is written;
* ``stopped.json`` instead of ``summary.json`` if the run stopped on an
  error (depth or memory limit): the partial files are kept.
* ``figures/``: Fig. 1, the Fig. 5/6 panels and the Fig. 7 array (PNG and
  SVG), if ``[output] figures``; ``export/``: what ``trisplit export`` writes.
* ``.trisplit.lock``: held while a run writes (:mod:`trisplit.io.ownership`).

One directory holds one run: a new run refuses a directory holding another
unless asked to overwrite it, and the files carry the run id
(:func:`trisplit.model.run.run_id`) that readers check.

:func:`write_run` writes a :class:`~trisplit.model.run.Run`;
:func:`trisplit.io.run_reader.open_run` (``ts.open_run``) reads one back with
the same ``summary``, ``series``, ``levels``, tables and frames. Running with
checkpoints and resuming (``run_scene``, ``resume_run``, ``read_run_scene``)
is :mod:`trisplit.io.runner`'s.

Examples
--------
>>> import tempfile
>>> from trisplit.model.run import simulate
>>> from trisplit.model.scene import Scene
>>> from trisplit.io.run_reader import open_run
>>> run = simulate(Scene.from_dict({"loading": {"sigma_max": 1.5}}))
>>> again = open_run(run.write(tempfile.mkdtemp()))
>>> again.summary == run.summary, [s.label for s in again.snapshots]
(True, ['A', 'B', 'C'])
"""

from __future__ import annotations

import csv
import io
import json
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import tomli_w

from trisplit.engine.records import Snapshot
from trisplit.errors import RunDirError
from trisplit.io.checkpoint import CHECKPOINT, LEGACY
from trisplit.io.checkpoint_store import remove as remove_checkpoint
from trisplit.io.files import (
    atomic_write,
    check_regular,
    guard_bytes,
    read_npz,
    read_text,
    write_csv,
    write_json,
    write_npz,
)
from trisplit.io.ownership import clear_run, lock, run_files
from trisplit.io.run_checks import check_summary, check_tables
from trisplit.io.run_tables import SERIES_COLUMNS, write_tables
from trisplit.model.run import Run, run_id
from trisplit.model.scene import Scene, load_scene

__all__ = ["RunDir", "write_run", "snapshot_order", "SERIES_COLUMNS", "STOPPED"]

STOPPED = "stopped.json"

_INT_COLUMNS = ("increment", "grains", "splits", "rounds")
_SUMMARY_KEYS = ("grains", "increments", "stop_reason", "sigma_start", "scene", "level_counts")
# no file of a run directory is read if larger (a crafted one must not exhaust memory)
_MAX_FILE = 16 << 30
# state and snapshot files whose arrays are all smaller are written two at a time
_PARALLEL_BELOW = 64 << 20
# the final grains' columns, as in snapshots/<label>.npz (trisplit.engine.records); the arrays
# of grains.npz, of which the final grains need all but child
GRAIN_COLUMNS = ("node", "rx", "ry", "dirs", "level", "coordination", "parent", "birth")
_GRAIN_KEYS = ("leaves", "rx", "ry", "dirs", "level", "cnt", "child", "parent", "birth", "specimen")
_FINAL_KEYS = ("leaves", "rx", "ry", "dirs", "level", "cnt", "parent", "birth")


def snapshot_order(label: str) -> tuple[int, str]:
    """Sort key of snapshot labels: ``A .. Z, AA, AB, ...``.

    Examples
    --------
    >>> sorted(["AA", "B", "Z", "A"], key=snapshot_order)
    ['A', 'B', 'Z', 'AA']
    """
    return len(label), label


class RunDir:
    """The files of one run directory, by name; reading and writing them.

    Examples
    --------
    >>> d = RunDir("trisplit-out")
    >>> d.summary.name, d.snapshot("B").as_posix()
    ('summary.json', 'trisplit-out/snapshots/B.npz')
    """

    SCENE, SUMMARY, SERIES, LEVELS = "scene.toml", "summary.json", "series.csv", "levels.csv"
    DISTRIBUTIONS, FITS, GRAINS = "distributions.csv", "fits.csv", "grains.npz"
    CHECKPOINT, STOPPED, TIMING = CHECKPOINT, STOPPED, "timing.json"
    SNAPSHOTS, FIGURES, EXPORT = "snapshots", "figures", "export"

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    # -- names -------------------------------------------------------------
    scene = property(lambda self: self.path / self.SCENE)
    summary = property(lambda self: self.path / self.SUMMARY)
    series = property(lambda self: self.path / self.SERIES)
    levels = property(lambda self: self.path / self.LEVELS)
    grains = property(lambda self: self.path / self.GRAINS)
    checkpoint = property(lambda self: self.path / self.CHECKPOINT)
    stopped = property(lambda self: self.path / self.STOPPED)
    figures = property(lambda self: self.path / self.FIGURES)
    export = property(lambda self: self.path / self.EXPORT)

    @property
    def geometry(self):
        """The run's :class:`~trisplit.engine.geometry.Geometry` (``[specimen] dim`` of scene.toml)."""
        if "_geometry" not in self.__dict__:
            from trisplit.engine.geometry import GEOMETRIES

            sp = self.read_scene_dict().get("specimen", {}) if self.scene.is_file() else {}
            dim = sp.get("dim", 2) if isinstance(sp, dict) else None
            if type(dim) is not int or dim not in GEOMETRIES:
                raise RunDirError(f"{str(self.scene)!r}: expected specimen.dim in "
                                  f"{sorted(GEOMETRIES)}, got {dim!r}")
            self._geometry = GEOMETRIES[dim]
        return self._geometry

    def snapshot(self, label: str) -> Path:
        """``snapshots/<label>.npz``; a label is ``A .. Z, AA, ...`` (never a path)."""
        if not (isinstance(label, str) and 0 < len(label) <= 8 and label.isascii()
                and label.isalpha() and label.isupper()):
            raise RunDirError(f"snapshot {str(label)[:40]!r}: expected a label A, B, ..., "
                              f"Z, AA, ... (letters only)")
        return self.path / self.SNAPSHOTS / f"{label}.npz"

    def snapshot_labels(self) -> list[str]:
        """Labels of the snapshots with geometry on disk, ``A, B, ..., Z, AA, ...``."""
        return sorted((p.stem for p in (self.path / self.SNAPSHOTS).glob("*.npz")),
                      key=snapshot_order)

    def require(self, name: str, what: str = "a run directory", hint: str = "") -> Path:
        """``path / name``, or a :class:`RunDirError` saying which of the two is missing."""
        if not self.path.is_dir():
            raise RunDirError(f"expected {what}, got "
                              f"{'a file' if self.path.exists() else 'no such directory'}",
                              value=str(self.path))
        file = self.path / name
        if not file.is_file():
            raise RunDirError(f"expected {what} with {name}, got none{hint}", value=str(self.path))
        return file

    # -- reading -----------------------------------------------------------
    def read_scene(self) -> Scene:
        """The scene as run (``scene.toml``)."""
        path = self.require(self.SCENE)
        try:
            check_regular(path, 1 << 20, inside=True)
        except (OSError, ValueError) as exc:
            raise RunDirError(f"{str(path)!r}: expected a TOML scene, got {exc}") from None
        return load_scene(path)

    def lattice(self, scene: Scene | None = None) -> tuple[int, int, np.ndarray]:
        """``(S, deepest level, box)`` of the run's exact lattice, from its (checked) scene.

        ``box`` is the specimen's extent in lattice units per axis; every
        stored vertex lies in ``0..box`` and every level in ``0..deepest``.
        """
        scene = scene if scene is not None else self.read_scene()
        from trisplit.engine.geometry import geometry_of

        geo = geometry_of(scene)
        sp = scene.specimen
        S = int(geo.specimen(sp).S)
        dims = (sp.nx, sp.ny, sp.nz) if geo.dim == 3 else (sp.nx, sp.ny)
        return S, int(geo.max_level(sp)), np.array(dims, np.int64) << S

    def read_scene_dict(self) -> dict:
        """``scene.toml`` as a plain dict (no check)."""
        try:
            return tomllib.loads(read_text(self.require(self.SCENE), 1 << 20, inside=True))
        except (tomllib.TOMLDecodeError, OSError, ValueError) as exc:
            raise RunDirError(f"{str(self.scene)!r}: expected a TOML scene, got "
                              f"{type(exc).__name__}: {exc}") from None

    def read_summary(self, hint: str = "") -> dict:
        """``summary.json`` (a finished run)."""
        path = self.require(self.SUMMARY, "a finished trisplit run directory", hint)
        try:
            summary = json.loads(read_text(path, 64 << 20, inside=True))
        except (OSError, ValueError, RecursionError) as exc:
            raise RunDirError(f"{str(path)!r}: expected JSON, got {type(exc).__name__}: "
                              f"{exc}") from None
        missing = [k for k in _SUMMARY_KEYS if not isinstance(summary, dict) or k not in summary]
        if missing or not isinstance(summary["scene"], dict):
            raise RunDirError(f"{str(path)!r}: expected a trisplit summary with "
                              f"{', '.join(_SUMMARY_KEYS)}, got "
                              f"{'no ' + ', '.join(missing) if missing else 'a bad scene'}")
        self.check_run_id(summary.get("run_id"), self.SUMMARY)
        return check_summary(summary, str(path))

    def _csv(self, name: str) -> tuple[list[str], list[list[str]]]:
        path = self.require(name)
        try:
            size = check_regular(path, 1 << 30, inside=True)
            guard = guard_bytes()
            if guard is not None and 16 * size > guard:  # parsed rows take ~16x the text
                raise MemoryError(f"{size} bytes of text, more than the memory guard allows "
                                  f"({guard} bytes, TRISPLIT_MAX_MEMORY_GB or MemAvailable)")
            rows = list(csv.reader(io.StringIO(read_text(path, 1 << 30, inside=True),
                                               newline="")))
        except (OSError, ValueError, csv.Error, MemoryError) as exc:
            raise RunDirError(f"{str(path)!r}: expected a readable CSV, got {exc}") from None
        if not rows:
            raise RunDirError(f"{str(path)!r}: expected a CSV with a header, got an empty file")
        return rows[0], rows[1:]

    def read_series(self) -> dict[str, np.ndarray]:
        """The columns of ``series.csv`` (counts as int64, the rest float64)."""
        head, rows = self._csv(self.SERIES)
        if head != SERIES_COLUMNS:
            raise RunDirError(f"{str(self.series)!r}: expected the columns "
                              f"{', '.join(SERIES_COLUMNS)}, got {', '.join(head)[:200]!r}")
        try:
            return {h: np.array([r[i] for r in rows], dtype=np.float64).astype(
                np.int64 if h in _INT_COLUMNS else np.float64) for i, h in enumerate(head)}
        except (ValueError, IndexError, OverflowError) as exc:
            raise RunDirError(f"{str(self.series)!r}: unreadable records ({exc})") from None

    def read_tables(self, summary: dict, levels: bool = True) -> tuple[dict[str, np.ndarray],
                                                                      list[Snapshot]]:
        """``series.csv`` and ``levels.csv``, checked to be the run's (:func:`check_tables`).

        Without ``levels`` a missing ``levels.csv`` is no error (the frames' readers do not need it).
        """
        series = self.read_series()
        snaps = self.read_levels() if levels or self.levels.is_file() else []
        check_tables(self, summary, series, snaps)
        return series, snaps

    def read_levels(self) -> list[Snapshot]:
        """The snapshots of ``levels.csv`` (counts per level; no geometry)."""
        head, rows = self._csv(self.LEVELS)
        lev = [i for i, h in enumerate(head) if h.startswith("level_")]
        try:
            return [Snapshot(r[0], int(r[1]), float(r[2]),
                             np.array([int(r[i]) for i in lev], dtype=np.int64)) for r in rows]
        except (ValueError, IndexError, OverflowError) as exc:
            raise RunDirError(f"{str(self.levels)!r}: unreadable records ({exc})") from None

    def read_snapshot(self, label: str) -> tuple[int, float, dict[str, np.ndarray]]:
        """``(increment, sigma, columns)`` of ``snapshots/<label>.npz`` (the geometry's columns)."""
        path = self.snapshot(label)
        names = self.geometry.grain_columns
        bounds = self.lattice()
        try:
            z = read_npz(path, _MAX_FILE, inside=True)
            cols = _grain_columns(z, names, self.geometry, bounds)
            inc, sig = np.asarray(z["increment"]).reshape(-1), np.asarray(z["sigma"]).reshape(-1)
            if inc.size != 1 or inc.dtype.kind not in "iu" or sig.size != 1 \
                    or sig.dtype.kind != "f" or not np.isfinite(sig[0]) or inc[0] < 0 or sig[0] < 0:
                raise ValueError("increment, sigma: expected an integer >= 0 and a finite stress")
            out = int(inc[0]), float(sig[0]), cols
        except (OSError, ValueError, KeyError, IndexError, TypeError, MemoryError,
                zipfile.BadZipFile) as exc:
            raise RunDirError(f"snapshot {label!r} in {str(self.path)!r}: expected an npz "
                              f"with {', '.join(names)}; got {type(exc).__name__}: "
                              f"{exc}") from None
        self.check_run_id(z.get("run_id"), f"{self.SNAPSHOTS}/{label}.npz")
        return out

    def read_grains(self, keys=None) -> dict[str, np.ndarray]:
        """The arrays of ``grains.npz`` (the split tree and ``specimen``; only ``keys`` if given)."""
        need = _GRAIN_KEYS if keys is None else tuple(keys)
        try:
            z = read_npz(self.grains, _MAX_FILE, None if keys is None else {*need, "specimen", "run_id"},
                         inside=True)
            if z["specimen"].shape != (4,) or z["specimen"].dtype.kind != "i" \
                    or "leaves" in need and z["leaves"].ndim != 1:
                raise ValueError("specimen: expected 4 integers; leaves: node ids")
            nodes = [k for k in _GRAIN_KEYS if k in need and k not in ("leaves", "specimen")]
            n = z[nodes[0]].shape[0] if nodes else None
            if any(z[k].shape[:1] != (n,) for k in nodes) or "leaves" in need and n is not None \
                    and z["leaves"].size and not (0 <= z["leaves"].min() <= z["leaves"].max() < n):
                raise ValueError("node columns of unequal length or leaves out of range")
            _, deepest, box = self.lattice()
            kinds = {"rx": (0, int(box[0])), "ry": (0, int(box[1])), "dirs": (0, 7),
                     "level": (0, deepest), "child": (-1, n), "parent": (-1, n), "birth": (0, None),
                     "cnt": (0, None)}
            for k in nodes:
                a = z[k]
                if a.dtype.kind not in "iu" or a.shape[1:] != ((3,) if k == "cnt" else ()):
                    raise ValueError(f"{k}: expected {n} rows of integers"
                                     f"{' (3 per row)' if k == 'cnt' else ''}, got {a.dtype} {a.shape}")
                lo, hi = kinds.get(k, (None, None))
                if a.size and lo is not None and (int(a.min()) < lo or hi is not None and int(a.max()) > hi):
                    raise ValueError(f"{k}: expected values in {lo}..{'' if hi is None else hi}, got "
                                     f"{int(a.min())}..{int(a.max())} (a damaged or crafted file)")
        except (OSError, ValueError, KeyError, TypeError, MemoryError, zipfile.BadZipFile) as exc:
            raise RunDirError(f"{str(self.grains)!r}: expected the grain columns (leaves, rx, "
                              f"ry, dirs, level, cnt, parent, birth, specimen), got "
                              f"{type(exc).__name__}: {exc}") from None
        self.check_run_id(z.pop("run_id", None), self.GRAINS)
        return z

    def final_grains(self) -> dict[str, np.ndarray]:
        """The live grains of ``grains.npz`` as snapshot columns (the geometry's ``grain_columns``).

        A 2D ``grains.npz`` holds the whole split tree, whose live rows are
        taken; a 3D one holds the live grains' columns themselves.
        """
        if not self.geometry.tree_state:
            names = self.geometry.grain_columns
            try:
                bounds = self.lattice()
                z = read_npz(self.grains, _MAX_FILE, {*names, "run_id"}, inside=True)
                cols = _grain_columns(z, names, self.geometry, bounds)
            except (OSError, ValueError, KeyError, TypeError, MemoryError,
                    zipfile.BadZipFile) as exc:
                raise RunDirError(f"{str(self.grains)!r}: expected the grain columns "
                                  f"({', '.join(names)}), got {type(exc).__name__}: {exc}") from None
            self.check_run_id(z.get("run_id"), self.GRAINS)
            return cols
        z = self.read_grains(_FINAL_KEYS)
        try:
            ids = z.pop("leaves")
            out, at = {"node": ids}, ids.astype(np.intp)  # one index conversion, not seven
            for k in ("rx", "ry", "dirs", "level", "parent", "birth"):
                out[k] = z.pop(k)[at]  # each node column freed once its rows are taken
            c = z.pop("cnt")[at]  # C = cnt.sum(axis=1), as int64
            out["coordination"] = c[:, 0].astype(np.int64) + c[:, 1] + c[:, 2]
            return {k: out[k] for k in GRAIN_COLUMNS}
        except (KeyError, IndexError) as exc:
            raise RunDirError(f"{str(self.grains)!r}: expected the final grain columns, got "
                              f"{type(exc).__name__}: {exc}") from None

    # -- writing -----------------------------------------------------------
    def start(self, overwrite: bool = False) -> None:
        """Make the directory for a new run; refuse one holding another run unless ``overwrite``.

        With ``overwrite`` what the old run wrote is removed first
        (:func:`trisplit.io.ownership.clear_run`), so no old file can pass
        for one of the new run.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        held = run_files(self.path)
        if held and not overwrite:
            raise RunDirError(f"expected a new or empty run directory, got one holding another "
                              f"run ({', '.join(held[:3])}{', ...' if len(held) > 3 else ''})",
                              argument="out", value=str(self.path), spaced=True,
                              remedy=("overwrite=True replaces it", "--overwrite replaces it"))
        clear_run(self.path)

    def run_id(self) -> str | None:
        """The id of the run in this directory (from ``scene.toml``), or ``None`` without one."""
        if "_run_id" not in self.__dict__:
            self._run_id = run_id(self.read_scene_dict()) if self.scene.is_file() else None
        return self._run_id

    def check_run_id(self, found, name: str) -> None:
        """Refuse a file whose stamped run id is not this directory's (absent: an older run)."""
        found = None if found is None else str(np.asarray(found).reshape(-1)[0]) \
            if isinstance(found, np.ndarray) else str(found)
        want = self.run_id()
        if found is not None and want is not None and found != want:
            raise RunDirError(f"{str(self.path / name)!r}: expected a file of the run in "
                              f"scene.toml (run id {want}), got one of another run ({found})")

    def clean_partial(self) -> None:
        """Remove temporary files a crash cut short (their final name was never given).

        A checkpoint cut short needs nothing removed: its manifest was not
        written, so the last one stands (:mod:`trisplit.io.checkpoint_store`).
        """
        for tmp in [*self.path.glob(".*.tmp"), *self.path.glob(f"{self.SNAPSHOTS}/.*.tmp"),
                    *self.path.glob(f"{self.CHECKPOINT}/.*.tmp")]:
            tmp.unlink()

    def has_checkpoint(self) -> bool:
        """Whether :attr:`checkpoint` holds a complete checkpoint to resume from."""
        from trisplit.io.checkpoint import exists

        return exists(self.checkpoint)

    def write_scene(self, scene: Scene) -> None:
        """``scene.toml``: the scene as run (written first, so the run can be resumed)."""
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write(self.scene, tomli_w.dumps(scene.to_dict()).encode())

    def write_results(self, run: Run) -> None:
        """Every file of ``run`` but ``scene.toml`` and ``summary.json``, in either dimension."""
        write_tables(self, run)
        from trisplit.model import mixture  # graded or mixed runs only: other runs as before

        if mixture.reports(run):
            _write_mixture(self, run, mixture)
        rid = {"run_id": np.array(run_id(run.scene.to_dict()))}
        mark = dict(run.geometry.file_keys)
        files = [(self.snapshot(sn.label), {**sn.geometry, "increment": np.int64(sn.increment),
                                            "sigma": np.float64(sn.sigma), **mark, **rid})
                 for sn in run.snapshots if sn.geometry is not None]
        if run.scene.output.state and run.state is not None:
            files.append((self.grains, {**run.state.columns(), **mark,
                                        "specimen": run.state.specimen_record(), **rid}))
        # small files are compressed two at a time (zlib lets go of the GIL; the same bytes);
        # large ones one after the other, so that one compressed file at a time is in memory
        if files and max(sum(a.nbytes for a in z.values()) for _, z in files) < _PARALLEL_BELOW:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(2) as pool:
                list(pool.map(lambda f: write_npz(*f), files))
        else:
            for path, arrays in files:
                write_npz(path, arrays)
        write_json(self.path / self.TIMING, {"wall_time_s": round(run.wall_time, 3)})

    def write_summary(self, summary: dict) -> None:
        """``summary.json``, written last: its presence says the run is complete."""
        write_json(self.summary, summary)

    def write_stopped(self, info: dict) -> None:
        """``stopped.json``: why a run stopped on an error."""
        write_json(self.stopped, info)

    def finish(self) -> None:
        """A complete run: no checkpoint, no ``stopped.json``."""
        remove_checkpoint(self.checkpoint)
        (self.path / LEGACY).unlink(missing_ok=True)
        self.stopped.unlink(missing_ok=True)


def _write_mixture(d: RunDir, run: Run, mixture) -> None:
    """``initial_grading.csv``, ``breakage.csv``, ``species.csv``: :mod:`trisplit.model.mixture`."""
    from trisplit.model.initial import GRADING_COLUMNS

    tables = [("breakage.csv", mixture.breakage_table(run), mixture.BREAKAGE_COLUMNS)]
    if run.initial is not None:
        tables.append(("initial_grading.csv", run.initial.rows(), GRADING_COLUMNS))
    if run.scene.species:
        tables.append(("species.csv", mixture.species_table(run), mixture.SPECIES_COLUMNS))
    for name, table, columns in tables:
        write_csv(d.path / name, columns, zip(*(table[c] for c in columns)))


def _grain_columns(z, names: tuple, geometry, bounds=None) -> dict[str, np.ndarray]:
    """The columns ``names`` of an npz: integers, one row per grain (vertices ``(n, 4, 3)`` in 3D).

    With ``bounds`` (:meth:`RunDir.lattice`) every value is also checked to
    lie where the run's lattice can put it: levels ``0..deepest``, vertices
    and corners inside the specimen's box, directions ``0..7``, node ids and
    coordination ``>= 0``, parents ``>= -1``, births ``>= 0``.
    """
    cols = {k: z[k] for k in names}
    n = cols["node"].shape[:1]
    for k, c in cols.items():
        shape = (geometry.n_vertices, geometry.dim) if k == "vertices" else ()
        if c.shape[:1] != n or c.shape[1:] != shape or c.dtype.kind not in "iu":
            raise ValueError(f"column {k!r}: expected {n[0] if n else 0} rows of integers "
                             f"of shape {shape}, got {c.dtype} {c.shape}")
    if bounds is not None and n[0]:
        _, deepest, box = bounds
        ranges = {"node": (0, None), "level": (0, deepest), "coordination": (0, None),
                  "parent": (-1, None), "birth": (0, None), "dirs": (0, 7),
                  "rx": (0, int(box[0])), "ry": (0, int(box[-1]))}
        for k, c in cols.items():
            if k == "vertices":
                lo, hi = c.min(axis=(0, 1)), c.max(axis=(0, 1))
                if (lo < 0).any() or (hi > box).any():
                    raise ValueError(f"column 'vertices': expected points in the specimen's box "
                                     f"0..{box.tolist()}, got {lo.tolist()}..{hi.tolist()}")
                continue
            lo, hi = ranges[k]
            cmin, cmax = int(c.min()), int(c.max())
            if cmin < lo or hi is not None and cmax > hi:
                raise ValueError(f"column {k!r}: expected values in {lo}..{'' if hi is None else hi}, "
                                 f"got {cmin}..{cmax} (a damaged or crafted file)")
    return cols


def write_run(result: Run, out: str | Path, overwrite: bool = False) -> Path:
    """Write a finished run's files into ``out`` (summary.json last).

    ``out`` holding another run is refused unless ``overwrite``
    (:meth:`RunDir.start`); the directory is locked while it is written
    (:func:`trisplit.io.ownership.lock`: a directory another process is
    writing into is refused).
    """
    d = RunDir(out)
    with lock(d.path):
        d.start(overwrite)
        d.write_scene(result.scene)
        d.write_results(result)
        d.write_summary(result.summary)
    return d.path
