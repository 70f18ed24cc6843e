"""Fuzz every reader of untrusted input (issue 16): scene TOML, --set, checkpoints,
run directory files, sweep files and tables.

The promise each test keeps: one line and exit 2 (or the library's
:class:`~trisplit.errors.TrisplitError`), or a correct result; never a
traceback, a signal, a hang, a file outside the output directory, or memory
past the guard. Bounded: ``derandomize`` (the same examples every run) and
few examples each, so the module adds about a minute; set
``TRISPLIT_FUZZ_EXAMPLES`` to search harder.

CLI cases run in-process through :func:`trisplit.cli.main.main`; a watchdog
(:func:`faulthandler.dump_traceback_later`) ends the test process if one
example hangs, and the crash-prone checkpoint cases also run in subprocesses
(a segfault would be a signal there, not a dead test runner).
"""

from __future__ import annotations

import faulthandler
import json
import os
import resource
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from trisplit.cli.main import main
from trisplit.errors import TrisplitError
from trisplit.io import checkpoint
from trisplit.io.run_reader import open_run
from trisplit.model.scene import Scene, load_scene, scene_keys
from trisplit.studies.sweep import load_sweep, read_table
from untrusted import checkpoint_parts, crashed_run, finished_run, write_checkpoint

N = int(os.environ.get("TRISPLIT_FUZZ_EXAMPLES", "0")) or None
FUZZ = settings(max_examples=N or 25, deadline=None, derandomize=N is None,
                suppress_health_check=list(HealthCheck), database=None)
# a run the fuzzer starts is bounded in increments, grains and memory
BOUNDED = ["--set", "loading.max_increments=2", "--set", "loading.max_grains=3000",
           "--set", "output.max_memory_gb=0.2", "--set", "output.checkpoint_seconds=0",
           "--set", "output.figures=false", "--quiet"]


@pytest.fixture(autouse=True)
def watchdog():
    """A hung example ends the test process with a traceback instead of hanging CI."""
    faulthandler.dump_traceback_later(300, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    return {"crashed": crashed_run(root / "crashed"), "finished": finished_run(root / "finished"),
            "root": root}


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _cli(argv, capsys, allowed=(0, 2)) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert code in allowed, (argv, code, err[-3000:])
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("trisplit: error: "), err
        assert all(c.isprintable() for c in err[:-1]), err
    return code, err


class _Box:
    """A fresh working directory per example, to see every file an example writes."""

    n = 0

    def __init__(self, root: Path):
        _Box.n += 1
        self.root = root / f"ex{_Box.n}"
        self.work = self.root / "cwd"
        self.work.mkdir(parents=True)
        self.out = self.root / "out"

    def outside(self) -> set[str]:
        """Files the example wrote outside ``out`` (and outside its inputs)."""
        return {p for p in _tree(self.root) if not p.startswith(("out", "in", "cwd"))} | \
            {p for p in _tree(self.work)}


# -- scene TOML and --set ----------------------------------------------------------

_NUMBERS = st.one_of(st.integers(-2**70, 2**70), st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([0, 1, -1, 1e-300, 1e300, 1e308, 2**63, 0.5, 3]))
_VALUES = st.one_of(_NUMBERS, st.booleans(), st.text(max_size=12),
                    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=4),
                                                                         st.integers(), max_size=2))
_KEY_NAMES = st.one_of(
    st.sampled_from([f"{sec}.{k.name}" for sec, ks in scene_keys().items() if sec
                     for k in ks]),
    st.text(max_size=10).map(lambda s: f"material.{s}"), st.just("seed"),
    st.text(alphabet=st.characters(codec="utf-8"), max_size=10))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else
                                     "-inf" if v == -float("inf") else repr(v))
    return json.dumps(v) if not isinstance(v, dict) else \
        "{" + ", ".join(f"{json.dumps(k)} = {x}" for k, x in v.items()) + "}"


