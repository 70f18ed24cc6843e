import json
import os
import stat
import zipfile

import numpy as np

from trisplit.io.files import atomic_write, read_npz, write_json, write_npz


def test_atomic_write_leaves_no_temporary_and_ordinary_permissions(tmp_path):
    p = atomic_write(tmp_path / "a" / "f.txt", b"hello")
    assert p.read_bytes() == b"hello"
    assert [q.name for q in p.parent.iterdir()] == ["f.txt"]
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_json_is_strict_nan_becomes_null(tmp_path):
    write_json(tmp_path / "s.json", {"D": float("nan"), "x": [1.5, float("inf")], "n": 3})
    text = (tmp_path / "s.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"D": None, "x": [1.5, None], "n": 3}


def test_npz_round_trips_with_fixed_timestamps(tmp_path):
    arrays = {"a": np.arange(5, dtype=np.int64), "b": np.array([[1.5, 2.0]])}
    write_npz(tmp_path / "x.npz", arrays)
    first = (tmp_path / "x.npz").read_bytes()
    write_npz(tmp_path / "x.npz", arrays)
    assert (tmp_path / "x.npz").read_bytes() == first
    back = read_npz(tmp_path / "x.npz")
    assert all(np.array_equal(back[k], v) for k, v in arrays.items())
    with zipfile.ZipFile(tmp_path / "x.npz") as z:
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}
