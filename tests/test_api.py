"""The public API of ``import trisplit``: the calls the README and docs show."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

import trisplit as ts
from trisplit.engine import rules

ROOT = Path(__file__).resolve().parents[1]


def test_all_names_exist_and_version():
    for name in ts.__all__:
        assert hasattr(ts, name), name
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", ts.__version__)


def test_readme_python_block_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    run, again = namespace["run"], namespace["again"]
    assert again.summary == run.summary or all(
        a == b or (a != a and b != b) for a, b in zip(again.summary.values(), run.summary.values()))
    for key in ("sigma", "grains", "voids_ratio"):
        np.testing.assert_array_equal(again.series[key], run.series[key])
    np.testing.assert_array_equal(again.levels["counts"], run.levels["counts"])
    assert (tmp_path / "out" / "crushing.pvd").is_file()
    assert all(r.ok for r in namespace["reports"].values())


def test_docs_user_rule_block_runs():
    text = (ROOT / "docs" / "rules.md").read_text()
    block = re.search(r"## Your own rule.*?```python\n(.*?)```", text, re.S).group(1)
    try:
        namespace: dict = {}
        exec(compile(block, "docs/rules.md", "exec"), namespace)  # noqa: S102
        run = namespace["run"]
        assert run.scene.breakage.rule == "exp-c"
        assert run.summary["grains"] > 50 and 1.0 < run.summary["fractal_dimension"] < 2.0
        # the user rule is different from the paper's at the same seed
        paper = ts.simulate(ts.load_scene(set={"loading.sigma_max": 2.0}))
        assert paper.summary["grains"] != run.summary["grains"]
    finally:
        rules.RULES.pop("exp-c", None)
        rules.RULE_SOURCES.pop("exp-c", None)


def test_write_then_open_keeps_the_path(tmp_path):
    run = ts.simulate(ts.load_scene(set={"loading.sigma_max": 1.1}))
    assert run.path is None
    assert run.write(tmp_path / "r") == tmp_path / "r" == run.path
    assert ts.open_run(tmp_path / "r").path == tmp_path / "r"


def test_version_flag_and_python_m():
    out = subprocess.run([sys.executable, "-m", "trisplit", "--version"], capture_output=True,
                         text=True, check=False)
    assert out.returncode == 0 and out.stdout.strip() == f"trisplit {ts.__version__}"
