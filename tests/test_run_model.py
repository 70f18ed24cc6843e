"""One model of a run in either dimension: a Run in memory and the same run read back.

Every test runs over both dimensions (the same assertions for triangles and tetrahedra).
"""

import csv
import json

import numpy as np
import pytest

import trisplit as ts
from trisplit.errors import ExportError, RunDirError
from trisplit.io.files import read_npz

SCENES = {
    2: {"loading.sigma_max": 1.6},
    3: {"specimen.dim": 3, "specimen.nx": 2, "specimen.ny": 2, "specimen.nz": 2,
        "loading.max_grains": 1500},
}


@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def pair(request, tmp_path_factory):
    """A run in memory and the same run written and read back."""
    run = ts.simulate(ts.load_scene(None, set=SCENES[request.param], seed=4))
    out = run.write(tmp_path_factory.mktemp(f"run{request.param}") / "run")
    return request.param, ts.simulate(ts.load_scene(None, set=SCENES[request.param], seed=4)), \
        ts.open_run(out)


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_a_run_read_back_has_the_tables_of_the_run_in_memory(pair):
    dim, mem, disk = pair
    assert json.dumps(mem.summary, sort_keys=True, default=str) == \
        json.dumps(disk.summary, sort_keys=True, default=str)
    assert mem.geometry is disk.geometry and mem.geometry.dim == dim
    for name in ("levels", "distributions", "fits"):
        _same(getattr(mem, name), getattr(disk, name))
    from trisplit.model.run import SERIES_COLUMNS

    for k in SERIES_COLUMNS:
        np.testing.assert_array_equal(mem.series[k], disk.series[k], err_msg=k)
    assert [s.label for s in mem.snapshots] == [s.label for s in disk.snapshots]


