"""Checking a checkpoint before any of it reaches a kernel.

A checkpoint is read from a run directory someone may have sent, so every
array is untrusted: a short count array, an out-of-range node id or a
direction index of 9 would crash or hang the compiled kernels, and a zero
contact count or a NaN stress would give silently wrong results.
:func:`check_arrays` refuses all of that with one :class:`RunDirError`
naming the first thing wrong. The checks are linear in the number of nodes:

* dtypes and shapes of every column a checkpoint keeps
  (:mod:`trisplit.io.checkpoint_state`);
* the roots equal the specimen's initial grains (Fig. 1);
* the split tree: every non-root node is one of the two consecutive
  children of an earlier node, split at most once, one level deeper, born
  no earlier, with the exact integer geometry of the split (``M = R + v``,
  directions turned by +3 and +5, :mod:`trisplit.engine.lattice`); ``child``,
  the live grains and their contact counts are rebuilt from it (exact walks
  of the sides, :func:`~trisplit.engine.contacts.rebuild_tree`),
  so they are never read from the file, and the walks only run on a tree
  these checks passed;
* a saved live-grain list (a sampler keeping its own order) holds exactly
  the childless nodes, each once; counts per level and splits per level
  agree with the tree; the split grains' counts are at least one body;
* the increment rows (increasing, finite positive stresses, grain counts
  that match the tree at the last row) and the snapshots (labels ``A, B,
  ...`` in order, so a label can never name a path).

The manifest's digests (:mod:`trisplit.io.checkpoint_store`) bind a
checkpoint to its scene and catch a damaged or edited file; they are not a
signature (anyone can recompute them), which is why the structural checks
above run whatever the digests say.
"""

from __future__ import annotations

import math

import numpy as np

from trisplit.engine.lattice import DIR_X, DIR_Y, max_level
from trisplit.engine.records import snapshot_label
from trisplit.errors import RunDirError

__all__ = ["check_arrays", "check_meta", "check_header", "check_records", "check_extras",
           "check_snapshots3", "RNG_NAMES"]

# the bit generators a checkpoint may name (default_rng's); any other name
# would make the loader look up an arbitrary numpy.random attribute
RNG_NAMES = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")
# the node columns a checkpoint keeps (``child``, ``cnt`` and ``leaves`` follow from them)
_NODE = {"rx": np.int64, "ry": np.int64, "dirs": np.int8, "level": np.int8,
         "parent": np.int32, "birth": np.int32}
_ROWS1 = {"increment": np.int64, "sigma": np.float64, "grains": np.int64, "splits": np.int64,
          "rounds": np.int64}
_GEOM = {"node": np.int32, "rx": np.int64, "ry": np.int64, "dirs": np.int8, "level": np.int8,
         "coordination": np.int32, "parent": np.int32, "birth": np.int32}


class _Bad(Exception):
    """One thing wrong; :func:`check_arrays` turns it into a RunDirError."""


def _need(ok, what: str) -> None:
    if not ok:
        raise _Bad(what)


def _array(z: dict, name: str, dtype, ndim: int = 1) -> np.ndarray:
    _need(name in z, f"array {name!r} missing")
    a = z[name]
    _need(isinstance(a, np.ndarray) and a.dtype == np.dtype(dtype) and a.ndim == ndim,
          f"{name!r}: expected {ndim}-D {np.dtype(dtype).name}, got "
          f"{getattr(a, 'ndim', '?')}-D {getattr(a, 'dtype', type(a).__name__)}")
    return a


