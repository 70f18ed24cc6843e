"""Helpers of the untrusted-input tests (issue 16): runs to damage, the one-line check."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from trisplit.cli.main import main
from trisplit.io import checkpoint
from trisplit.io.runner import run_scene
from trisplit.model.scene import Scene

CRASH_AT = 12
SCENE = {"seed": 4, "loading": {"sigma_max": 1.6},
         "output": {"checkpoint_every": 1, "checkpoint_seconds": 0, "snapshot_every": 5}}


class Crash(Exception):
    pass


class CrashAt:
    """Observer raising after increment ``n`` (a crash between increments)."""

    def __init__(self, n):
        self.n = n

    def on_increment(self, state, row):
        if row.increment == self.n:
            raise Crash

    def on_end(self, state, reason):
        pass


def crashed_run(where: Path, scene: dict = SCENE, at: int = CRASH_AT) -> Path:
    """An unfinished run directory with a checkpoint after increment ``at``."""
    try:
        run_scene(Scene.from_dict(scene), where, (CrashAt(at),))
    except Crash:
        pass
    return where


def finished_run(where: Path, **output) -> Path:
    """A finished small run (snapshots with geometry, grains.npz)."""
    assert main(["run", "--out", str(where), "--quiet", "--set", "loading.sigma_max=1.4",
                 "--set", "output.snapshot_every=10",
                 *[a for k, v in output.items() for a in ("--set", f"output.{k}={v}")]]) == 0
    return where


def copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def checkpoint_parts(d: Path) -> tuple[dict, dict]:
    return checkpoint.read_parts(d / checkpoint.CHECKPOINT)


def write_checkpoint(d: Path, z: dict, meta: dict, redigest: bool = True) -> None:
    """Write a (crafted) checkpoint; with ``redigest`` its digests are made to match."""
    checkpoint.write_parts(d / checkpoint.CHECKPOINT, z, meta, redigest)


def one_line_exit_2(capsys, argv: list[str]) -> str:
    """Run the CLI in-process; assert exit 2 and exactly one clean line on stderr."""
    code = main(argv)
    out = capsys.readouterr()
    assert code == 2, (code, out.err[-2000:])
    assert out.err.count("\n") == 1 and out.err.startswith("trisplit: error: "), out.err
    assert "Traceback" not in out.err and all(c.isprintable() for c in out.err[:-1])
    return out.err


# -- issue 30: runs of both dimensions to attack ---------------------------------------------

SCENE3 = {"seed": 3, "specimen": {"dim": 3, "nx": 2, "ny": 2, "nz": 2},
          "loading": {"sigma_max": 1.6, "max_grains": 1500, "max_increments": 40},
          "output": {"snapshot_every": 10, "geometry": True, "figures": False}}
SCENE2 = {"seed": 4, "loading": {"sigma_max": 1.4},
          "output": {"snapshot_every": 10, "geometry": True, "figures": False}}
SCENES = {2: SCENE2, 3: SCENE3}


def finished_run_of(dim: int, where: Path) -> Path:
    """A finished small run of dimension ``dim`` (snapshots with geometry, grains.npz)."""
    run_scene(Scene.from_dict(SCENES[dim]), where)
    return where


def crashed_run_of(dim: int, where: Path, at: int = CRASH_AT) -> Path:
    """An unfinished run of dimension ``dim`` with a checkpoint after increment ``at``."""
    scene = {**SCENES[dim], "output": {**SCENES[dim]["output"], "checkpoint_every": 1,
                                       "checkpoint_seconds": 0, "snapshot_every": 5}}
    return crashed_run(where, scene, at)


def rewrite_npz(path: Path, edit, method=None) -> None:
    """Rewrite the ``.npz`` at ``path`` after ``edit(arrays)`` (deflated, or by ``method``)."""
    import io
    import zipfile

    z = dict(np.load(path))
    edit(z)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=method or zipfile.ZIP_DEFLATED) as zf:
        for k, v in z.items():
            with zf.open(f"{k}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asarray(v), allow_pickle=False)
    path.write_bytes(buf.getvalue())


def edit_json(path: Path, edit) -> None:
    obj = json.loads(path.read_text())
    edit(obj)
    path.write_text(json.dumps(obj))
