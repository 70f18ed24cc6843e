"""The ``.npz`` writer (trisplit.io.npz.write_members): files numpy.load, zipfile and unzip read."""

from __future__ import annotations

import io
import shutil
import subprocess
import zipfile

import numpy as np
import pytest

from trisplit.io import npz
from trisplit.io.files import read_npz, write_npz

ARRAYS = {
    "big": np.arange(3_000_000, dtype=np.int64) // 7,
    "empty": np.zeros(0, np.int8),
    "text": np.array("a run id"),
    "scalar": np.array(3.5),
    "fortran": np.asfortranarray(np.arange(12.0).reshape(3, 4)),
    "flags": np.array([True, False, True]),
    "cnt": np.random.default_rng(1).integers(0, 5, (1000, 3)).astype(np.int32),
    "strided": np.arange(40, dtype=np.int16)[::3],
}


def _expected(a):
    return np.ascontiguousarray(a)  # what numpy.savez keeps of it too (a 0-d array as (1,))


@pytest.mark.parametrize("compress", [True, False])
def test_every_reader_gets_the_arrays_back(tmp_path, compress):
    path = write_npz(tmp_path / "x.npz", ARRAYS, compress=compress)
    with np.load(path) as z:
        assert z.files == list(ARRAYS)
        for k, a in ARRAYS.items():
            got = z[k]
            assert got.dtype == a.dtype and got.shape == _expected(a).shape
            assert np.array_equal(got, _expected(a)), k
    ours = read_npz(path)
    assert all(np.array_equal(ours[k], _expected(a)) for k, a in ARRAYS.items())
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None  # every CRC-32 checked by zipfile itself
        method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
        assert {i.compress_type for i in zf.infolist()} == {method}
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    if shutil.which("unzip"):
        out = subprocess.run(["unzip", "-t", str(path)], capture_output=True, text=True)
        assert out.returncode == 0 and "No errors detected" in out.stdout, out.stdout


def test_members_hold_what_numpy_writes(tmp_path):
    """Each member inflates to the very ``.npy`` bytes numpy.lib.format.write_array makes."""
    path = write_npz(tmp_path / "x.npz", ARRAYS)
    with zipfile.ZipFile(path) as zf:
        for k, a in ARRAYS.items():
            ref = io.BytesIO()
            np.lib.format.write_array(ref, _expected(a), allow_pickle=False)
            assert zf.read(f"{k}.npy") == ref.getvalue(), k


def test_the_bytes_do_not_depend_on_the_threads():
    files = []
    for threads in (1, 2, 5):
        buf = io.BytesIO()
        npz.write_members(buf, ARRAYS, threads=threads)
        files.append(buf.getvalue())
    assert files[0] == files[1] == files[2]


def test_deflated_is_smaller_and_level_is_honoured():
    sizes = {}
    for level in (1, 6):
        buf = io.BytesIO()
        npz.write_members(buf, {"big": ARRAYS["big"]}, level=level)
        sizes[level] = len(buf.getvalue())
    assert sizes[6] <= sizes[1] < ARRAYS["big"].nbytes / 4


def test_object_arrays_are_refused_and_nothing_is_left(tmp_path):
    with pytest.raises(ValueError, match="object arrays"):
        write_npz(tmp_path / "x.npz", {"a": np.arange(3), "o": np.array([None, 1], dtype=object)})
    assert list(tmp_path.iterdir()) == []  # no file and no temporary left behind


def test_a_failed_write_keeps_the_file_it_replaces(tmp_path):
    path = write_npz(tmp_path / "x.npz", {"a": np.arange(3)})
    before = path.read_bytes()
    with pytest.raises(ValueError):
        write_npz(path, {"a": np.arange(4), "o": np.array([None], dtype=object)})
    assert path.read_bytes() == before and len(list(tmp_path.iterdir())) == 1


def test_zip64_records_where_a_field_overflows():
    """Sizes past 4 GiB go in zip64 extras, 65535+ members in the zip64 end record.

    The central directory alone is parsed here (zipfile reads no member's data
    to list them), with entries that declare what a 10^8-grain state holds.
    """
    buf = io.BytesIO()
    npz._central(buf, [(b"cnt.npy", 0, 5 << 32, 123, 0), (b"rx.npy", 0, 10, 10, 6 << 32)],
                 zipfile.ZIP_DEFLATED, 0)
    infos = zipfile.ZipFile(io.BytesIO(buf.getvalue())).infolist()
    assert [(i.filename, i.file_size, i.compress_size, i.header_offset) for i in infos] == [
        ("cnt.npy", 5 << 32, 123, 0), ("rx.npy", 10, 10, 6 << 32)]
    buf = io.BytesIO()
    n = 0xFFFF + 2
    npz._central(buf, [(f"{i}.npy".encode(), 0, 1, 1, 0) for i in range(n)], 0, 0)
    raw = buf.getvalue()
    assert raw.count(b"PK\x06\x06") == 1 and raw.count(b"PK\x06\x07") == 1
    assert len(zipfile.ZipFile(io.BytesIO(raw)).infolist()) == n
