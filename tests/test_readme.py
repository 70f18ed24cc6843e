"""The README keeps its word: every command and code block in it runs, and what it claims holds.

Every shell command the README shows (fenced blocks and inline code) is a key
of :data:`CASES`, which says how the test runs it, in a temporary directory:
as written, or with a small stress (``loading.sigma_max``), grain count or
seed count substituted where the command as written takes long (the
substitution is in the case). Commands that install software or are this
test suite are not run; the case says why, and checks what it can (the
extras exist). A command added to the README without a case fails
:func:`test_every_readme_command_has_a_case`.

Checked claims: the printed line of ``trisplit run`` (all but the wall time),
the files of "What a run writes", the export formats, where ``trisplit
reproduce`` writes, and that every ``mean +- sd`` and the U series of the
headline table are the numbers of ``assets/reproduction.md``, rounded.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from trisplit.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
SMALL = ["--set", "loading.sigma_max=1.0"]  # ~470 grains instead of 47,432
SHELL = re.compile(r"(trisplit|python3?|pip|paraview|conda|apt-get)\b|scripts/|--")


def fenced(lang: str | None = None) -> list[str]:
    """The README's fenced code blocks (of language ``lang``)."""
    return [body for tag, body in re.findall(r"```(\w*)\n(.*?)```", README, re.S)
            if lang is None or tag == lang]


def readme_commands() -> set[str]:
    """Every shell command of the README: lines of ``bash`` blocks, inline code that is one."""
    found = set()
    for block in fenced("bash"):
        found |= {line.split("  #")[0].strip() for line in block.splitlines() if line.strip()}
    prose = re.sub(r"```.*?```", "", README, flags=re.S)
    found |= {m for m in re.findall(r"`([^`\n]+)`", prose) if SHELL.match(m)}
    return found


def trisplit(*argv: str, code: int = 0) -> None:
    assert main(list(argv)) == code, argv