@FUZZ
@given(st.dictionaries(_KEY_NAMES, _VALUES, max_size=6))
def test_scene_dicts(data):
    nested: dict = {}
    for name, value in data.items():
        sec, _, key = name.partition(".")
        if key:
            if not isinstance(nested.setdefault(sec, {}), dict):
                continue
            nested[sec][key] = value
        else:
            nested[sec] = value
    try:
        scene = Scene.from_dict(nested)
    except TrisplitError:
        return
    assert Scene.from_dict(scene.to_dict()) == scene  # a valid scene round-trips


@FUZZ
@given(st.dictionaries(_KEY_NAMES, _VALUES, max_size=5), st.binary(max_size=30))
def test_scene_files_on_the_cli(base, capsys, data, junk):
    box = _Box(base["root"])
    lines = [f"{json.dumps(k) if '.' not in k else k} = {_toml_value(v)}"
             for k, v in data.items()]
    src = box.root / "in.toml"
    src.write_bytes("\n".join(lines).encode() + (junk if len(junk) % 3 == 0 else b""))
    code, _ = _cli(["run", str(src), "--out", str(box.out), *BOUNDED], capsys)
    assert not box.outside()
    if code == 0:
        assert (box.out / "summary.json").exists()
    elif box.out.exists() and (box.out / "scene.toml").exists():
        # refused after the directory was made: it says why
        assert (box.out / "stopped.json").exists() or (box.out / "summary.json").exists()


@FUZZ
@given(st.text(max_size=40), st.lists(st.sampled_from(
    ["material.m=none", "seed=-1", "loading.sigma_max=1e308", "output.max_memory_gb=inf",
     "specimen.nx=1000000", "breakage.rule=sammis", "loading.scheme=quenched",
     "material.d0=1e-200", "loading.dlnsigma=1e-17"]), max_size=2))
def test_set_items(base, capsys, item, known):
    box = _Box(base["root"])
    try:
        load_scene(None, [item, *known])
    except TrisplitError:
        pass
    _cli(["run", "--out", str(box.out), "--set", item, *[a for k in known for a in ("--set", k)],
          *BOUNDED], capsys)
    assert not box.outside()


# -- checkpoints ---------------------------------------------------------------------

_ARRAY_MUTATIONS = st.sampled_from(["set", "negate", "shrink", "grow", "dtype", "nan", "huge"])