def check_meta(meta) -> dict:
    """The checkpoint's ``meta``: known keys of the right types (raises :class:`_Bad`)."""
    _need(isinstance(meta, dict), "meta: expected a JSON object")
    ni = meta.get("next_increment")
    _need(isinstance(ni, int) and not isinstance(ni, bool) and 1 <= ni < 2**31,
          f"next_increment: expected an integer >= 1, got {ni!r}")
    el = meta.get("elapsed")
    _need(isinstance(el, (int, float)) and not isinstance(el, bool) and math.isfinite(el)
          and el >= 0, f"elapsed: expected a number of seconds >= 0, got {el!r}")
    rng = meta.get("rng")
    _need(isinstance(rng, dict) and rng.get("bit_generator") in RNG_NAMES,
          f"rng: expected the state of one of {list(RNG_NAMES)}")
    snaps = meta.get("snapshots")
    _need(isinstance(snaps, list), "snapshots: expected a list")
    for i, sn in enumerate(snaps):
        _need(isinstance(sn, dict) and sn.get("label") == snapshot_label(i),
              f"snapshot {i}: expected the label {snapshot_label(i)!r}, got "
              f"{sn.get('label') if isinstance(sn, dict) else sn!r}")
        _need(isinstance(sn.get("increment"), int) and isinstance(sn.get("sigma"), float)
              and isinstance(sn.get("geometry"), bool),
              f"snapshot {sn['label']}: expected an integer increment, a float sigma and a "
              f"geometry flag")
    _need(meta.get("scene") is None or isinstance(meta["scene"], dict),
          "scene: expected a table")
    if meta.get("format", 2) >= 2:  # the scene and run id it was saved with, bound together
        from trisplit.model.run import run_id

        scene, rid = meta.get("scene"), meta.get("run_id")
        _need(isinstance(scene, dict) and isinstance(rid, str),
              "scene, run_id: expected the scene as run and its run id")
        _need(run_id(scene) == rid, f"scene: expected the scene of run id {rid[:40]!r}, got "
                                    f"another (an edited scene)")
    return meta


def _fail(path, exc) -> RunDirError:
    return RunDirError(f"checkpoint {str(path)!r}: expected a checkpoint of this run, "
                       f"got a damaged or crafted one ({exc})")


def check_header(path, meta) -> dict:
    """:func:`check_meta` for any dimension, before any array is used (one :class:`RunDirError`)."""
    try:
        return check_meta(meta)
    except _Bad as exc:
        raise _fail(path, exc) from None


def check_records(path, z: dict, meta: dict, n_levels: int, n_leaves: int,
                  counts: np.ndarray) -> None:
    """The increment rows and snapshot counts against a state of ``n_leaves`` grains and ``counts``.

    The same checks in both dimensions (a 3D state is rebuilt from its
    history first): increasing increments ending at ``next_increment - 1``,
    finite, positive, non-decreasing stresses, the state's grain count and
    counts per level at the last row, each snapshot at a row.
    """
    try:
        _rows(z, meta, n_levels, n_leaves, np.asarray(counts))
    except _Bad as exc:
        raise _fail(path, exc) from None


