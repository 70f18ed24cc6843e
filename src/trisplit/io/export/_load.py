"""Reading a run directory into export frames: geometry plus per-grain data.

A :class:`Frame` is one state of the specimen (a snapshot ``A, B, ...`` or the
final state ``last``) as plain arrays: the exact integer vertices, the
specimen, and the cell data every exporter writes. Lengths go out in
millimetres (the scene's unit of ``d0``); stresses are normalised by
``sigma0`` like everywhere else in a run.

Examples
--------
>>> frames = load_frames("trisplit-out", "last")     # doctest: +SKIP
>>> frames[0].label, frames[0].n                      # doctest: +SKIP
('last', 47432)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trisplit.engine.lattice import leg_length, to_float
from trisplit.errors import RunDirError, TrisplitError
from trisplit.io.export._lattice import lattice_vertices
from trisplit.io.rundir import RunDir

__all__ = ["Frame", "LazyCells", "RunInfo", "read_run", "load_frames", "parse_roi", "select_roi",
           "LENGTH_UNIT", "CELL_FIELDS", "unique_points"]

LENGTH_UNIT = "mm"
# Cell data every exporter can write, in this order (name -> meaning).
CELL_FIELDS = {
    "grain_id": "node id in the split tree (grains.npz)",
    "level": "split level k",
    "size_mm": "leg d = d0 * 2**(-k/2), mm",
    "coordination": "coordination number C (grains + walls touched)",
    "parent_id": "node id of the grain this one split from (-1 for initial grains)",
    "birth_stress": "sigma/sigma0 of the increment the grain was made in (0 initially)",
    "failure_probability": "Pf of eq. (13) at this frame's stress (rules with a per-grain Pf only)",
}


class LazyCells(Mapping):
    """Cell data computed on first access: ``name -> array`` from ``name -> factory``.

    A PNG needs one of the seven arrays and a VTU all of them; at 10^7 grains
    each is 80 MB, so none is made before it is asked for (then it is kept).

    Examples
    --------
    >>> c = LazyCells({"level": lambda: np.arange(3)})
    >>> "level" in c, c["level"].tolist(), list(c)
    (True, [0, 1, 2], ['level'])
    """

    def __init__(self, factories: dict[str, Callable[[], np.ndarray]]):
        self._make = dict(factories)
        self._have: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._have:
            self._have[name] = self._make[name]()  # KeyError for an unknown name
        return self._have[name]

    def __iter__(self):
        return iter(self._make)

    def __len__(self) -> int:
        return len(self._make)

    def __contains__(self, name) -> bool:  # Mapping's would make the array
        return name in self._make

    def forget(self, name: str) -> None:
        """Drop the array made for ``name`` (made again if asked for again)."""
        self._have.pop(name, None)

    def subset(self, keep) -> LazyCells:
        """The same cells restricted to ``keep``, each still made on first access."""
        return LazyCells({k: (lambda k=k: self[k][keep]) for k in self._make})


@dataclass
class RunInfo:
    """What a run directory says about itself (summary, scene, series)."""

    path: Path
    summary: dict
    sigma_series: np.ndarray  # sigma of increment i at index i - 1

    @property
    def dir(self) -> RunDir:
        return RunDir(self.path)

    @property
    def scene(self) -> dict:
        return self.summary["scene"]

    @property
    def d0(self) -> float:
        return float(self.scene["material"]["d0"])

    def rule(self):
        """The run's breakage rule, rebuilt from its scene (``[breakage] rule``)."""
        from trisplit.engine.rules import make_rule
        from trisplit.model.scene import Scene

        return make_rule(Scene.from_dict(self.scene))

    def birth_stress(self, birth: np.ndarray) -> np.ndarray:
        """Stress of each grain's birth increment (0 for the initial grains)."""
        birth = np.asarray(birth, dtype=np.int64)
        table = np.concatenate([[0.0], self.sigma_series])
        if birth.size and (birth.min() < 0 or birth.max() >= table.size):
            raise RunDirError(f"{self.path}: birth increments must lie in 0..{table.size - 1} "
                              f"(series.csv rows), got {int(birth.min())}..{int(birth.max())}")
        return table[birth]