def test_the_tables_equal_the_csv_files_row_by_row(pair):
    dim, mem, disk = pair
    for name, table in (("distributions", mem.distributions), ("fits", mem.fits)):
        with open(disk.path / f"{name}.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == list(table)
        assert len(rows) - 1 == len(table["snapshot"]) > 0
        for j, col in enumerate(table):
            got = [r[j] for r in rows[1:]]
            want = table[col]
            if want.dtype.kind == "U":
                assert got == want.tolist()
            else:
                np.testing.assert_array_equal(np.array(got, dtype=np.float64),
                                              want.astype(np.float64), err_msg=col)


def test_to_pandas_gives_the_four_tables(pair):
    pd = pytest.importorskip("pandas")
    dim, mem, disk = pair
    tables = mem.to_pandas()
    assert set(tables) == {"series", "levels", "distributions", "fits"}
    series = pd.read_csv(disk.path / "series.csv")
    pd.testing.assert_frame_equal(tables["series"], series, check_dtype=False)
    levels = pd.read_csv(disk.path / "levels.csv").drop(columns="grains")
    pd.testing.assert_frame_equal(tables["levels"], levels, check_dtype=False)
    pd.testing.assert_frame_equal(disk.to_pandas("fits"), tables["fits"])
    with pytest.raises(ts.TrisplitError, match="table='x': expected one of"):
        mem.to_pandas("x")


def test_frames_are_the_same_in_memory_and_read_back(pair):
    dim, mem, disk = pair
    labels = [s.label for s in mem.snapshots] + ["last"]
    for at in labels:
        a, b = mem.frame(at), disk.frame(at)
        assert a.geometry is b.geometry and a.vertices.shape[1:] == (dim + 1, dim)
        np.testing.assert_array_equal(a.vertices, b.vertices)
        for k in a.cells:
            np.testing.assert_array_equal(a.cells[k], b.cells[k], err_msg=f"{at} {k}")
    last = mem.frame("last")
    assert last.n == mem.summary["grains"]
    assert np.bincount(last.cells["level"]).tolist() == mem.summary["level_counts"]
    with pytest.raises(ts.TrisplitError, match="expected one snapshot label or 'last'"):
        mem.frame("all")


def test_contacts_are_a_symmetric_graph_that_coordination_bounds(pair):
    dim, mem, _ = pair
    f = mem.frame("last")
    pairs = mem.contacts()
    assert pairs.ndim == 2 and pairs.shape[1] == 2 and (pairs[:, 0] < pairs[:, 1]).all()
    assert len(np.unique(pairs, axis=0)) == len(pairs)
    adj = mem.adjacency()
    assert adj.shape == (f.n, f.n) and (adj != adj.T).nnz == 0 and adj.nnz == 2 * len(pairs)
    walls = f.cells["coordination"] - np.asarray(adj.sum(axis=1)).ravel()
    # C counts the grains touched and the walls: at most dim walls meet at a corner
    assert walls.min() >= 0 and walls.max() <= dim and walls.sum() > 0


def test_the_contacts_of_the_final_state_are_the_engines(pair):
    dim, mem, _ = pair
    if dim == 3:
        from trisplit.engine3d.contacts3 import contact_pairs

        state = mem.state
        where = np.full(state.n_nodes, -1, np.int64)
        where[state.leaf_ids()] = np.arange(state.n_leaves)
        engine = np.sort(where[contact_pairs(state)], axis=1)
        engine = np.unique(engine[engine[:, 0] >= 0], axis=0)
    else:
        from trisplit.io.validate.geometry import check_grains  # shapely, independent

        f = mem.frame("last")
        assert check_grains(f.verts_d0(), f.cells["level"], f.cells["coordination"],
                            f.nx, f.ny, f.periodic).ok
        return
    np.testing.assert_array_equal(mem.contacts(), engine)


def test_export_of_a_run_in_memory_writes_the_files_of_the_run_read_back(pair, tmp_path):
    dim, mem, disk = pair
    for fmt in ("vtu", "png", "stl"):
        a = ts.export(mem, tmp_path / "mem" / f"x.{fmt}")
        b = ts.export(disk, tmp_path / "disk" / f"x.{fmt}")
        assert [p.name for p in a] == [p.name for p in b]
        assert all(p.read_bytes() == q.read_bytes() for p, q in zip(a, b))
    with pytest.raises(ExportError, match="out: expected an output path for a run in memory"):
        ts.export(mem, format="vtu")


def test_validate_of_a_run_in_memory_equals_that_of_the_run_read_back(pair):
    dim, mem, disk = pair
    a, b = ts.validate(mem), ts.validate(disk)
    assert list(a) == list(b) and all(r.ok for r in a.values())
    assert [r.lines() for r in a.values()] == [r.lines() for r in b.values()]


def test_to_meshio_and_pyvista_carry_the_grains(pair):
    dim, mem, _ = pair
    f = mem.frame("last")
    mesh = f.to_meshio()
    (block,) = mesh.cells
    assert block.type == f.geometry.cell_type and len(block.data) == f.n
    np.testing.assert_array_equal(mesh.cell_data["level"][0], f.cells["level"])
    pv = pytest.importorskip("pyvista")
    grid = f.to_pyvista()
    assert isinstance(grid, pv.UnstructuredGrid) and grid.n_cells == f.n


@pytest.mark.parametrize("dim", [2, 3])
def test_the_run_directory_contract_holds_in_both_dimensions(dim, tmp_path):
    """timing.json, run_id stamps and overwrite refusal: one contract for both dimensions."""
    scene = ts.load_scene(None, set=SCENES[dim], seed=2)
    out = ts.simulate(scene).write(tmp_path / "a")
    rid = json.loads((out / "summary.json").read_text())["run_id"]
    assert json.loads((out / "timing.json").read_text())["wall_time_s"] >= 0
    for npz in [out / "grains.npz", *sorted((out / "snapshots").glob("*.npz"))]:
        assert str(read_npz(npz)["run_id"].reshape(-1)[0]) == rid, npz.name
    other = ts.load_scene(None, set=SCENES[5 - dim], seed=2)
    with pytest.raises(RunDirError, match="expected a new or empty run directory"):
        ts.simulate(other).write(out)
    again = ts.simulate(other).write(out, overwrite=True)
    assert ts.open_run(again).geometry.dim == 5 - dim
    assert not (out / "snapshots" / "Z.npz").exists()
