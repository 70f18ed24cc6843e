"""Every file trisplit reads is untrusted input (issue 16): one regression test per break.

Each test here failed on the code before the fix (a traceback, a crash, a
file outside the run directory, or a silently wrong result).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import slow_but
from trisplit.cli.main import main
from trisplit.engine.memory import ENV_MAX_MEMORY
from trisplit.engine.records import Recorder
from trisplit.errors import CapacityError, RunDirError
from trisplit.io import checkpoint
from trisplit.io.ownership import lock
from trisplit.io.run_reader import open_run
from trisplit.io.rundir import RunDir
from trisplit.io.runner import resume_run, run_scene
from trisplit.model.scene import Scene
from untrusted import (
    checkpoint_parts,
    copy_run,
    crashed_run,
    finished_run,
    one_line_exit_2,
    write_checkpoint,
)


@pytest.fixture(scope="module")
def crashed(tmp_path_factory):
    return crashed_run(tmp_path_factory.mktemp("crashed") / "run")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    return finished_run(tmp_path_factory.mktemp("finished") / "run")


# -- 16.1: a checkpoint is checked before it is used --------------------------------

def _set(name, value):
    def f(z, meta):
        z[name] = value(z[name]) if callable(value) else value
    return f


def _meta(key, value):
    def f(z, meta):
        meta[key] = value
    return f


def _label(z, meta):
    meta["snapshots"][0]["label"] = "../../outside"


def _abs_label(z, meta):
    meta["snapshots"][0]["label"] = "/tmp/i16-abs-outside"


def _parent(z, meta):
    z["g_parent"] = z["g_parent"].copy()
    z["g_parent"][-2:] = 10**6


def _neg_parent(z, meta):
    z["g_parent"] = z["g_parent"].copy()
    z["g_parent"][-2:] = -5


def _twice(z, meta):  # the last split's grain made to be the first's: a node split twice
    p = z["g_parent"] = z["g_parent"].copy()
    n0 = int((p == -1).sum())
    p[-2:] = p[n0]


def _dirs(z, meta):
    z["g_dirs"] = z["g_dirs"].copy()
    z["g_dirs"][7] = 9


def _cnt0(z, meta):
    z["g_cnt_split"] = z["g_cnt_split"].copy()
    z["g_cnt_split"][0, 1] = 0


def _level(z, meta):
    z["g_level"] = z["g_level"].copy()
    z["g_level"][-1] = -3


def _nan_sigma(z, meta):
    z["r_sigma"] = z["r_sigma"].copy()
    z["r_sigma"][-1] = np.nan


CRAFTED = {
    "label ../../outside": _label,
    "absolute label": _abs_label,
    "short g_level_counts": _set("g_level_counts", lambda a: a[:3]),
    "g_parent out of range": _parent,
    "negative parent": _neg_parent,
    "a node split twice": _twice,
    "g_dirs = 9": _dirs,
    "cnt = 0": _cnt0,
    "short g_cnt_split": _set("g_cnt_split", lambda a: a[:-1]),
    "negative level": _level,
    "NaN r_sigma": _nan_sigma,
    "next_increment = 1": _meta("next_increment", 1),
    "float rx": _set("g_rx", lambda a: a.astype(np.float64)),
    "2-D parent": _set("g_parent", lambda a: a.reshape(1, -1)),
    "rng named seed": lambda z, m: m["rng"].__setitem__("bit_generator", "seed"),
    "negative elapsed": _meta("elapsed", -1.0),
}


@pytest.mark.parametrize("name", list(CRAFTED))
def test_a_crafted_checkpoint_is_one_line_and_exit_2(crashed, tmp_path, capsys, name,
                                                      monkeypatch):
    d = copy_run(crashed, tmp_path / "run")
    z, meta = checkpoint_parts(d)
    CRAFTED[name](z, meta)
    write_checkpoint(d, z, meta)
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    err = one_line_exit_2(capsys, ["run", "--resume", str(d), "--quiet"])
    assert "checkpoint" in err
    # nothing written outside the run directory (16.1's ../../outside.npz)
    assert sorted(p.name for p in tmp_path.rglob("*.npz") if d not in p.parents) == []
    assert not Path("/tmp/i16-abs-outside.npz").exists()


@pytest.mark.parametrize("name", slow_but(["g_parent out of range", "a node split twice", "g_dirs = 9"],
                                          "a node split twice"))
def test_a_crafted_checkpoint_in_a_subprocess_is_no_signal(crashed, tmp_path, name):
    # on the old code these segfaulted or hung inside the compiled kernels
    d = copy_run(crashed, tmp_path / name.replace(" ", "_"))
    z, meta = checkpoint_parts(d)
    CRAFTED[name](z, meta)
    write_checkpoint(d, z, meta)
    proc = subprocess.run([sys.executable, "-m", "trisplit.cli.main", "run", "--resume",
                           str(d), "--quiet"], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, (name, proc.stderr)


def test_an_edited_checkpoint_fails_its_digest(crashed, tmp_path, capsys):
    d = copy_run(crashed, tmp_path / "run")
    z, meta = checkpoint_parts(d)
    meta["elapsed"] = 1e6  # harmless in itself: only the digest can tell
    write_checkpoint(d, z, meta, redigest=False)
    assert "digest does not match" in one_line_exit_2(capsys, ["run", "--resume", str(d)])


def test_a_sound_checkpoint_still_resumes(crashed, tmp_path):
    d = copy_run(crashed, tmp_path / "run")
    z, meta = checkpoint_parts(d)
    write_checkpoint(d, z, meta)  # rewritten, same content
    assert main(["run", "--resume", str(d), "--quiet"]) == 0


def test_a_checkpoint_of_another_scene_is_refused(crashed, tmp_path, capsys):
    other = crashed_run(tmp_path / "other", {"seed": 5, "loading": {"sigma_max": 1.6},
                                             "output": {"checkpoint_every": 1,
                                                        "checkpoint_seconds": 0}})
    d = copy_run(crashed, tmp_path / "run")
    shutil.rmtree(d / checkpoint.CHECKPOINT)
    shutil.copytree(other / checkpoint.CHECKPOINT, d / checkpoint.CHECKPOINT)
    assert "different scene" in one_line_exit_2(capsys, ["run", "--resume", str(d)])


# -- 16.3: the memory guard counts records and snapshots ------------------------------

def test_records_count_against_the_cap(tmp_path, capsys):
    # 16.3: dlnsigma = 1e-5 on 1 x 1 grew to 1.38 GB under a 0.01 GB cap; here 2 MB
    out = tmp_path / "o"
    err = one_line_exit_2(capsys, ["run", "--out", str(out), "--set", "specimen.nx=1",
                                   "--set", "specimen.ny=1", "--set", "loading.dlnsigma=1e-5",
                                   "--set", "output.max_memory_gb=0.002"])
    assert "records and snapshots" in err
    stopped = json.loads((out / "stopped.json").read_text())
    assert stopped["error"] == "CapacityError" and stopped["increments_done"] > 100


def test_snapshots_count_against_the_cap(tmp_path, capsys):
    out = tmp_path / "o"
    err = one_line_exit_2(capsys, ["run", "--out", str(out), "--set", "output.snapshot_every=1",
                                   "--set", "output.max_memory_gb=0.003"])
    assert "snapshot" in err and (out / "stopped.json").exists()


class _Oom:
    def on_increment(self, state, row):
        if row.increment == 4:
            raise MemoryError

    def on_end(self, state, reason):
        pass


def test_memory_error_is_the_clean_stop(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(CapacityError, match="MemoryError at increment"):
        run_scene(Scene.from_dict({"loading": {"sigma_max": 1.3}}), out, (_Oom(),))
    stopped = json.loads((out / "stopped.json").read_text())
    assert stopped["error"] == "CapacityError" and not (out / "summary.json").exists()


def test_recorder_counts_what_it_holds():
    from trisplit.engine.memory import Budget

    b = Budget(1.0)
    sc = Scene.from_dict({"loading": {"sigma_max": 1.2}})
    from trisplit.model.simulation import Simulation

    sim = Simulation(sc)
    sim.run()
    assert sim.recorder.nbytes > 0 and sim.state.budget.held == sim.recorder.nbytes
    r = Recorder(budget=b)
    assert r.nbytes == 0 and b.held == 0


@pytest.mark.parametrize("setting", ["output.max_memory_gb=1e308"])
def test_a_huge_cap_is_one_line(tmp_path, capsys, setting):
    one_line_exit_2(capsys, ["run", "--out", str(tmp_path / "o"), "--set", setting])
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("raw", ["inf", "1e308", "nan", "abc", "-1"])
def test_a_bad_cap_in_the_environment_is_one_line_before_out(tmp_path, capsys, monkeypatch,
                                                               raw):
    monkeypatch.setenv(ENV_MAX_MEMORY, raw)
    err = one_line_exit_2(capsys, ["run", "--out", str(tmp_path / "o")])
    assert ENV_MAX_MEMORY in err and not (tmp_path / "o").exists()


# -- 16.4: one run per directory ------------------------------------------------------

def test_the_library_refuses_a_directory_holding_another_run(finished, tmp_path):
    from trisplit.io.runner import run_scene
    from trisplit.model.scene import load_scene

    d = copy_run(finished, tmp_path / "run")
    before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    with pytest.raises(RunDirError, match="holding another run.*overwrite=True"):
        run_scene(load_scene(set={"loading.sigma_max": 1.2}), d)
    assert {p: p.read_bytes() for p in d.rglob("*") if p.is_file()} == before


def test_the_cli_replaces_a_finished_run_as_0_1_did_and_says_so(finished, tmp_path, capsys):
    d = copy_run(finished, tmp_path / "run")
    (d / "export").mkdir()
    (d / "export" / "old.png").write_bytes(b"x")
    assert main(["run", "--out", str(d), "--set", "loading.sigma_max=1.2"]) == 0
    assert "replacing the run in" in capsys.readouterr().err
    assert not (d / "export").exists()
    assert open_run(d).summary["sigma"] <= 1.2


def test_the_cli_keeps_an_unfinished_run_unless_overwrite(finished, crashed, tmp_path, capsys):
    d = copy_run(finished, tmp_path / "run")
    (d / "summary.json").unlink()
    z, meta = checkpoint.read_parts(crashed / checkpoint.CHECKPOINT)
    checkpoint.write_parts(d / checkpoint.CHECKPOINT, z, meta)  # a resumable run's checkpoint
    before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    err = one_line_exit_2(capsys, ["run", "--out", str(d), "--set", "loading.sigma_max=1.2"])
    assert "--overwrite" in err and "unfinished run that --resume can continue" in err
    assert {p: p.read_bytes() for p in d.rglob("*") if p.is_file()} == before
    assert main(["run", "--out", str(d), "--overwrite", "--quiet", "--set",
                 "loading.sigma_max=1.2"]) == 0
    assert not (d / checkpoint.CHECKPOINT).exists() and (d / "summary.json").is_file()


def test_overwrite_removes_what_the_old_run_wrote(finished, tmp_path):
    d = copy_run(finished, tmp_path / "run")
    (d / "export").mkdir()
    (d / "export" / "old.png").write_bytes(b"x")
    (d / "figures").mkdir()
    (d / "snapshots" / "ZZ.npz").write_bytes(b"old")
    (d / "notes.txt").write_text("mine")
    assert main(["run", "--out", str(d), "--overwrite", "--quiet", "--set",
                 "loading.sigma_max=1.2", "--set", "output.state=false"]) == 0
    assert not (d / "export").exists() and not (d / "figures").exists()
    assert not (d / "snapshots" / "ZZ.npz").exists() and not (d / "grains.npz").exists()
    assert (d / "notes.txt").read_text() == "mine"
    run = open_run(d)
    assert [sn.label for sn in run.snapshots] == [p.stem for p in sorted(
        (d / "snapshots").glob("*.npz"))]


def test_a_locked_directory_is_refused(tmp_path, capsys):
    d = tmp_path / "run"
    with lock(d):
        proc = subprocess.run([sys.executable, "-m", "trisplit.cli.main", "run", "--out", str(d),
                               "--quiet"], capture_output=True, text=True, timeout=120,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == 2 and "locked by another trisplit process" in proc.stderr
    assert main(["run", "--out", str(d), "--quiet", "--set", "loading.sigma_max=1.2"]) == 0


def test_files_of_another_run_are_refused(finished, tmp_path, capsys):
    other = finished_run(tmp_path / "other", geometry="true")
    for name in ("snapshots/A.npz", "grains.npz", "summary.json"):
        d = copy_run(finished, tmp_path / name.replace("/", "_"))
        # the same files, but of a run of another scene
        assert main(["run", "--out", str(d), "--overwrite", "--quiet", "--seed", "9",
                     "--set", "loading.sigma_max=1.4", "--set", "output.snapshot_every=10"]) == 0
        (d / name).write_bytes((other / name).read_bytes())
        with pytest.raises(RunDirError, match="of another run"):
            open_run(d)
        at = ["--at", "A"] if name.startswith("snapshots") else []
        err = one_line_exit_2(capsys, ["export", str(d), "--format", "png", *at, "--out",
                                       str(tmp_path / f"{name[-8:]}.png")])
        assert "another run" in err


def test_summary_and_series_must_agree(finished, tmp_path):
    d = copy_run(finished, tmp_path / "run")
    lines = (d / "series.csv").read_text().splitlines(keepends=True)
    (d / "series.csv").write_text("".join(lines[:-3]))
    with pytest.raises(RunDirError, match="not of one run"):
        open_run(d)


# -- 16.5: tracebacks become one line ------------------------------------------------

DAMAGE = {
    "empty": b"",
    "truncated": None,  # the first half of the real file
    "garbage": b"PK\x03\x04" + bytes(range(256)) * 4,
}


@pytest.mark.parametrize("kind", list(DAMAGE))
@pytest.mark.parametrize("name", ["snapshots/B.npz", "grains.npz"])
@pytest.mark.parametrize("command", slow_but([["export", "--format", "png", "--at", "all"],
                                               ["validate"], ["figures"]], ["validate"],
                                              ["export", "--format", "png", "--at", "all"]))
def test_damaged_npz_in_readers_is_one_line(finished, tmp_path, capsys, kind, name, command):
    d = copy_run(finished, tmp_path / "run")
    data = DAMAGE[kind]
    if data is None:
        data = (d / name).read_bytes()[: (d / name).stat().st_size // 2]
    (d / name).write_bytes(data)
    argv = [command[0], str(d), *command[1:]]
    if command[0] == "export":
        argv += ["--out", str(tmp_path / "x.png")]
    code = main(argv)
    err = capsys.readouterr().err
    if code == 0:  # a reader that did not need this file
        return
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err


@pytest.mark.parametrize("text", slow_but(["[1,2,3]", "{}", '{"grains": 1}', "", "nul\x00l", "{" * 5000],
                                          "{}"))
def test_a_tampered_summary_is_one_line(finished, tmp_path, capsys, text):
    d = copy_run(finished, tmp_path / "run")
    (d / "summary.json").write_text(text)
    for argv in (["export", str(d), "--format", "svg", "--out", str(tmp_path / "x.svg")],
                 ["validate", str(d)], ["figures", str(d)]):
        assert main(argv) in (0, 2)
        err = capsys.readouterr().err
        assert "Traceback" not in err and err.count("\n") <= 1
    with pytest.raises(RunDirError):
        open_run(d)


@pytest.mark.parametrize("text", ["", "increment\n", "a,b\n1,2\n", "\xff\xfe"])
def test_a_damaged_series_is_one_line(finished, tmp_path, capsys, text):
    d = copy_run(finished, tmp_path / "run")
    (d / "series.csv").write_bytes(text.encode("latin-1"))
    one_line_exit_2(capsys, ["figures", str(d)])
    with pytest.raises(RunDirError):
        open_run(d)


# -- 16.6: inputs whose arithmetic cannot hold ---------------------------------------

@pytest.mark.parametrize("setting", ["material.d0=1e-200", "material.sigma0=1e308",
                                     "loading.sigma_max=1e308", "loading.dlnsigma=1e-300",
                                     "material.d0=1e300"])
def test_arithmetic_that_cannot_hold_is_refused(tmp_path, capsys, setting):
    err = one_line_exit_2(capsys, ["run", "--out", str(tmp_path / "o"), "--set", setting])
    assert setting.split("=")[0] in err and "float64" in err
    assert not (tmp_path / "o").exists()


def test_negative_voids_ratio_is_recorded_and_warned_once(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "--out", str(out), "--set", "material.m=0.5",
                 "--set", "loading.sigma_max=1.2"]) == 0
    err = capsys.readouterr().err
    assert err.count("voids ratio e < 0 from increment 2") == 1 and err.count("\n") == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["voids_ratio_negative_from"] == 2 and s["voids_ratio"] < 0
    ok = finished_run(tmp_path / "ok")
    assert json.loads((ok / "summary.json").read_text())["voids_ratio_negative_from"] is None


# -- 16.8: loose ends ---------------------------------------------------------------------

def test_a_set_item_holds_one_key(tmp_path, capsys):
    err = one_line_exit_2(capsys, ["run", "--out", str(tmp_path / "o"), "--set",
                                   "material.m=5\nseed=3"])
    assert "line break" in err


def test_none_does_not_reset_a_required_key(tmp_path, capsys):
    err = one_line_exit_2(capsys, ["run", "--out", str(tmp_path / "o"), "--set",
                                   "material.m=none"])
    assert "material.m: expected a number > 0, got nothing" in err
    assert Scene.from_dict({"loading": {"max_grains": None}}).loading.max_grains is None


def test_empty_out_is_refused(capsys):
    assert "--out: expected a directory, got an empty name" in one_line_exit_2(
        capsys, ["run", "--out", ""])


@pytest.mark.parametrize("key", ["material.\x1b[31mred", "seed\x07x", "\x1b]0;title\x07.k"])
def test_unknown_keys_are_escaped(tmp_path, capsys, key):
    scene = tmp_path / "s.toml"
    scene.write_text(f'["{key.split(".")[0]}"]\n"{key.split(".")[-1]}" = 1\n'
                     .encode("unicode_escape").decode().replace("\\n", "\n"))
    err = one_line_exit_2(capsys, ["run", str(scene), "--out", str(tmp_path / "o")])
    assert "\x1b" not in err and "\x07" not in err


def test_an_error_after_out_is_made_leaves_stopped_json(tmp_path, capsys):
    out = tmp_path / "o"
    one_line_exit_2(capsys, ["run", "--out", str(out), "--set", "specimen.nx=1000000",
                             "--set", "specimen.ny=1000000"])
    assert (out / "scene.toml").exists()
    assert json.loads((out / "stopped.json").read_text())["error"] == "CapacityError"


def test_dev_zero_and_fifos_are_refused_at_once(tmp_path, capsys):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for src in ("/dev/zero", str(fifo)):
        assert "expected a TOML file" in one_line_exit_2(capsys, ["run", src, "--out",
                                                                  str(tmp_path / "o")])
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (2 << 20))
    assert "at most" in one_line_exit_2(capsys, ["run", str(big), "--out", str(tmp_path / "o")])


def test_the_printed_time_includes_writing(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path / "o"), "--set", "loading.sigma_max=1.2"]) == 0
    out = capsys.readouterr().out
    assert " s loading + " in out and " s writing -> " in out


def test_rundir_readers_check_run_ids_only_when_stamped(finished, tmp_path):
    # a run directory of trisplit 0.2 (no run ids) still reads
    d = copy_run(finished, tmp_path / "run")
    s = json.loads((d / "summary.json").read_text())
    del s["run_id"]
    (d / "summary.json").write_text(json.dumps(s))
    assert open_run(d).summary["grains"] == s["grains"]
    assert RunDir(d).run_id() == json.loads((finished / "summary.json").read_text())["run_id"]


def test_resume_holds_the_lock(crashed, tmp_path):
    d = copy_run(crashed, tmp_path / "run")
    with lock(d), pytest.raises(RunDirError, match="locked"):
        resume_run(d)


def test_stop_at_negative_e_stops_there_and_resumes_to_the_same_files(tmp_path):
    from untrusted import Crash, CrashAt

    scene = Scene.from_dict({"material": {"m": 0.5}, "loading": {"sigma_max": 0.001,
                                                                 "stop_at_negative_e": True},
                             "output": {"checkpoint_every": 1, "checkpoint_seconds": 0}})
    ref = run_scene(scene, tmp_path / "ref")
    first = ref.summary["voids_ratio_negative_from"]
    assert ref.summary["stop_reason"] == "voids_ratio" and first == ref.summary["increments"]
    free = run_scene(scene.replace(loading={"stop_at_negative_e": False}), tmp_path / "free")
    assert free.summary["voids_ratio_negative_from"] == first < free.summary["increments"]
    with pytest.raises(Crash):
        run_scene(scene, tmp_path / "cut", (CrashAt(first),))  # checkpoint at the stop
    resume_run(tmp_path / "cut")
    for name in ("summary.json", "series.csv", "levels.csv", "grains.npz"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes()


@pytest.mark.parametrize("label", ["../../summary", "/etc/passwd", "A/../B", "a", ""])
def test_a_snapshot_label_is_never_a_path(finished, tmp_path, label):
    with pytest.raises(RunDirError, match="expected a label"):
        RunDir(finished).read_snapshot(label)


@pytest.mark.parametrize("column, value", [("dirs", -3), ("dirs", 9), ("level", -1)])
@pytest.mark.parametrize("argv", [["export", "{run}", "--format", "png", "--out", "{out}/a.png"],
                                  ["export", "{run}", "--format", "vtu", "--out", "{out}/v"],
                                  ["validate", "{run}"]])
def test_a_crafted_grain_column_in_grains_npz_is_one_line(finished, tmp_path, capsys,
                                                          column, value, argv):
    # found by a check after issue 12's fast reader: a live grain's direction of -3
    # was an IndexError traceback in export and validate
    run = tmp_path / "run"
    run.mkdir()
    for f in Path(finished).iterdir():
        if f.is_file():
            (run / f.name).write_bytes(f.read_bytes())
    z = dict(np.load(run / "grains.npz"))
    z[column] = z[column].copy()
    z[column][z["leaves"][7]] = value
    np.savez_compressed(run / "grains.npz", **z)
    code = main([a.format(run=run, out=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert "a damaged or crafted file" in err or "expected" in err
