import json
import os
import subprocess
import sys

import numpy as np
import pytest

from trisplit.cli.main import main
from trisplit.model.scene import load_scene

SMALL = ["--set", "loading.sigma_max=1.5"]
CONTRACT_SUMMARY = {"grains", "sigma", "increments", "splits", "fractal_dimension",
                    "voids_ratio", "uniformity", "seed", "scene"}
CONTRACT_SERIES = "increment,sigma,grains,splits,rounds,new_surface,voids_ratio,uniformity"


def _files(d):
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


def test_run_writes_the_contract_files(tmp_path):
    assert main(["run", "--out", str(tmp_path), "--quiet", *SMALL]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert CONTRACT_SUMMARY <= set(summary)
    lines = (tmp_path / "series.csv").read_text().splitlines()
    assert lines[0] == CONTRACT_SERIES
    assert len(lines) - 1 == summary["increments"]
    last = lines[-1].split(",")
    assert int(last[2]) == summary["grains"]
    assert summary["scene"]["material"] == {"m": 5.0, "a": 5.0, "sigma0": 50.0, "d0": 0.5,
                                           "gamma": 50.0, "M": 1.0, "K0": 0.6, "e0": 0.7}
    assert (tmp_path / "levels.csv").exists() and (tmp_path / "snapshots" / "A.npz").exists()
    with np.load(tmp_path / "grains.npz") as z:
        assert z["leaves"].size == summary["grains"]
        assert {"level", "parent", "birth"} <= set(z.files)


@pytest.mark.parametrize("seed", [0, 7, 123])
def test_same_scene_and_seed_give_the_same_bytes(tmp_path, seed):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert main(["run", "--out", str(d), "--quiet", "--seed", str(seed), *SMALL]) == 0
    assert _files(a) == _files(b)


def test_different_seeds_differ(tmp_path):
    outs = []
    for seed in (1, 2, 3):
        d = tmp_path / str(seed)
        main(["run", "--out", str(d), "--quiet", "--seed", str(seed), *SMALL])
        outs.append((d / "series.csv").read_bytes())
    assert len(set(outs)) == 3


@pytest.mark.parametrize("argv, message", [
    (["--set", "material.m=0"], "material.m: expected a number > 0, got 0"),
    (["--set", "material.a=-1"], "material.a: expected a number >= 0, got -1"),
    (["--set", "specimen.nx=0"], "specimen.nx: expected an integer >= 1, got 0"),
    (["--set", "material.mm=5"], "material.mm: unknown key (did you mean 'm'?)"),
    (["--set", "specimen.nx=2.5"], "specimen.nx: expected an integer >= 1, got 2.5"),
    (["--set", "loading.sigma_max=fast"], "loading.sigma_max: expected a number > 0, got 'fast'"),
    (["--set", "specimen.pattern=zigzag"], "specimen.pattern: expected one of"),
    (["no-such-scene.toml"], "no such file"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (out / "summary.json").exists()


def test_malformed_toml_names_the_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = 1\n[material]\nm = = 5\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "malformed TOML" in err and "line 3" in err


def test_set_overrides_and_seed_reach_the_scene():
    s = load_scene(None, ["material.a=4", "specimen.pattern=alternating", "seed=9"], seed=11)
    assert (s.material.a, s.specimen.pattern, s.seed) == (4.0, "alternating", 11)


def test_installed_command_runs_the_paper_scene(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "trisplit.cli.main", "run", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scene"]["material"]["m"] == 5.0 and summary["scene"]["material"]["a"] == 5.0
    assert summary["grains"] > 10_000 and 1.0 < summary["fractal_dimension"] < 2.0
    assert "grains after" in proc.stdout


def _one_clean_line(capsys):
    err = capsys.readouterr().err
    assert err.startswith("trisplit: error: ") and err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("make, message", [
    (lambda d: d, "expected a TOML file, got a directory"),
    (lambda d: (d / "bin.toml").write_bytes(b"seed = 1\n\xff\xfe\n") and d / "bin.toml",
     "expected UTF-8 TOML text, got undecodable bytes"),
    (lambda d: (d / "s.toml").write_text("seed = 1\n[materal]\nm = 5\n") and d / "s.toml",
     "materal: unknown scene key (did you mean 'material'?)"),
    (lambda d: (d / "s.toml").write_text("[loading]\nsigma_max = '4'\n") and d / "s.toml",
     "loading.sigma_max: expected a number > 0, got '4'"),
    (lambda d: (d / "s.toml").write_text("[output]\ncheckpoint_every = -1\n") and d / "s.toml",
     "output.checkpoint_every: expected an integer >= 0, got -1"),
    (lambda d: (d / "s.toml").write_text("[output]\nmax_memory_gb = 0\n") and d / "s.toml",
     "output.max_memory_gb: expected a number > 0 and <= 1e+09 (or absent), got 0"),
    (lambda d: (d / "s.toml").write_text('[specimen]\n"n\\nx" = 1\n') and d / "s.toml",
     "specimen.n\\nx: unknown key"),
])
def test_bad_scene_files(tmp_path, capsys, make, message):
    scene = make(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out)]) == 2
    assert message in _one_clean_line(capsys)
    assert not (out / "summary.json").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads and writes every file")
def test_unreadable_scene_and_unwritable_out(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text("seed = 1\n")
    scene.chmod(0)
    assert main(["run", str(scene), "--out", str(tmp_path / "o")]) == 2
    assert "expected a readable file, got permission denied" in _one_clean_line(capsys)
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main(["run", "--out", str(locked / "o"), *SMALL]) == 2
    assert "expected a writable directory" in _one_clean_line(capsys)


@pytest.mark.parametrize("argv, message", [
    (["--out", "{file}"], "expected a directory, got a file"),
    (["--out", "{file}/sub"], "expected a writable directory, got Not a directory"),
    (["--seed", "abc"], "argument --seed: invalid int value: 'abc'"),
    (["--seed", "-2"], "seed: expected an integer >= 0, got -2"),
    (["--set", "loading"], "--set 'loading': expected section.key=value, got no '='"),
    (["--set", "a.b.c=1"], "expected section.key=value or seed=N"),
    (["--set", "material=5"], "material: expected a table [material], got 5"),
    (["--set", "loading.scheme=fast"], "loading.scheme: expected one of ['paper', 'quenched'], got 'fast'"),
    (["--set", "output.checkpoint_seconds=soon"], "output.checkpoint_seconds: expected a number >= 0"),
    (["--set", "loading.min_size=2"], "loading.min_size: expected a number > 0 and <= 1 (or absent), got 2"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_bad_flags_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    afile = tmp_path / "afile"
    afile.write_text("")
    argv = [a.replace("{file}", str(afile)) for a in argv]
    assert main(["run", *(argv if "--out" in argv else ["--out", str(tmp_path / "o"), *argv])]) == 2
    assert message in _one_clean_line(capsys)


def test_help_returns_instead_of_exiting(capsys):
    assert main(["run", "--help"]) == 0
    assert "--resume DIR" in capsys.readouterr().out


def test_version_prints_the_package_version(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"trisplit {version('trisplit')}\n"


def test_version_falls_back_to_the_package_attribute(monkeypatch):
    import importlib.metadata

    import trisplit
    from trisplit.cli import main as cli_main

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", missing)
    monkeypatch.setattr(trisplit, "__version__", "9.9.9", raising=False)
    assert cli_main.version() == "9.9.9"


def test_bare_trisplit_prints_the_usage_and_every_subcommand(capsys):
    from trisplit.cli.main import SUBCOMMANDS

    assert main([]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("usage: trisplit")
    for module in SUBCOMMANDS:
        assert f"\n    {module.__name__.rsplit('.', 1)[-1]} " in err.replace("\n              ", " ")


def _subparsers():
    import argparse

    from trisplit.cli.main import build_parser

    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


@pytest.mark.parametrize("name", ["run", "compare", "sweep", "export", "validate", "figures", "reproduce"])
def test_help_of_every_subcommand_shows_the_defaults(name, capsys):
    parser = _subparsers()[name]
    assert main([name, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for action in parser._actions:
        if action.help and action.default not in (None, False, [], "==SUPPRESS=="):
            shown = f"{action.default}"
            assert f"default: {shown})" in text or f"default {shown})" in text, (name, action.dest)
    if name in ("compare", "export", "figures", "validate", "sweep"):
        for action in parser._actions:  # every option of these says what its default is
            if action.nargs == 0 or not action.option_strings and action.nargs is None:
                continue  # -h, on/off flags and required positionals have no default
            assert action.help, (name, action.dest)
            if action.default in (None, []):  # not printed by the formatter: said in words
                assert "default" in action.help, (name, action.dest)
    assert "(default: None)" not in text and "(default: False)" not in text


def test_compare_set_has_a_help_text(capsys):
    assert main(["compare", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--set SECTION.KEY=VALUE override a key of the base scene" in text


def test_sweep_plot_error_names_the_argument_and_the_cli_the_flag(tmp_path, capsys):
    from trisplit.errors import TrisplitError
    from trisplit.plots.sweep import plot_sweep

    with pytest.raises(TrisplitError) as info:
        plot_sweep(tmp_path)
    assert str(info.value).startswith(f"directory={str(tmp_path)!r}: expected a sweep directory")
    assert "--" not in str(info.value)
    assert main(["sweep", "--plot", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith(f"trisplit: error: --plot {str(tmp_path)!r}: expected")


def test_as_flags_reads_the_argument_keeps_the_error_type_and_passes_other_errors():
    from trisplit.cli._common import as_flags
    from trisplit.errors import RunDirError, SceneError

    with pytest.raises(RunDirError, match="^--at 'Z': no such") as info:
        with as_flags(at="--at"):
            raise RunDirError("no such snapshot", argument="at", value="Z")
    assert (info.value.argument, info.value.value, info.value.detail) == ("at", "Z", "no such snapshot")
    with pytest.raises(SceneError, match="^material.m: expected"):
        with as_flags(at="--at", m="--m"):
            raise SceneError("expected a number > 0, got 0", argument="material.m")
    with pytest.raises(SceneError, match="^--width: expected"):
        with as_flags(width="--width"):
            raise SceneError("expected an integer", argument="width")
    # the field decides, not the text: a message that only looks like one passes unchanged
    with pytest.raises(RunDirError, match="^at='Z': no such"):
        with as_flags(at="--at"):
            raise RunDirError("at='Z': no such snapshot")


def test_the_progress_bar_counts_grains_when_max_grains_stops_the_run(capsys):
    from trisplit.cli._common import Progress

    row = type("Row", (), {"sigma": 1.0, "increment": 1, "grains": 300})()
    bar = Progress(500, True, max_grains=1000)
    bar.on_increment(None, row)
    assert (bar.bar.n, bar.bar.total, bar.bar.unit) == (300, 1000, "grain")
    row.grains = 1200  # the last round may pass the cap (per-grain sampler)
    bar.on_increment(None, row)
    assert bar.bar.n == 1000
    bar.on_end(None, "max_grains")
    by_inc = Progress(500, True)
    by_inc.on_increment(None, row)
    assert (by_inc.bar.n, by_inc.bar.total, by_inc.bar.unit) == (1, 500, "inc")
    by_inc.on_end(None, "sigma_max")
    err = capsys.readouterr().err
    assert "crushing" in err and "writing" not in err
    big = Progress(500, True)
    big.on_end(type("State", (), {"n_leaves": 2_500_000})(), "sigma_max")
    assert "writing the run's files: grains.npz of 2.5 M grains" in capsys.readouterr().err
