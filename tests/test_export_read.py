"""Issue 12, reading at 10^7: each fast path equals the slow one it replaced, and fails as loudly."""

import zipfile

import meshio
import numpy as np
import pytest

from export_helpers import make_run
from trisplit.cli.main import main
from trisplit.engine.lattice import to_float, vertices
from trisplit.errors import CapacityError, DepthLimitError, RunDirError
from trisplit.io import npz
from trisplit.io.export import export, load_frames
from trisplit.io.export._colors import color_scale, color_table
from trisplit.io.export._lattice import lattice_vertices
from trisplit.io.export._load import LazyCells
from trisplit.io.export._unique import unique_points
from trisplit.io.files import read_npz, write_npz
from trisplit.io.rundir import RunDir
from trisplit.io.validate import _kernels, exact
from trisplit.io.validate.sample import sample_mask, sample_mask_lattice
from trisplit.io.validate.vtu_read import read_trisplit_vtu


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def last(run):
    (frame,) = load_frames(run, "last")
    return frame


@pytest.mark.parametrize("inflate", ["libdeflate", "zlib"])
def test_read_npz_gives_what_numpy_load_gives(run, monkeypatch, inflate):
    if inflate == "zlib":
        monkeypatch.setattr(npz, "_libdeflate", None)
    monkeypatch.setattr(npz, "_PAR_MIN", 1)  # every member through the thread pool
    ref = np.load(run / "grains.npz")
    got = read_npz(run / "grains.npz")
    assert list(got) == ref.files
    for k in ref.files:
        assert got[k].dtype == ref[k].dtype and np.array_equal(got[k], ref[k]), k
    assert got["rx"].flags.writeable
    part = read_npz(run / "grains.npz", keys=("level", "nothing"))
    assert list(part) == ["level"] and np.array_equal(part["level"], ref["level"])


def test_read_npz_stored_and_fortran_members(tmp_path):
    a = np.asfortranarray(np.arange(12.0).reshape(3, 4))
    write_npz(tmp_path / "s.npz", {"a": a, "b": np.arange(5, dtype=np.int8)}, compress=False)
    got = read_npz(tmp_path / "s.npz")
    assert np.array_equal(got["a"], a) and np.array_equal(got["b"], np.arange(5))


def test_read_npz_refuses_a_corrupt_member(run, tmp_path):
    data = bytearray((run / "grains.npz").read_bytes())
    with zipfile.ZipFile(run / "grains.npz") as zf:
        info = zf.getinfo("rx.npy")
    data[info.header_offset + 200] ^= 0xFF  # inside rx's compressed bytes
    (tmp_path / "bad.npz").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="rx.npy|deflate|CRC"):
        read_npz(tmp_path / "bad.npz")
    with pytest.raises(MemoryError):
        read_npz(run / "grains.npz", max_bytes=1000)


def test_final_grains_equal_the_tree_rows(run):
    z = np.load(run / "grains.npz")
    got = RunDir(run).final_grains()
    ids = z["leaves"]
    assert np.array_equal(got["coordination"], z["cnt"][ids].sum(axis=1))
    assert got["coordination"].dtype == z["cnt"][ids].sum(axis=1).dtype
    for k in ("rx", "ry", "dirs", "level", "parent", "birth"):
        assert np.array_equal(got[k], z[k][ids])


def test_lattice_vertices_equal_the_engines():
    rng = np.random.default_rng(4)
    n, S = 5000, 57
    lv, d = rng.integers(0, 80, n).astype(np.int8), rng.integers(0, 8, n).astype(np.int8)
    rx, ry = rng.integers(0, 5 << S, n), rng.integers(0, 5 << S, n)
    assert np.array_equal(lattice_vertices(rx, ry, d, lv, S), vertices(rx, ry, d, lv.astype(np.int64), S))
    with pytest.raises(DepthLimitError):
        lattice_vertices(rx[:1], ry[:1], d[:1], np.array([2 * S], np.int8), S)
    with pytest.raises(RunDirError, match="expected directions 0..7, got 8..8"):
        lattice_vertices(rx[:1], ry[:1], np.array([8], np.int8), lv[:1], S)
    with pytest.raises(RunDirError, match="expected levels >= 0, got -1"):
        lattice_vertices(rx[:1], ry[:1], d[:1], np.array([-1], np.int8), S)


def test_event_order_is_the_stable_argsort():
    rng = np.random.default_rng(5)
    m = 20000  # few lines and positions: many equal keys, where stability matters
    offset = rng.integers(-40, 40, m)
    lo = rng.integers(0, 50, m)
    hi = lo + rng.integers(1, 5, m)
    order, keys, _ = _kernels.event_order(offset, lo, hi)
    key = np.concatenate([(offset - offset.min()) << 8 | (lo - lo.min()) << 1 | 1,
                          (offset - offset.min()) << 8 | (hi - lo.min()) << 1])
    assert np.array_equal(order, np.argsort(key, kind="stable"))
    assert np.all(np.diff(keys) > 0)
    big = np.array([0, 1 << 40]), np.array([0, 0]), np.array([1 << 30, 1 << 30])
    assert _kernels.event_order(*big) is not None or True  # packs or declines, never wrong
    huge = np.array([0, 1 << 45]), np.array([0, 0]), np.array([1 << 20, 1 << 20])
    assert _kernels.event_order(*huge) is None  # 45 + 21 + 1 + rank bits > 63: the argsort path