def _tree(z: dict, specimen, n_max: int) -> tuple[np.ndarray, ...]:
    cols = {k: _array(z, f"g_{k}", t) for k, t in _NODE.items()}
    n, n0 = cols["rx"].shape[0], specimen.n_grains
    _need(n0 <= n <= n_max and (n - n0) % 2 == 0,
          f"node columns: expected {n0} + 2 k nodes (at most {n_max}), got {n}")
    _need(all(c.shape[0] == n for c in cols.values()),
          f"node columns: expected {n} rows in every column")
    rx, ry, dirs, level = cols["rx"], cols["ry"], cols["dirs"], cols["level"]
    parent, birth = cols["parent"], cols["birth"]
    deepest = max_level(specimen.S)
    _need(((dirs >= 0) & (dirs <= 7)).all(), "dirs: expected direction indices 0..7")
    _need(((level >= 0) & (level <= deepest)).all(),
          f"level: expected levels 0..{deepest} (the lattice depth)")
    r_rx, r_ry, r_dirs = specimen.roots()
    _need(np.array_equal(rx[:n0], r_rx) and np.array_equal(ry[:n0], r_ry)
          and np.array_equal(dirs[:n0], r_dirs) and not level[:n0].any()
          and (parent[:n0] == -1).all() and not birth[:n0].any(),
          f"the first {n0} nodes: expected the specimen's initial grains")
    # non-root nodes come in sibling pairs (c, c + 1) of one parent, each node split at most once
    p = parent[n0::2].astype(np.int64)
    first = np.arange(n0, n, 2, dtype=np.int64)
    _need(((p >= 0) & (p < first)).all() and np.array_equal(parent[n0 + 1::2], parent[n0::2]),
          "parent: expected every split to name an earlier node, for both children")
    _need(np.unique(p).size == p.size, "parent: expected every node split at most once")
    _need((birth[n0:] >= 0).all() and np.array_equal(birth[n0::2], birth[n0 + 1::2])
          and (np.diff(birth[n0::2]) >= 0).all() and (birth[n0::2] >= birth[p]).all(),
          "birth: expected children born at one increment, in order, after their parent")
    # exact geometry of each split (lattice.py: M = R + v; dirs + 3 and + 5)
    kp = level[p].astype(np.int64)
    _need(np.array_equal(level[n0::2], kp + 1) and np.array_equal(level[n0 + 1::2], kp + 1),
          "level: expected children one level below their parent")
    mag = np.left_shift(np.int64(1), specimen.S - 1 - kp // 2)
    dp = dirs[p].astype(np.int64)
    mx, my = rx[p] + DIR_X[dp] * mag, ry[p] + DIR_Y[dp] * mag
    _need(np.array_equal(rx[n0::2], mx) and np.array_equal(rx[n0 + 1::2], mx)
          and np.array_equal(ry[n0::2], my) and np.array_equal(ry[n0 + 1::2], my)
          and np.array_equal(dirs[n0::2], (dp + 3) & 7)
          and np.array_equal(dirs[n0 + 1::2], (dp + 5) & 7),
          "rx, ry, dirs: expected the exact geometry of each split")
    live = np.ones(n, bool)
    live[p] = False
    cnt = _array(z, "g_cnt_split", np.int32, 2)
    _need(cnt.shape == (p.size, 3) and ((cnt >= 1) & (cnt <= 2 ** 31 // 16)).all(),
          f"g_cnt_split: expected ({p.size}, 3) counts of at least one body each")
    # the live grains: each childless node once (saved only by a sampler keeping its own lists)
    leaves = z.get("g_leaves")
    if leaves is not None:
        leaves = _array(z, "g_leaves", np.int32)
        _need(leaves.size == n - p.size and ((leaves >= 0) & (leaves < n)).all(),
              "leaves: expected the ids of the childless nodes")
        seen = np.bincount(leaves, minlength=n)
        _need(np.array_equal(seen, live.astype(seen.dtype)),
              "leaves: expected every childless node exactly once")
    size = deepest + 2
    counts = np.bincount(level[live], minlength=size)
    splits = np.bincount(level[p], minlength=size)
    for name, want in (("g_level_counts", counts), ("g_level_splits", splits)):
        a = _array(z, name, np.int64)
        _need(np.array_equal(a, want), f"{name[2:]}: expected the counts of the tree")
    check_extras(z, "g_", n, p.size, ("cnt_split", *_NODE, "leaves", "level_counts",
                                      "level_splits"))
    return cols, n - p.size, counts


def check_extras(z: dict, prefix: str, n: int, n_splits: int, known=()) -> None:
    """A scheme's per-node columns: ``<prefix><name>`` (one per node) or ``..._split`` (one per split)."""
    for name in z:
        if name.startswith(prefix) and name[len(prefix):] not in known:
            rows = n_splits if name.endswith("_split") else n
            a = z[name]
            _need(a.dtype == np.float64 and a.shape == (rows,) and np.isfinite(a).all(),
                  f"{name!r}: expected a scheme's column of {rows} finite float64 values")


def _rows(z: dict, meta: dict, n_levels: int, n_leaves: int, counts: np.ndarray) -> None:
    rows = {k: _array(z, f"r_{k}", t) for k, t in _ROWS1.items()}
    m = rows["increment"].shape[0]
    _need(all(r.shape == (m,) for r in rows.values()), "r_*: expected rows of equal length")
    for k in ("level_splits", "level_counts"):
        a = _array(z, f"r_{k}", np.int64, 2)
        _need((a.shape == (m, n_levels) or (m == 0 and a.shape == (0, 0))) and (a >= 0).all(),
              f"r_{k}: expected ({m}, {n_levels}) counts >= 0")
    inc, sig = rows["increment"], rows["sigma"]
    nxt = meta["next_increment"]
    if m == 0:  # saved before the first increment (the library allows it)
        _need(nxt == 1 and n_leaves == counts.sum() == counts[0] and not meta["snapshots"],
              "r_increment: expected rows, or a state before its first increment")
        return
    _need(m >= 1 and inc[0] >= 1 and (np.diff(inc) > 0).all() and int(inc[-1]) == nxt - 1,
          f"r_increment: expected increasing increments ending at next_increment - 1 = "
          f"{nxt - 1}")
    _need((np.isfinite(sig) & (sig > 0)).all() and (np.diff(sig) >= 0).all(),
          "r_sigma: expected finite, positive, non-decreasing stresses")
    _need((rows["grains"] >= 1).all() and int(rows["grains"][-1]) == n_leaves
          and (rows["splits"] >= 0).all() and (rows["rounds"] >= 0).all(),
          "r_grains: expected the tree's grain count at the last row")
    _need(np.array_equal(z["r_level_counts"][-1], counts),
          "r_level_counts: expected the tree's counts at the last row")
    by_inc = dict(zip(inc.tolist(), sig.tolist()))
    for i, sn in enumerate(meta["snapshots"]):
        _need(sn["increment"] in by_inc and sn["sigma"] == by_inc[sn["increment"]],
              f"snapshot {sn['label']}: expected the increment and stress of a row")
        c = _array(z, f"s{i}_level_counts", np.int64)
        _need(c.shape == (n_levels,) and (c >= 0).all(),
              f"snapshot {sn['label']}: expected {n_levels} counts >= 0")


def _snapshot_geometry(z: dict, meta: dict, cols: dict) -> None:
    n = cols["rx"].shape[0]
    for i, sn in enumerate(meta["snapshots"]):
        prefix = f"s{i}_geom_"
        names = {k[len(prefix):] for k in z if k.startswith(prefix)}
        if not sn["geometry"]:
            _need(not names, f"snapshot {sn['label']}: expected no geometry")
            continue
        _need(names == set(_GEOM), f"snapshot {sn['label']}: expected columns {sorted(_GEOM)}")
        g = {k: _array(z, prefix + k, t) for k, t in _GEOM.items()}
        ids = g["node"]
        _need(all(a.shape == ids.shape for a in g.values())
              and ((ids >= 0) & (ids < n)).all(), f"snapshot {sn['label']}: expected node ids")
        for k in ("rx", "ry", "dirs", "level", "parent", "birth"):
            _need(np.array_equal(g[k], cols[k][ids]),
                  f"snapshot {sn['label']}: expected the tree's {k} of its grains")
        _need((g["birth"] <= sn["increment"]).all() and (g["coordination"] >= 3).all(),
              f"snapshot {sn['label']}: expected grains alive at its increment")


def check_arrays(path, z: dict, meta: dict, specimen, n_max: int) -> None:
    """Refuse a checkpoint whose arrays a kernel must not see (one :class:`RunDirError`)."""
    try:
        check_meta(meta)
        cols, n_leaves, counts = _tree(z, specimen, n_max)
        _rows(z, meta, max_level(specimen.S) + 2, n_leaves, counts)
        _need(int(cols["birth"].max()) < meta["next_increment"],
              "birth: expected no grain born after the last increment")
        _snapshot_geometry(z, meta, cols)
    except _Bad as exc:
        raise _fail(path, exc) from None


_GEOM3 = {"node": np.int32, "vertices": np.int64, "level": np.int8, "coordination": np.int32,
          "parent": np.int32, "birth": np.int32}


def check_snapshots3(path, z: dict, meta: dict, state) -> None:
    """A 3D checkpoint's snapshot geometry: the columns of grains of the rebuilt ``state``."""
    try:
        n = state.n_nodes
        for i, sn in enumerate(meta["snapshots"]):
            prefix = f"s{i}_geom_"
            names = {k[len(prefix):] for k in z if k.startswith(prefix)}
            if not sn["geometry"]:
                _need(not names, f"snapshot {sn['label']}: expected no geometry")
                continue
            _need(names == set(_GEOM3), f"snapshot {sn['label']}: expected columns "
                                        f"{sorted(_GEOM3)}")
            g = {k: _array(z, prefix + k, t, 3 if k == "vertices" else 1)
                 for k, t in _GEOM3.items()}
            ids = g["node"]
            _need(all(a.shape[:1] == ids.shape for a in g.values())
                  and g["vertices"].shape[1:] == (4, 3)
                  and ((ids >= 0) & (ids < n)).all(), f"snapshot {sn['label']}: expected node ids")
            for k in ("level", "parent", "birth"):
                _need(np.array_equal(g[k], getattr(state, k)[ids]),
                      f"snapshot {sn['label']}: expected the history's {k} of its grains")
            _need(np.array_equal(g["vertices"], state.V[ids]),
                  f"snapshot {sn['label']}: expected the history's vertices of its grains")
            _need((g["birth"] <= sn["increment"]).all() and (g["coordination"] >= 0).all(),
                  f"snapshot {sn['label']}: expected grains alive at its increment")
    except _Bad as exc:
        raise _fail(path, exc) from None