def script(*argv: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, check=True,
                          cwd=kw.get("cwd"), timeout=600)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A directory holding the README's default run (``trisplit-out``), made as written.

    In-process (``trisplit run`` as a subprocess: tests/test_cli.py).
    """
    d = tmp_path_factory.mktemp("readme")
    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed):
        mp.chdir(d)
        trisplit("run")
    (d / "printed.txt").write_text(printed.getvalue())
    return d


@pytest.fixture
def here(work, monkeypatch):
    monkeypatch.chdir(work)
    return work


# --- how each README command is run --------------------------------------------------------

def _first_command(d):  # python3 -m venv ... && pip install . && trisplit run: the run, as written
    assert (d / "trisplit-out" / "summary.json").is_file()


def _extras(*names):
    def check(d):
        extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
        assert set(names) <= set(extras)
    return check


def _skip(reason, check=None):
    return ("skip", reason, check)


def _run_templates(d):  # trisplit run [SCENE] [--out DIR] [--seed N] [--set ...]: every part once
    trisplit("run", "paper_fig5", "--out", "t", "--seed", "2", *SMALL, "--quiet")
    assert json.loads((d / "t" / "summary.json").read_text())["seed"] == 2
    (d / "t" / "summary.json").unlink()  # [--resume DIR [--max-memory-gb GB]]
    trisplit("run", "--resume", "t", "--max-memory-gb", "1", "--quiet")
    assert json.loads((d / "t" / "summary.json").read_text())["seed"] == 2


def _paper_fig6(d):
    trisplit("run", "paper_fig6", "--out", "f6", *SMALL, "--quiet")
    assert json.loads((d / "f6" / "summary.json").read_text())["scene"]["material"]["a"] == 4.0


def _resume(d):  # a killed run is simulated by removing what only a finished run has
    trisplit("run", "--out", "r", *SMALL, "--quiet")
    (d / "r" / "summary.json").unlink()
    trisplit("run", "--resume", "r", "--quiet")
    assert (d / "r" / "summary.json").is_file()


def _run_help(d):
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        trisplit("run", "--help")
    out = printed.getvalue()
    assert "docs/scene.md" in out and "material.m" in out


def _quenched(d):
    trisplit("run", "--out", "q", *SMALL, "--set", "loading.scheme=quenched", "--quiet")
    assert json.loads((d / "q" / "summary.json").read_text())["scene"]["loading"]["scheme"] == "quenched"


def _figures(d):
    trisplit("figures", "trisplit-out", "--quiet")
    names = sorted(p.name for p in (d / "trisplit-out" / "figures").iterdir())
    assert names == ["array.png", "array.svg", "fig1.png", "fig1.svg", "panels.png", "panels.svg"]


def _reproduce(d):  # --quick --seeds 2 instead of 15 cases x 10 seeds (once for both forms)
    if not (d / "trisplit-reproduction").exists():
        trisplit("reproduce", "--quick", "--seeds", "2", "--quiet")
    assert (d / "trisplit-reproduction" / "reproduction.md").is_file()
    assert (d / "trisplit-reproduction" / "figures" / "fig5.png").is_file()


def _reproduce_script(d):  # --quick --seeds 2 --out; as written it writes into assets/
    script(str(ROOT / "scripts" / "reproduce_paper.py"), "--quick", "--seeds", "2", "--quiet",
           "--out", str(d / "rp"))
    assert (d / "rp" / "reproduction.md").is_file()
    assert 'ROOT / "assets"' in (ROOT / "scripts" / "reproduce_paper.py").read_text()


def _export_formats(d):  # every format of the row, on the small run t (pictures: --width 400)
    from trisplit.io.export import formats
    from trisplit.io.export.animation import ffmpeg_available

    row = next(c for c in readme_commands() if c.startswith("trisplit export RUN_DIR"))
    listed = row.split("--format ")[1].replace("\\", "").split("|")
    assert sorted(listed) == sorted(formats())  # the row lists every format, no more
    if not (d / "t").exists():
        _run_templates(d)
    for fmt in listed:
        if fmt == "mp4" and not ffmpeg_available():
            trisplit("export", "t", "--format", fmt, code=2)
            continue
        width = ["--width", "400"] if "width" in formats()[fmt].options else []  # else refused
        trisplit("export", "t", "--format", fmt, *width, "--quiet")
    names = {p.name for p in (d / "t" / "export").iterdir()}
    assert {"crushing.pvd", "crushing.glb", "crushing.png", "crushing-image.svg",
            "crushing.gif"} <= names


def _view(d):  # the server starts, prints its address on 127.0.0.1 and answers there
    import os
    import urllib.request

    if not (d / "t").exists():
        _run_templates(d)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "trisplit", "view", "t", "--no-browser"], cwd=d,
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        url = re.search(r"(http://127\.0\.0\.1:\d+/)", proc.stdout.readline()).group(1)
        with urllib.request.urlopen(url + "api/meta", timeout=60) as r:
            assert json.loads(r.read())["labels"][-1] == "last"
    finally:
        proc.terminate()
        proc.wait(30)


def _gif(d):
    from PIL import Image

    trisplit("export", "trisplit-out", "--format", "gif", "--quiet")
    with Image.open(d / "trisplit-out" / "export" / "crushing.gif") as im:
        assert im.n_frames == 7  # snapshots A-F and the final state


def _mp4(d):
    from trisplit.io.export.animation import ffmpeg_available

    if not ffmpeg_available():
        trisplit("export", "trisplit-out", "--format", "mp4", code=2)
        return
    trisplit("export", "trisplit-out", "--format", "mp4", "--width", "400", "--quiet")
    assert (d / "trisplit-out" / "export" / "crushing.mp4").stat().st_size > 1000


def _conforming(d):  # the small run t as polygons carrying every hanging node
    if not (d / "t").exists():
        _run_templates(d)
    trisplit("export", "t", "--format", "vtu", "--conforming", "--at", "last", "--out",
             str(d / "conf.vtu"), "--quiet")
    assert (d / "conf.vtu").stat().st_size > 0


def _fit(d):  # the shipped example, a alone with m and sigma0 fixed, 2 seeds, no refinement
    data = ROOT / "assets" / "fit" / "gradings.csv"
    trisplit("fit", str(data), "--fit", "a", "--fix", "m=5,sigma0=20", "--workers", "0",
             "--seeds", "2", "--refinements", "0", "--out", "fit", "--quiet", "--no-figures")
    assert json.loads((d / "fit" / "fit.json").read_text())["best_candidate"]["a"] > 0


def _per_class(d):  # the default scene to sigma_max 1.2 with the class sampler
    trisplit("run", "--out", "pc", "--quiet", "--set", "loading.sampler=per-class",
             "--set", "loading.sigma_max=1.2")
    assert json.loads((d / "pc" / "summary.json").read_text())["grains"] > 50


def _three_d(d):  # 2 x 2 x 2 cubes to sigma_max 1.2
    trisplit("run", "--out", "t3", "--quiet", "--set", "specimen.dim=3", "--set", "specimen.nz=2",
             "--set", "specimen.nx=2", "--set", "specimen.ny=2", "--set", "loading.sigma_max=1.2")
    assert json.loads((d / "t3" / "summary.json").read_text())["grains"] >= 48


def _validate(d):  # on the small run t and one of its .vtu files
    if not (d / "t").exists():
        _run_templates(d)
    trisplit("export", "t", "--format", "vtu", "--quiet")
    trisplit("validate", "t")
    trisplit("validate", str(d / "t" / "export" / "crushing_last.vtu"))


def _sweep(d):  # 2 values x 2 seeds at sigma_max 0.8, one local worker, no --scheduler
    (d / "s.toml").write_text('scene = "paper_fig5"\nseeds = 2\n[set]\n"loading.sigma_max" = 0.8\n'
                              '[axes]\n"material.a" = [4, 5]\n')
    trisplit("sweep", "s.toml", "--out", "sw", "--workers", "1", "--quiet")
    assert (d / "sw" / "results.csv").is_file()


def _compare(d):  # --grains 300 --seeds 2 instead of 20,000 grains x 3 seeds
    trisplit("compare", "--grains", "300", "--seeds", "2", "--out", "cmp", "--quiet")
    assert "| paper |" in (d / "cmp" / "compare_rules.md").read_text()


def _bench(d):  # --sizes 1e4, the start-up and run rows, instead of every row at 1e6 and 1e7
    out = script(str(ROOT / "scripts" / "bench.py"), "--sizes", "1e4", "--rows", "startup,run",
                 "--markdown", "--workdir", str(d / "bench"))
    rows = [line for line in out.stdout.splitlines() if line.startswith("| trisplit run stats")]
    assert len(rows) == 2 and all(float(r.split("|")[3]) > 0 for r in rows), out.stdout


def _speed_accuracy(d):  # --replot from a copy of the saved table instead of the ~10 min study
    (d / "sa").mkdir()
    shutil.copy(ROOT / "assets" / "speed_accuracy.md", d / "sa")
    script(str(ROOT / "scripts" / "speed_accuracy.py"), "--replot", "--out", str(d / "sa"))
    assert (d / "sa" / "figures" / "speed_accuracy.png").read_bytes()[:4] == b"\x89PNG"


def _paraview_line(d):  # everything but paraview itself; its input is read by VTK below
    trisplit("export", "trisplit-out", "--format", "vtu", "--quiet")
    assert (d / "trisplit-out" / "export" / "crushing.pvd").is_file()


def _vtk_line(d):
    pytest.importorskip("vtk")
    line = next(c for c in readme_commands() if c.startswith('python -c "import vtk'))
    if not (d / "trisplit-out" / "export" / "crushing_last.vtu").exists():
        _paraview_line(d)
    code = line.split('"', 1)[1].rsplit('"', 1)[0]
    with contextlib.redirect_stdout(io.StringIO()) as printed:  # python -c, in-process
        exec(code, {})  # noqa: S102
    out = printed.getvalue()
    assert int(out) == json.loads((d / "trisplit-out" / "summary.json").read_text())["grains"]


CASES = {
    "python3 -m venv .venv && . .venv/bin/activate && pip install . && trisplit run": _first_command,
    "trisplit run": _first_command,
    "pip install '.[test]' && python -m pytest -q": _skip("installs the test extra and runs this "
                                                          "suite", _extras("test")),
    "pip install '.[test]'": _skip("installs the test extra", _extras("test")),
    "pip install": _skip("prose: 'refuse pip install'"),
    "pip install '.[docs]' && python -m sphinx -b html docs docs/_build": _skip(
        "installs the docs extra; tests/test_docs.py checks the pages", _extras("docs")),
    "apt-get install paraview": _skip("a system package"),
    "conda install -c conda-forge paraview": _skip("a conda package"),
    "trisplit run && trisplit export trisplit-out --format vtu && paraview "
    "trisplit-out/export/crushing.pvd": _paraview_line,
    'python -c "import vtk; r = vtk.vtkXMLUnstructuredGridReader(); '
    "r.SetFileName('trisplit-out/export/crushing_last.vtu'); r.Update(); "
    'print(r.GetOutput().GetNumberOfCells())"': _vtk_line,
    "trisplit run [SCENE] [--out DIR] [--seed N] [--set k=v ...] [--resume DIR [--max-memory-gb GB]]":
        _run_templates,
    "trisplit run [SCENE] [--out DIR] [--seed N] [--set section.key=value ...]": _run_templates,
    "trisplit run paper_fig6": _paper_fig6,
    "trisplit run --resume DIR": _resume,
    "trisplit run --help": _run_help,
    "--set loading.scheme=quenched": _quenched,
    "trisplit figures RUN_DIR": _figures,
    "trisplit reproduce": _reproduce,
    "trisplit reproduce [--seeds N]": _reproduce,
    "python scripts/reproduce_paper.py": _reproduce_script,
    "trisplit export RUN_DIR --format vtu\\|glb\\|ply\\|stl\\|svg\\|dxf\\|png\\|image-svg\\|gif\\|mp4"
    "\\|msh\\|tiles": _export_formats,
    "trisplit view RUN_DIR [--port N] [--no-browser]": _view,
    "--conforming": _conforming,
    "trisplit fit DATA.csv [--compression E.csv]": _fit,
    "--set loading.sampler=per-class": _per_class,
    "--set specimen.dim=3": _three_d,
    "trisplit export trisplit-out --format gif": _gif,
    "--format mp4": _mp4,
    "trisplit validate RUN_DIR\\|FILE.vtu": _validate,
    "trisplit sweep SWEEP.toml [--scheduler ADDR]": _sweep,
    "trisplit compare": _compare,
    "python scripts/bench.py --sizes 1e6 1e7 --markdown": _bench,
    "scripts/speed_accuracy.py": _speed_accuracy,
}


def test_every_readme_command_has_a_case():
    found = readme_commands()
    assert found - set(CASES) == set(), "README commands without a case in CASES"
    assert set(CASES) - found == set(), "cases of commands no longer in the README"
    assert SLOW <= set(CASES)


# the commands taking several seconds each (reproduce, the scripts, figures, gif, sweep)
SLOW = {"trisplit reproduce", "trisplit reproduce [--seeds N]", "python scripts/reproduce_paper.py",
        "python scripts/bench.py --sizes 1e6 1e7 --markdown", "trisplit figures RUN_DIR",
        "trisplit export trisplit-out --format gif", "trisplit sweep SWEEP.toml [--scheduler ADDR]",
        "scripts/speed_accuracy.py"}


@pytest.mark.parametrize("command", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c
                                     for c in CASES])
def test_readme_command(command, here):
    case = CASES[command]
    if isinstance(case, tuple):
        _, reason, check = case
        if check:
            check(here)
        pytest.skip(f"not run: {reason}")
    case(here)


# --- what the README says ------------------------------------------------------------------

def test_printed_line_is_the_readme_line_but_for_the_time(work):
    want = fenced("")[0].strip()
    got = (work / "printed.txt").read_text().strip()
    time_ = re.compile(r"; [0-9.]+ s loading \+ [0-9.]+ s writing -> ")
    assert time_.search(got) and time_.sub("; T -> ", got) == time_.sub("; T -> ", want)


@pytest.mark.slow  # the same block runs by default in tests/test_api.py
def test_python_block_runs_and_writes_what_it_says(here):
    (block,) = fenced("python")
    exec(compile(block, "README.md", "exec"), {})  # noqa: S102
    assert (here / "out" / "summary.json").is_file() and (here / "out" / "crushing.pvd").is_file()


def test_load_scene_example_in_the_scenes_section():
    import trisplit as ts

    call = re.search(r"`(load_scene\(.*?\))`", README)[1]
    scene = eval(call, {"load_scene": ts.load_scene})  # noqa: S307
    assert scene.material.m == 8 and scene.material.a == 4.0 and scene.seed == 2


def test_what_a_run_writes(work):
    out = work / "trisplit-out"
    section = README.split("## What a run writes")[1].split("\n## ")[0]
    rows = re.findall(r"^\| ([^|]+) \| ([^|]+) \|$", section, re.M)[2:]
    for names, _what in rows:
        for name in re.findall(r"`([^`]+)`", names):
            if name == "figures/":  # only with [output] figures = true (checked in _figures)
                continue
            if name == "snapshots/<label>.npz":
                assert sorted(p.stem for p in (out / "snapshots").iterdir()) == list("ABCDEF")
                continue
            assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    keys = re.findall(r"`(\w+)`", dict(rows)["`summary.json`"])
    assert set(keys) - {"A"} <= set(summary), set(keys) - set(summary)
    header = (out / "series.csv").read_text().splitlines()[0].split(",")
    listed = re.search(r"`(increment, [^`]+)`", dict(rows)["`series.csv`"])[1].split(", ")
    assert header[: len(listed)] == listed


def test_reproduce_writes_where_the_readme_says():
    section = README.split("## The paper, reproduced")[1]
    assert "`trisplit reproduce`" in section and "`./trisplit-reproduction/`" in section
    from trisplit.cli.main import build_parser  # noqa: F401  (the default is the CLI's)

    args = build_parser().parse_args(["reproduce"])
    assert args.out == "trisplit-reproduction"


def _pairs(text: str) -> list[tuple[str, str]]:
    return re.findall(r"(-?\d+\.\d+) \+- (\d+\.\d+)", text)


def test_headline_numbers_are_the_reproduction_rounded():
    table = README.split("Headline rows")[1].split("\n\n")[1]
    report = (ROOT / "assets" / "reproduction.md").read_text()
    measured = [(float(m), float(s)) for m, s in _pairs(report)]
    for m, s in _pairs(table):
        digits = len(m.split(".")[1])
        assert any(round(a, digits) == float(m) and round(b, len(s.split(".")[1])) == float(s)
                   for a, b in measured), f"{m} +- {s} is not in assets/reproduction.md"
    series = re.search(r"U grows ([\d, ]+) % per sqrt 2", table)[1]
    growth = re.search(r"Fig. 5\(f\)\), m5, a5 .*?growth per snapshot ([^;]+);", report)[1]
    assert [int(v) for v in series.split(", ")] == [int(v) for v in re.findall(r"\d+", growth)]
    u = np.array([float(v) for v in re.findall(r"[A-H] (\d+\.\d)", report.split("Fig. 5(f)")[1]
                                               .split("growth")[0])])
    assert f"{u[-1]:.1f} at sigma/sigma0 = 8" in table