@dataclass
class Frame:
    """One state of the specimen, ready to export.

    ``lattice`` is ``(n, 3, 2)`` int64 vertices ``R, P, Q`` on the run's
    integer lattice (``d0 = 2**S`` units); :meth:`points_mm` gives them in mm.
    """

    label: str
    increment: int
    sigma: float
    lattice: np.ndarray
    S: int
    nx: int
    ny: int
    periodic: bool
    d0: float
    m: float
    a: float
    sigma0: float
    max_level: int | None
    cells: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.lattice.shape[0])

    def verts_mm(self) -> np.ndarray:
        """``(n, 3, 2)`` float64 vertices in mm."""
        return to_float(self.lattice, self.S, self.d0)

    def verts_d0(self) -> np.ndarray:
        """``(n, 3, 2)`` float64 vertices in units of ``d0`` (exact on the lattice)."""
        return to_float(self.lattice, self.S, 1.0)

    def shared_points(self, index_dtype=np.int64) -> tuple[np.ndarray, np.ndarray]:
        """Deduplicated points ``(p, 2)`` in mm and triangles ``(n, 3)`` indexing them.

        Points are merged on the exact integer coordinates, so grains that
        share a vertex share a point and no two distinct vertices merge.
        """
        pts, inverse = unique_points(self.lattice.reshape(-1, 2), index_dtype)
        return to_float(pts, self.S, self.d0), inverse.reshape(-1, 3)

    def subset(self, keep: np.ndarray) -> Frame:
        """The same frame restricted to grains ``keep`` (bool mask or indices)."""
        cells = self.cells.subset(keep) if isinstance(self.cells, LazyCells) else \
            {k: v[keep] for k, v in self.cells.items()}
        return Frame(self.label, self.increment, self.sigma, self.lattice[keep], self.S,
                     self.nx, self.ny, self.periodic, self.d0, self.m, self.a, self.sigma0,
                     self.max_level, cells)