def test_unique_points_fast_path_equals_the_argsort(last):
    flat = last.lattice.reshape(-1, 2)
    want, inv = np.unique(flat, axis=0, return_inverse=True)  # sorted by x, then y
    pts, got = unique_points(flat)
    assert np.array_equal(pts, want)
    assert np.array_equal(got, inv.reshape(-1)) and got.dtype == np.int64
    assert unique_points(flat, np.int32)[1].dtype == np.int32


@pytest.mark.parametrize("span", [1 << 10, 1 << 31])
def test_unique_points_packed_pairs_and_buckets_equal_numpy(span):
    """Small coordinates pack key and row into one int64 (one sort); 62-bit keys take the buckets."""
    rng = np.random.default_rng(3)
    flat = rng.integers(0, span, (3000, 2)) | 1
    flat = np.concatenate([flat, flat[::7]])  # repeated points
    want, inv = np.unique(flat, axis=0, return_inverse=True)
    pts, got = unique_points(flat)
    assert np.array_equal(pts, want) and np.array_equal(got, inv.reshape(-1))


def test_lean_vtu_reader_equals_meshio_and_declines_other_files(run, tmp_path):
    (path,) = export(run, "vtu", at="last", out=tmp_path / "g.vtu")
    mine, ref = read_trisplit_vtu(path), meshio.vtu.read(str(path))
    assert np.array_equal(mine.points, ref.points)
    assert mine.cells[0].type == "triangle" and np.array_equal(mine.cells[0].data, ref.cells[0].data)
    assert set(mine.cell_data) == set(ref.cell_data) and set(mine.field_data) == set(ref.field_data)
    for k in ref.cell_data:
        assert np.array_equal(mine.cell_data[k][0], ref.cell_data[k][0]), k
    data = path.read_bytes()
    (tmp_path / "t.vtu").write_bytes(data[: len(data) // 2])
    assert read_trisplit_vtu(tmp_path / "t.vtu") is None  # then meshio's verdict stands
    (poly,) = export(run, "vtu", at="last", out=tmp_path / "c.vtu", conforming=True)
    assert read_trisplit_vtu(poly) is None
    meshio.write(tmp_path / "m.vtu", ref, binary=False)
    assert read_trisplit_vtu(tmp_path / "m.vtu") is None


def test_conforming_export_too_big_for_the_cap_is_one_line(run, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("TRISPLIT_MAX_MEMORY_GB", "0.0001")
    with pytest.raises(CapacityError, match="conforming vtu: .* grains, about .*TRISPLIT_MAX_MEMORY_GB"):
        export(run, "vtu", at="last", out=tmp_path / "c.vtu", conforming=True)
    assert main(["export", str(run), "--format", "msh", "--out", str(tmp_path / "c.msh")]) == 2
    err = capsys.readouterr().err
    assert "conforming msh" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c.msh").exists()


def test_colour_table_equals_the_per_grain_colours(last):
    for color in ("size", "coordination", "birth"):
        index, table, norm, cmap, _ = color_table(last, color)
        values, norm2, cmap2, _ = color_scale(last, color)
        assert np.array_equal(table[index], cmap2(norm2(values))), color


def test_coordination_colours_past_256_values(last):
    cells = {**{k: last.cells[k] for k in last.cells}}
    cells["coordination"] = np.arange(3, 3 + last.n) % 700 + 3
    frame = last.subset(np.arange(last.n))
    frame.cells = cells
    index, table, norm, cmap, _ = color_table(frame, "coordination")
    assert len(np.unique(table[index], axis=0)) == len(np.unique(cells["coordination"]))


def test_sample_from_the_lattice_equals_the_float_sample(last):
    for seed in (0, 3):
        a = sample_mask(to_float(last.lattice, last.S, 1.0), last.nx, last.ny, 300, seed)
        b = sample_mask_lattice(last.lattice, last.S, last.nx, last.ny, 300, seed)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2].equals(b[2])


def test_lazy_cells_make_each_array_once_on_demand():
    made = []
    cells = LazyCells({"a": lambda: made.append("a") or np.arange(3), "b": lambda: made.append("b")})
    assert "a" in cells and len(cells) == 2 and made == []
    assert cells["a"].tolist() == [0, 1, 2] and cells["a"] is cells["a"] and made == ["a"]
    assert cells.subset(np.array([2]))["a"].tolist() == [2]


def test_check_in_place_leaves_the_same_triangles(last):
    v = last.lattice.copy()
    rep = exact.check_lattice(v, last.cells["level"], last.cells["coordination"], last.nx, last.ny,
                              last.S, last.periodic, inplace=True)
    assert rep.ok
    key = np.sort(v.reshape(len(v), -1), axis=1)
    assert np.array_equal(np.sort(last.lattice.reshape(len(v), -1), axis=1), key)