def _mutate(a: np.ndarray, how: str, pos: int, value: int) -> np.ndarray:
    a = np.array(a)
    if a.size == 0 or how == "grow":
        return np.concatenate([a.reshape(-1), np.zeros(3, a.dtype)]).astype(a.dtype)
    flat = a.reshape(-1)
    i = pos % flat.size
    if how == "set":
        flat[i] = np.array(value).astype(a.dtype) if a.dtype.kind != "U" else str(value)
    elif how == "negate" and a.dtype.kind in "if":
        flat[i] = -flat[i] - 1
    elif how == "shrink":
        return a[: max(a.shape[0] // 2, 0)] if a.ndim else a
    elif how == "dtype" and a.dtype.kind in "iuf":
        return a.astype(np.float32 if a.dtype.kind != "f" else np.int64)
    elif how == "nan" and a.dtype.kind == "f":
        flat[i] = np.nan
    elif how == "huge" and a.dtype.kind in "iu":
        flat[i] = np.iinfo(a.dtype).max
    return a


@FUZZ
@given(st.data())
def test_crafted_checkpoints(base, capsys, data):
    box = _Box(base["root"])
    d = box.out
    shutil.copytree(base["crashed"], d)
    z, meta = checkpoint_parts(d)
    names = sorted(k for k in z if k != "meta")
    for _ in range(data.draw(st.integers(1, 3))):
        if data.draw(st.booleans()):
            name = data.draw(st.sampled_from(names))
            z[name] = _mutate(z[name], data.draw(_ARRAY_MUTATIONS), data.draw(st.integers(0, 10**6)),
                              data.draw(st.integers(-2**40, 2**40)))
        else:
            key = data.draw(st.sampled_from(["next_increment", "elapsed", "snapshots", "rng",
                                             "scene", "format", "run_id"]))
            meta[key] = data.draw(st.one_of(_VALUES, st.just([{"label": "../x", "increment": 5,
                                                                "sigma": 1.0,
                                                                "geometry": True}])))
    write_checkpoint(d, z, meta, redigest=data.draw(st.booleans()))
    os.chdir(box.work)
    try:
        _cli(["run", "--resume", str(d), "--quiet"], capsys)
    finally:
        os.chdir(base["root"])
    assert not box.outside()


@pytest.mark.slow
@settings(FUZZ, max_examples=N or 15)
@given(st.lists(st.integers(0, 10**9), min_size=1, max_size=8))
def test_bit_flipped_checkpoints(base, capsys, flips):
    box = _Box(base["root"])
    shutil.copytree(base["crashed"], box.out)
    files = sorted((box.out / checkpoint.CHECKPOINT).iterdir())  # the manifest and segments
    for f in flips:
        path = files[f % len(files)]
        raw = bytearray(path.read_bytes())
        if raw:
            raw[f % len(raw)] ^= 1 << (f % 8)
            path.write_bytes(bytes(raw))
    code, _ = _cli(["run", "--resume", str(box.out), "--quiet"], capsys)
    if code == 0:  # a flip that changed nothing the run depends on (zip padding, names)
        ref = json.loads((base["root"] / "ref-summary.json").read_text()) \
            if (base["root"] / "ref-summary.json").exists() else None
        got = json.loads((box.out / "summary.json").read_text())
        if ref is not None:
            assert got == ref


@pytest.fixture(scope="module", autouse=True)
def reference_summary(base):
    """The summary an undamaged resume gives (what a harmless bit flip must give too)."""
    d = base["root"] / "ref"
    shutil.copytree(base["crashed"], d)
    assert main(["run", "--resume", str(d), "--quiet"]) == 0
    shutil.copy(d / "summary.json", base["root"] / "ref-summary.json")


@pytest.mark.slow
def test_crafted_checkpoints_in_subprocesses_give_no_signal_and_bounded_memory(base, tmp_path):
    rng = np.random.default_rng(16)
    for i in range(3):
        d = tmp_path / f"r{i}"
        shutil.copytree(base["crashed"], d)
        z, meta = checkpoint_parts(d)
        for name in rng.choice(sorted(k for k in z if k.startswith("g_")), 2):
            z[name] = _mutate(z[name], str(rng.choice(["set", "huge", "negate"])),
                              int(rng.integers(10**6)), int(rng.integers(-99, 99)))
        write_checkpoint(d, z, meta)
        proc = subprocess.run([sys.executable, "-m", "trisplit.cli.main", "run", "--resume",
                               str(d), "--quiet"], capture_output=True, text=True, timeout=120,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
        assert proc.returncode in (0, 2) and "Traceback" not in proc.stderr, proc.stderr
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    assert peak < 2e9, f"a child reached {peak / 1e9:.2f} GB"


# -- run directory files ---------------------------------------------------------------

_RUN_FILES = ["summary.json", "series.csv", "levels.csv", "scene.toml", "snapshots/A.npz",
              "snapshots/B.npz", "grains.npz", "timing.json"]


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(_RUN_FILES), st.sampled_from(["bytes", "truncate", "flip", "swap"]),
       st.binary(max_size=200), st.integers(0, 10**9))
def test_damaged_run_directories(base, capsys, name, how, junk, pos):
    box = _Box(base["root"])
    d = box.out
    shutil.copytree(base["finished"], d)
    path = d / name
    raw = path.read_bytes()
    if how == "bytes":
        new = junk
    elif how == "truncate":
        new = raw[: pos % max(len(raw), 1)]
    elif how == "flip":
        b = bytearray(raw)
        b[pos % len(b)] ^= 1 << (pos % 8)
        new = bytes(b)
    else:  # a file of the same name but other content type
        new = (d / _RUN_FILES[pos % len(_RUN_FILES)]).read_bytes()
    path.write_bytes(new)
    try:
        open_run(d)
    except TrisplitError:
        pass
    for argv in (["export", str(d), "--format", "svg", "--at", "all", "--out",
                  str(d / "export" / "x.svg"), "--quiet"], ["validate", str(d)]):
        os.chdir(box.work)
        try:
            _cli(argv, capsys, allowed=(0, 1, 2) if argv[0] == "validate" else (0, 2))
        finally:
            os.chdir(base["root"])
    assert not box.outside()


def test_run_directory_files_that_are_not_files(base, capsys, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(base["finished"], d)
    (d / "summary.json").unlink()
    os.mkfifo(d / "summary.json")  # reading it would block forever
    _cli(["validate", str(d)], capsys, allowed=(2,))
    (d / "summary.json").unlink()
    (d / "summary.json").symlink_to("/dev/zero")
    _cli(["export", str(d), "--format", "svg", "--out", str(tmp_path / "x.svg")], capsys,
         allowed=(2,))


# -- sweep files and tables --------------------------------------------------------------

_SWEEP_KEYS = st.sampled_from(["scene", "seeds", "axes", "set", "description", "extra"])


@FUZZ
@given(st.dictionaries(_SWEEP_KEYS, st.one_of(
    _VALUES, st.dictionaries(_KEY_NAMES, st.one_of(_VALUES, st.lists(_NUMBERS, max_size=3),
                                                   st.fixed_dictionaries(
                                                       {"start": _NUMBERS, "stop": _NUMBERS,
                                                        "num": _NUMBERS})), max_size=3)),
    max_size=5))
def test_sweep_files(base, data):
    box = _Box(base["root"])
    path = box.root / "in.toml"
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict) and k in ("axes", "set"):
            tables.append(f"[{k}]\n" + "\n".join(f"{json.dumps(a)} = {_toml_value(b)}"
                                                 if not isinstance(b, dict) else
                                                 f"{json.dumps(a)} = {_toml_value(b)}"
                                                 for a, b in v.items()))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    text = "\n".join(lines + tables)
    try:
        tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError):
        assume(False)
    path.write_text(text)
    try:
        sweep = load_sweep(path)
    except TrisplitError:
        return
    except RecursionError:  # pragma: no cover - a failure: it must be one line
        raise
    runs = sweep.runs()
    assert len({r.run_id for r in runs}) == len(runs)


@FUZZ
@given(st.one_of(st.binary(max_size=400), st.lists(st.lists(st.text(max_size=8), max_size=6),
                                                    max_size=5)))
def test_results_tables(base, rows):
    box = _Box(base["root"])
    path = box.root / "results.csv"
    if isinstance(rows, bytes):
        path.write_bytes(rows)
    else:
        path.write_text("\n".join(",".join(r) for r in rows))
    try:
        table = read_table(path)
    except TrisplitError:
        return
    assert all(isinstance(r, dict) and None not in r.values() for r in table)


# -- issue 30: 3D run directories, 3D checkpoints, 3D VTU, fit inputs and directories, links ---

@pytest.fixture(scope="module")
def base3(tmp_path_factory):
    from untrusted import crashed_run_of, finished_run_of

    root = tmp_path_factory.mktemp("fuzz3")
    return {"crashed": crashed_run_of(3, root / "crashed"),
            "finished": finished_run_of(3, root / "finished"), "root": root}


@pytest.fixture()
def guard(monkeypatch):
    """The memory bound of these examples: the guard every reader is held to."""
    monkeypatch.setenv("TRISPLIT_MAX_MEMORY_GB", "1")


_RUN_FILES3 = ["summary.json", "series.csv", "levels.csv", "scene.toml", "snapshots/A.npz",
               "snapshots/B.npz", "grains.npz"]
_JSON_VALUES = st.one_of(_VALUES, st.none(), st.just(1e10), st.just(-1), st.just("x"))


def _damage(d: Path, name: str, how: str, junk: bytes, pos: int) -> None:
    path = d / name
    raw = path.read_bytes()
    if how == "bytes":
        new = junk
    elif how == "truncate":
        new = raw[: pos % max(len(raw), 1)]
    elif how == "flip":
        b = bytearray(raw)
        b[pos % len(b)] ^= 1 << (pos % 8)
        new = bytes(b)
    else:
        new = (d / _RUN_FILES3[pos % len(_RUN_FILES3)]).read_bytes()
    path.write_bytes(new)


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(_RUN_FILES3), st.sampled_from(["bytes", "truncate", "flip", "swap"]),
       st.binary(max_size=200), st.integers(0, 10**9))
