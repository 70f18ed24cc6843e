"""Writing run directories: atomic, deterministic files.

Every file is written to a temporary name in the same directory and renamed
into place, so a crash never leaves a truncated file under a final name.
``summary.json`` is written last: a run directory without it is unfinished.
Files hold no clock times or host names, so the same scene and seed give the
same bytes (wall time goes to ``timing.json``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write", "write_json", "write_csv", "write_npz", "read_npz"]

_FIXED_TIME = (1980, 1, 1, 0, 0, 0)


def _file_mode() -> int:
    """Permissions an ordinary ``open(..., "w")`` would give (mkstemp gives 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _strict(obj):
    """NaN and infinities become ``null``: strict JSON readers reject them."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    return obj


def write_json(path, obj) -> Path:
    """Strict JSON (``null`` for an undefined number, e.g. D with too few levels)."""
    text = json.dumps(_strict(obj), indent=2, sort_keys=True, allow_nan=False)
    return atomic_write(path, (text + "\n").encode())


def write_csv(path, header: list[str], rows) -> Path:
    """A CSV with ``header``; floats as ``repr`` (round-trip exact), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
    return atomic_write(path, buf.getvalue().encode())


def write_npz(path, arrays: dict[str, np.ndarray], compress: bool = True) -> Path:
    """An ``.npz`` that :func:`numpy.load` reads, with fixed zip timestamps."""
    buf = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", compression=method) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_TIME)
            info.compress_type = method
            with zf.open(info, "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.ascontiguousarray(arr), allow_pickle=False)
    return atomic_write(path, buf.getvalue())


def read_npz(path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz``, read without pickles."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
