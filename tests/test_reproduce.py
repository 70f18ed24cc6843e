"""Reproduction: per-run measures, the agreement rule, and a quick end-to-end report."""

import json

import numpy as np
import pytest

from trisplit.analysis import measures as analysis
from trisplit.cli.main import main
from trisplit.model.run import simulate
from trisplit.model.scene import load_scene
from trisplit.studies import cases
from trisplit.studies import reproduce as rp
from trisplit.studies.report import agree


def test_agreement_rule_is_two_seed_sd():
    st = analysis.SeedStats(1.40, 0.02, 10, 0.014)
    assert agree(1.36, st) == "yes"          # exactly 2 sd off
    assert agree(1.45, st).startswith("no (-")  # the mean is below the paper
    assert "2.5 sd" in agree(1.45, st)
    assert agree(1.0, analysis.SeedStats(np.nan, np.nan, 0, np.nan)) == "n/a"


def test_seed_stats_by_hand():
    s = analysis.seed_stats([1.0, 2.0, 3.0, np.nan])
    assert (s.mean, s.sd, s.n) == (2.0, 1.0, 3)
    assert s.ci95 == pytest.approx(4.303 / np.sqrt(3))


def test_case_scene_sets_the_keys():
    case = rp.CASES["quartz"]
    sc = case.scene(load_scene(), 7)
    assert (sc.seed, sc.material.m, sc.material.a) == (7, 8.0, 8.0)
    assert sc.material.mu == pytest.approx(0.5)  # K0 = 0.625
    assert sc.loading.max_grains == 600_000 and not sc.output.geometry


@pytest.fixture(scope="module")
def measured():
    sc = rp.Case("t", 5.0, 5.0, sigma_max=2.6).scene(load_scene(), 1)
    return rp.measure(simulate(sc))


def test_measure_gives_the_paper_observables(measured):
    m = measured
    assert m["stop"] == "sigma_max" and m["sigma_end"] == pytest.approx(2.588, abs=1e-3)
    assert 1.2 < m["D"] < 1.6 and m["r2"] > 0.99
    assert m["levels"][0] == 0 and m["levels"][1] >= 9
    assert m["spacing"] == pytest.approx(-2.5, abs=0.3)  # eq. (33), loosely for one seed
    assert 0.02 < m["Lambda"] < 0.2 and m["e_end"] < 0.7
    assert [s["label"] for s in m["snapshots"]] == ["A", "B", "C", "D", "E"]
    assert np.isfinite(m["Lambda_eq44"]) and np.isfinite(m["Lambda_eq41"])


def test_equal_depth_D_uses_fixed_levels():
    n = 7.0 * 2 ** (1.3 / 2 * np.arange(16))
    row = np.append(np.diff(n, prepend=0), 1)
    early = np.zeros_like(row)
    early[0] = 50
    assert cases._equal_depth_D(np.array([early, row]), 12) == pytest.approx(1.3)
    assert np.isnan(cases._equal_depth_D(np.array([early]), 12))


def test_quick_reproduction_writes_report_json_and_figures(tmp_path):
    assert main(["reproduce", "--quick", "--seeds", "2", "--out", str(tmp_path), "--quiet"]) == 0
    md = (tmp_path / "reproduction.md").read_text()
    assert "| claim | paper says | trisplit measures (mean +- sd, n seeds) | agrees? |" in md
    for claim in ("1. D, m = 5, a = 5", "1. D, m = 5, a = 4", "2. D independent of m",
                  "3. curve spacing", "4a. D rises as a falls", "4b. D at the watershed",
                  "5b. e-ln sigma curvature", "5a. straight", "6. U tends to a constant", "7a. Lambda"):
        assert claim in md, claim
    assert "QUICK run" in md
    rep = json.loads((tmp_path / "reproduction.json").read_text())
    assert rep["seeds"] == 2 and len(rep["results"]["m5_a5"]) == 2
    assert rep["results"]["m5_a5"][0]["seed"] == 1
    for name in ("fig1", "fig5", "fig6", "fig7", "d_vs_a", "compression"):
        assert (tmp_path / "figures" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


def test_reproduce_needs_two_seeds(tmp_path, capsys):
    assert main(["reproduce", "--seeds", "1", "--out", str(tmp_path)]) == 2
    assert "--seeds: expected an integer >= 2" in capsys.readouterr().err