def test_damaged_3d_run_directories(base3, capsys, guard, name, how, junk, pos):
    box = _Box(base3["root"])
    d = box.out
    shutil.copytree(base3["finished"], d)
    _damage(d, name, how, junk, pos)
    for argv in (["export", str(d), "--format", "vtu", "--quiet"], ["validate", str(d)]):
        os.chdir(box.work)
        try:
            _cli(argv, capsys, allowed=(0, 1, 2) if argv[0] == "validate" else (0, 2))
        finally:
            os.chdir(base3["root"])
    assert not box.outside()


@FUZZ
@given(st.dictionaries(st.sampled_from(["lattice_scale_exponent", "grains", "increments", "sigma",
                                        "sigma_start", "level_counts", "dim", "scene", "run_id",
                                        "stop_reason", "splits"]), _JSON_VALUES, min_size=1,
                       max_size=3))
def test_3d_summaries(base3, capsys, guard, edits):
    box = _Box(base3["root"])
    d = box.out
    shutil.copytree(base3["finished"], d)
    s = json.loads((d / "summary.json").read_text())
    s.update(edits)
    (d / "summary.json").write_text(json.dumps(s))
    _cli(["validate", str(d)], capsys, allowed=(0, 1, 2))
    assert not box.outside()


@FUZZ
@given(st.data())
def test_crafted_3d_checkpoints(base3, capsys, guard, data):
    box = _Box(base3["root"])
    d = box.out
    shutil.copytree(base3["crashed"], d)
    z, meta = checkpoint_parts(d)
    names = sorted(k for k in z if k != "meta")
    for _ in range(data.draw(st.integers(1, 3))):
        if data.draw(st.booleans()):
            name = data.draw(st.sampled_from(names))
            z[name] = _mutate(z[name], data.draw(_ARRAY_MUTATIONS),
                              data.draw(st.integers(0, 10**6)), data.draw(st.integers(-2**40, 2**40)))
        else:
            key = data.draw(st.sampled_from(["next_increment", "elapsed", "snapshots", "rng",
                                             "scene", "format", "run_id", "dim"]))
            meta[key] = data.draw(st.one_of(_JSON_VALUES, st.just(2**63), st.just(float("inf"))))
    write_checkpoint(d, z, meta, redigest=data.draw(st.booleans()))
    os.chdir(box.work)
    try:
        _cli(["run", "--resume", str(d), "--quiet"], capsys)
    finally:
        os.chdir(base3["root"])
    assert not box.outside()