def unique_points(flat: np.ndarray, index_dtype=np.int64) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of an ``(m, 2)`` int64 array (sorted by x, then y) and each row's index.

    The trailing zero bits all coordinates share are dropped first, so ``(x, y)``
    usually packs into one int64 key and one ``argsort`` does the work (a
    ``lexsort`` otherwise); both are several times faster than
    ``np.unique(axis=0)``; where key and index pack into 63 bits the argsort is
    one vectorised ``np.sort`` (:mod:`trisplit.io.export._unique`), same result.
    ``index_dtype`` is the inverse's (int32 halves it where it fits).

    Examples
    --------
    >>> p, i = unique_points(np.array([[4, 0], [0, 8], [4, 0]]))
    >>> p.tolist(), i.tolist()
    ([[0, 8], [4, 0]], [1, 0, 1])
    """
    flat = np.asarray(flat, dtype=np.int64)
    if flat.shape[0] == 0:
        return flat.reshape(0, 2), np.empty(0, dtype=np.int64)
    common = int(np.bitwise_or.reduce(flat.ravel()))
    tz = max((common & -common).bit_length() - 1, 0) if common else 0
    xmin, ymin = int(flat[:, 0].min()) >> tz, int(flat[:, 1].min()) >> tz  # >> is monotone
    bx = ((int(flat[:, 0].max()) >> tz) - xmin).bit_length()
    by = ((int(flat[:, 1].max()) >> tz) - ymin).bit_length()
    if bx + by <= 62:
        from trisplit.io.export._unique import unique_packed

        done = unique_packed(flat, tz, xmin, ymin, by, bx + by, index_dtype)
        if done is not None:
            return done
        x, y = flat[:, 0] >> tz, flat[:, 1] >> tz
        key = ((x - xmin) << by) | (y - ymin)
        order = np.argsort(key)
        ks = key[order]
        first = np.empty(ks.size, dtype=bool)
        first[0] = True
        np.not_equal(ks[1:], ks[:-1], out=first[1:])
    else:
        order = np.lexsort((flat[:, 1], flat[:, 0]))
        ordered = flat[order]
        first = np.ones(len(ordered), dtype=bool)
        first[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    inverse = np.empty(order.size, dtype=index_dtype)
    inverse[order] = np.cumsum(first) - 1
    return flat[order[first]], inverse


def read_run(run_dir: str | Path) -> RunInfo:
    """Read ``summary.json`` and the stress column of ``series.csv``."""
    d = run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)
    summary = d.read_summary("; run the scene into it first")
    return RunInfo(d.path, summary, d.read_series()["sigma"].astype(np.float64))


def _frame(info: RunInfo, label: str, increment: int, sigma: float, cols: dict,
           spec: tuple[int, int, int, bool]) -> Frame:
    nx, ny, S, periodic = spec
    lattice = lattice_vertices(cols["rx"], cols["ry"], cols["dirs"], cols["level"], S)
    cols = {k: v for k, v in cols.items() if k not in ("rx", "ry", "dirs")}  # in the lattice now
    mat = info.scene["material"]
    rule = info.rule()
    level = lambda: np.asarray(cols["level"], dtype=np.int64)  # noqa: E731
    coordination = lambda: np.asarray(cols["coordination"], dtype=np.int64)  # noqa: E731
    cells = {
        "grain_id": lambda: np.asarray(cols["node"], dtype=np.int64),
        "level": level,
        "size_mm": lambda: leg_length(cells["level"], info.d0),
        "coordination": coordination,
        "parent_id": lambda: np.asarray(cols["parent"], dtype=np.int64),
        "birth_stress": lambda: info.birth_stress(cols["birth"]),
    }
    info.birth_stress(np.array([cols["birth"].min(), cols["birth"].max()]) if cols["birth"].size
                      else cols["birth"])  # a bad birth column is refused now, not at first use
    # rules that choose grains themselves (Epstein, Palmer-Sanderson, Sammis) have
    # no per-grain Pf: the array is left out (an all-NaN array shows in ParaView
    # as the range 1e+299..-1e+299), never filled with a made-up value
    if hasattr(rule, "probability"):
        cells["failure_probability"] = lambda: rule.probability(cells["level"], cells["coordination"],
                                                                sigma)
    cells = LazyCells(cells)
    return Frame(label, increment, sigma, lattice, S, nx, ny, periodic, info.d0,
                 float(getattr(rule, "m", mat["m"])), float(getattr(rule, "a", mat["a"])),
                 float(mat["sigma0"]), getattr(rule, "max_level", None), cells)


def _spec(info: RunInfo) -> tuple[int, int, int, bool]:
    sp = info.scene["specimen"]
    S = int(info.summary.get("lattice_scale_exponent", 0))
    return int(sp["nx"]), int(sp["ny"]), S, sp["boundary"] == "periodic"


def _load_snapshot(info: RunInfo, label: str) -> Frame:
    increment, sigma, cols = info.dir.read_snapshot(label)
    return _frame(info, label, increment, sigma, cols, _spec(info))


def _load_last(info: RunInfo) -> Frame:
    d = info.dir
    if not d.grains.exists():
        labels = d.snapshot_labels()
        if not labels:
            raise RunDirError(f"{str(info.path)!r}: expected grains.npz or a snapshot with "
                              f"geometry for the final state, got neither (scene [output] "
                              f"state and geometry are false)")
        return _load_snapshot(info, labels[-1])
    cols = d.final_grains()
    n_inc = int(info.summary.get("increments", info.sigma_series.size))
    sigma = float(info.summary.get("sigma", info.sigma_series[-1] if n_inc else 0.0))
    return _frame(info, "last", n_inc, sigma, cols, d.specimen())


def load_frames(run_dir: str | Path, at: str = "last") -> list[Frame]:
    """Frames of a run at ``at``.

    ``at`` is a snapshot label, ``"last"`` (the final state, from
    ``grains.npz``), ``"all"`` (every snapshot with geometry, then the final
    state if it is later) or a comma-separated list of these.
    """
    info = read_run(run_dir)
    labels = info.dir.snapshot_labels()
    wanted = [w.strip() for w in str(at).split(",") if w.strip()]
    frames: list[Frame] = []
    for w in wanted:
        if w == "all":
            frames.extend(_load_snapshot(info, lab) for lab in labels)
            if info.dir.grains.exists():
                last = _load_last(info)
                if not frames or last.increment > frames[-1].increment:
                    frames.append(last)
        elif w == "last":
            frames.append(_load_last(info))
        elif w in labels:
            frames.append(_load_snapshot(info, w))
        else:
            known = ", ".join(labels + ["last", "all"])
            raise RunDirError(f"expected a snapshot with geometry in "
                              f"{str(info.path)!r} (one of {known}), got none by that name; "
                              f"the scene key [output] geometry decides which snapshots keep it",
                              argument="at", value=w)
    if not frames:
        raise RunDirError(f"expected at least one frame with geometry, got none: "
                          f"{str(info.path)!r} kept no snapshot geometry and no grains.npz (the "
                          f"scene keys output.geometry and output.state were false); run again "
                          f"with --set output.geometry=true or output.state=true", argument="at", value=at)
    return frames


def parse_roi(text: str | None) -> tuple[float, float, float, float] | None:
    """``"x0,y0,x1,y1"`` (mm) -> a tuple with ``x0 < x1`` and ``y0 < y1``.

    Examples
    --------
    >>> parse_roi("0,0,0.5,1")
    (0.0, 0.0, 0.5, 1.0)
    """
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        vals = ()
    if len(vals) != 4 or not all(np.isfinite(vals)) or vals[0] >= vals[2] or vals[1] >= vals[3]:
        raise TrisplitError(f"expected x0,y0,x1,y1 in mm with x0 < x1 "
                            f"and y0 < y1, got {text!r}", argument="roi", value=text)
    return vals  # type: ignore[return-value]


def select_roi(frame: Frame, roi: tuple[float, float, float, float] | None) -> Frame:
    """Only the grains whose bounding box meets ``roi`` (mm); all if ``roi`` is None."""
    if roi is None:
        return frame
    v = frame.verts_mm()
    lo, hi = v.min(axis=1), v.max(axis=1)
    x0, y0, x1, y1 = roi
    keep = (hi[:, 0] >= x0) & (lo[:, 0] <= x1) & (hi[:, 1] >= y0) & (lo[:, 1] <= y1)
    return frame.subset(keep)