@pytest.fixture(scope="module")
def vtu3(base3):
    out = base3["root"] / "vtu" / "last.vtu"
    assert main(["export", str(base3["finished"]), "--format", "vtu", "--at", "last", "--out",
                 str(out), "--quiet"]) == 0
    return out.read_bytes()


_VTU_FIELDS = ["S", "d0_mm", "nx", "ny", "nz", "periodic", "max_level", "sigma", "increment"]


@FUZZ
@given(st.one_of(
    st.tuples(st.just("field"), st.sampled_from(_VTU_FIELDS),
              st.sampled_from(["1e5", "5e9", "1e30", "nan", "inf", "2.5", "-1", "0", "1", "",
                               "x", "1 2"])),
    st.tuples(st.just("flip"), st.integers(0, 10**9), st.integers(0, 7)),
    st.tuples(st.just("cut"), st.integers(0, 10**9), st.just(0))))
def test_3d_vtu_files(base3, vtu3, capsys, guard, edit):
    import re

    box = _Box(base3["root"])
    data = vtu3
    if edit[0] == "field":
        pat = re.compile(rb'(Name="' + edit[1].encode() + rb'" NumberOfTuples="1" '
                         rb'format="ascii">)([^<]*)(<)')
        data = pat.sub(lambda m: m.group(1) + edit[2].encode() + m.group(3), data, count=1)
    elif edit[0] == "flip":
        b = bytearray(data)
        b[edit[1] % len(b)] ^= 1 << edit[2]
        data = bytes(b)
    else:
        data = data[: edit[1] % len(data)]
    path = box.root / "x.vtu"
    path.write_bytes(data)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        _cli(["validate", str(path)], capsys, allowed=(0, 1, 2))


_CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.sampled_from(["1e308", "1e-310", "5e-324", "0", "-1", "100", "x", "",
                                    "1" * 200_000]),
                   st.integers(-10, 1000).map(str))


@FUZZ
@given(st.sampled_from(["data", "compression"]),
       st.lists(st.tuples(_CELLS, _CELLS, _CELLS), max_size=6), st.binary(max_size=40))
def test_fit_inputs(base, which, rows, junk):
    from trisplit.errors import FitDataError
    from trisplit.studies.fit_data import parse_compression, parse_grading, read_data

    box = _Box(base["root"])
    cols = "sigma_MPa,d_mm,percent_finer" if which == "data" else "sigma_MPa,e"
    text = cols + "\n" + "".join(",".join(r[: 3 if which == "data" else 2]) + "\n" for r in rows)
    path = box.root / "in.csv"
    path.write_bytes(text.encode() + (junk if len(junk) % 4 == 0 else b""))
    try:
        if which == "data":
            data = read_data(path)
            assert data.n_points >= 1 and np.isfinite(data.sigma).all()
        else:
            parse_compression(path.read_text(errors="replace"), "e.csv")
    except FitDataError:
        pass
    try:
        parse_grading(text)
    except FitDataError:
        pass


@FUZZ
@given(st.sampled_from(["setup.json", "candidates.csv"]),
       st.one_of(st.binary(max_size=300), st.just(b"[" * 100_000 + b"]" * 100_000),
                 st.lists(st.text(max_size=10), max_size=11).map(
                     lambda r: ("cid,stage,m,a,sigma0,misfit,misfit_seed_sd,capped,grains,"
                                "wall_time_s,pred\n" + ",".join(r) + "\n").encode())))
def test_fit_directories(base, capsys, name, raw):
    box = _Box(base["root"])
    data = box.root / "data.csv"
    data.write_text("sigma_MPa,d_mm,percent_finer\n10,1,100\n10,0.5,60\n")
    box.out.mkdir()
    (box.out / name).write_bytes(raw)
    from trisplit.errors import FitDataError
    from trisplit.studies.fit import _claim
    from trisplit.studies.fit_search import CandidateTable

    try:  # the readers of a rerun, without running a fit
        if name == "setup.json":
            _claim(box.out, {"size": 2}, ("m",))
        else:
            CandidateTable(box.out / name)
    except FitDataError:
        pass


_WRITES = {"export vtu": (["export", "{d}", "--format", "vtu", "--quiet"], "export"),
           "export png": (["export", "{d}", "--format", "png", "--width", "320", "--quiet"],
                          "export"),
           "figures": (["figures", "{d}", "--quiet"], "figures")}


@pytest.mark.slow
@settings(FUZZ, max_examples=N or 6)  # each example runs a command; test_untrusted_30 has them all
@given(st.sampled_from(sorted(_WRITES)), st.sampled_from([2, 3]),
       st.sampled_from(["folder", "sub", "file"]))
def test_symlinked_sub_folders(base, base3, capsys, guard, command, dim, how):
    if dim == 3 and command == "export png":
        return
    box = _Box(base["root"])
    d = box.out
    shutil.copytree((base if dim == 2 else base3)["finished"], d)
    argv, folder = _WRITES[command]
    argv = [a.format(d=d) for a in argv]
    outside = box.root / "in-outside"  # "in*" is an input of the example, watched below
    outside.mkdir()
    (outside / "mine").write_text("x")
    target = d / folder
    if how == "folder":
        target.symlink_to(outside, target_is_directory=True)
    elif how == "sub":
        target.mkdir(exist_ok=True)
        (target / "sections").symlink_to(outside, target_is_directory=True)
        argv = argv if folder == "figures" else [*argv, "--out", str(target / "sections" / "x.pvd")]
    else:
        _cli(argv, capsys)
        for p in target.rglob("*"):
            if p.is_file():
                p.unlink()
                p.symlink_to(outside / "mine")
    _cli(argv, capsys)
    assert sorted(p.name for p in outside.iterdir()) == ["mine"]
    assert (outside / "mine").read_text() == "x"
