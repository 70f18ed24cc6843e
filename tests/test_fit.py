"""``trisplit fit``: data checks, objective, a tiny fit, resuming, the CLI's error lines."""

import json

import numpy as np
import pytest

from trisplit.analysis.grading import percent_finer_by_mass
from trisplit.cli.main import main
from trisplit.studies.fit import check_request, run_fit
from trisplit.studies.fit_data import FitDataError, parse_compression, parse_grading, read_data
from trisplit.studies.fit_model import grading_at, misfit, objective, run_candidate
from trisplit.studies.fit_region import surrogate_min
from trisplit.studies.fit_search import CandidateTable, coarse_grid, refine

HEAD = "sigma_MPa,d_mm,percent_finer\n"
GOOD = HEAD + "10,1,100\n10,0.5,40\n20,0.5,60\n20,1,100\n10,0.25,5\n20,0.25,20\n"
SIEVES = (1.0, 0.71, 0.5, 0.35, 0.25, 0.18, 0.125)
TINY = {"seeds": 2, "size": 3, "max_grains": 5000, "refinements": 0, "n_boot": 50}


def test_good_data_sorted_by_stress_then_size():
    data = parse_grading(GOOD, "g.csv")
    assert data.stresses.tolist() == [10.0, 20.0]
    assert data.d.tolist() == [0.25, 0.5, 1.0, 0.25, 0.5, 1.0]
    assert data.finer.tolist() == [5.0, 40.0, 100.0, 20.0, 60.0, 100.0]
    assert data.d_max == 1.0


@pytest.mark.parametrize("text, words", [
    (HEAD + "10,-1,50\n", ["line 2", "d_mm", "positive", "-1"]),
    (HEAD + "10,0,50\n", ["line 2", "d_mm", "positive"]),
    (HEAD + "-5,1,50\n", ["sigma_MPa", "positive"]),
    (HEAD + "10,1,101\n", ["line 2", "percent_finer", "0-100", "101"]),
    (HEAD + "10,1,-0.5\n", ["percent_finer", "0-100"]),
    (HEAD + "10,1,50\n10,0.5,60\n", ["decrease", "line 3", "d_mm=0.5"]),
    ("sigma_MPa,d_mm,percent_finer,colour\n10,1,50,red\n", ["unknown column 'colour'"]),
    ("sigma_MPa,d_m,percent_finer\n10,1,50\n", ["unknown column 'd_m'", "did you mean 'd_mm'"]),
    ("sigma_MPa,percent_finer\n10,50\n", ["expected the columns", "d_mm"]),
    (HEAD + "10,1,abc\n", ["line 2", "expected a number", "'abc'"]),
    (HEAD + "10,1,nan\n", ["finite"]),
    (HEAD + "10,1,50\n10,1,60\n", ["once", "line 2"]),
    (HEAD + "10,1\n", ["expected 3 values, got 2"]),
    ("", ["empty"]),
    (HEAD, ["at least one data line"]),
])
def test_bad_grading_data_named(text, words):
    with pytest.raises(FitDataError) as info:
        parse_grading(text, "g.csv")
    msg = str(info.value)
    assert msg.startswith("g.csv") and "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_bad_compression_data_named():
    with pytest.raises(FitDataError, match="e: expected a voids ratio >= 0"):
        parse_compression("sigma_MPa,e\n10,-0.1\n")
    with pytest.raises(FitDataError, match="unknown column 'void'"):
        parse_compression("sigma_MPa,void\n10,0.6\n")
    c = parse_compression("# a comment\ne,sigma_MPa\n0.6,20\n0.7,10\n")
    assert c.sigma.tolist() == [10.0, 20.0] and c.e.tolist() == [0.7, 0.6]


def test_one_stress_refuses_m_but_fits_a():
    one = parse_grading(HEAD + "10,1,100\n10,0.5,40\n", "one.csv")
    with pytest.raises(FitDataError, match="fit m: expected gradings at two or more stresses"):
        check_request(one, ("m", "a", "sigma0"), {})
    names, fixed = check_request(one, ("a", "sigma0"), {"m": 6})
    assert names == ("a", "sigma0") and fixed == {"m": 6.0, "d0": 1.0}
    with pytest.raises(FitDataError, match="fix='a': expected a parameter that is not fitted"):
        check_request(one, ("a",), {"a": 3})
    with pytest.raises(FitDataError, match="fit='D'"):
        check_request(one, ("D",), {})
    with pytest.raises(FitDataError, match="fix='d0': expected a positive number, got -1"):
        check_request(one, ("a",), {"d0": -1.0})
    with pytest.raises(FitDataError, match="fix='e0': expected a non-negative number"):
        check_request(one, ("a",), {"e0": -0.1})
    with pytest.raises(FitDataError, match="fix='colour'"):
        check_request(one, ("a",), {"colour": 3})


def test_grading_at_matches_the_level_points_and_is_monotone():
    counts = np.array([3, 5, 9, 30, 12])
    levels = 2.0 ** (-0.5 * np.arange(5))
    assert np.allclose(grading_at(counts, levels), percent_finer_by_mass(counts))
    d = np.exp2(np.linspace(-4, 1, 200))
    f = grading_at(counts, d)
    assert (np.diff(f) >= -1e-12).all() and f[-1] == 100.0 and f[0] == 0.0


def test_objective_is_the_mean_square_per_point():
    target = np.array([10.0, 50.0, 90.0])
    pred = np.array([[12.0, 50.0, 87.0], [14.0, 50.0, 89.0]])  # mean 13, 50, 88
    assert objective(pred.mean(0), target) == pytest.approx((9 + 0 + 4) / 3)
    assert misfit(pred, target) == pytest.approx(np.sqrt(13 / 3))
    w = np.array([0.0, 1.0, 1.0])
    assert objective(pred.mean(0), target, w) == pytest.approx(2.0)
    assert misfit(np.tile(target, (3, 1)), target) == 0.0


def test_grid_refine_and_surrogate():
    axes, step = coarse_grid(("m", "a", "sigma0"), np.array([14.0, 28.0]))
    assert axes[0].tolist() == [3, 5, 7, 9, 11] and axes[1].tolist() == [2, 3, 4, 5, 6, 7]
    assert 2 ** axes[2][0] == pytest.approx(14 / 3) and 2 ** axes[2][-1] >= 56
    assert len(refine(np.array([5.0, 4.0, 4.0]), step / 2, ("m", "a", "sigma0"))) == 26
    X = np.stack(np.meshgrid([0.0, 1, 2], [0.0, 1, 2], indexing="ij"), -1).reshape(-1, 2)
    J = (X[:, 0] - 1.3) ** 2 + 2 * (X[:, 1] - 0.8) ** 2
    assert surrogate_min(X, J, np.ones(2), np.full(2, 0.5), n=41) == pytest.approx([1.3, 0.8], abs=0.03)


def _exact_data(tmp_path, a=4.0):
    """Data equal to a candidate's own seed mean: the fit must land on it, misfit 0."""
    params = {"m": 5.0, "sigma0": 20.0, "d0": 1.0, "a": a}
    setup = {"size": TINY["size"], "max_grains": TINY["max_grains"], "seeds": [1, 2],
             "sigma_top": 28.0, "stresses": [14.0, 28.0], "sieves": [list(SIEVES)] * 2}
    y = run_candidate(params, setup)["pred"].mean(0)
    lines = [HEAD.strip()] + [f"{s},{d},{float(v)!r}" for s, row in zip((14.0, 28.0), y.reshape(2, -1))
                              for d, v in zip(SIEVES, row)]
    path = tmp_path / "exact.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_tiny_fit_finds_the_exact_candidate_and_resumes(tmp_path):
    path = _exact_data(tmp_path)
    data = read_data(path)
    out = tmp_path / "fit"
    fix = {"m": 5.0, "sigma0": 20.0}
    first = run_fit(data, out, fit=("a",), fix=fix, workers=0, **TINY)
    rep = first.report
    assert rep["best_candidate"]["a"] == 4.0 and rep["best_candidate"]["misfit"] < 1e-3
    assert first.ran == 6 and first.skipped == 0          # a = 2..7
    lo, hi = rep["region"]["intervals"]["a"]
    assert lo <= 4.0 <= hi
    assert json.loads((out / "fit.json").read_text())["budget"]["runs"] == 12
    table = (out / "candidates.csv").read_bytes()
    again = run_fit(data, out, fit=("a",), fix=fix, workers=0, **TINY)
    assert again.ran == 0 and again.skipped == 6
    assert (out / "candidates.csv").read_bytes() == table
    # a half-finished table: only the missing candidates run
    t = CandidateTable(out / "candidates.csv")
    gone = sorted(t.rows)[:2]
    for cid in gone:
        del t.rows[cid]
    t.dirty = True
    t.flush()
    third = run_fit(data, out, fit=("a",), fix=fix, workers=0, **TINY)
    assert third.ran == 2 and third.skipped == 4
    def no_times(text):
        return [ln.rsplit(",", 2)[0] + ln.rsplit(",", 1)[1] for ln in text.decode().splitlines()]

    assert no_times((out / "candidates.csv").read_bytes()) == no_times(table)  # same seeds, numbers
    with pytest.raises(FitDataError, match="setup.json: expected the setup of this fit"):
        run_fit(data, out, fit=("a",), fix={"m": 6.0, "sigma0": 20.0}, workers=0, **TINY)


def test_ts_fit_is_run_fit_of_the_file(tmp_path):
    import trisplit as ts

    path = _exact_data(tmp_path)
    fix = {"m": 5.0, "sigma0": 20.0}
    got = ts.fit(path, tmp_path / "api", fit=("a",), fix=fix, workers=0, **TINY)
    assert got.report["best_candidate"]["a"] == 4.0 and got.ran == 6
    again = ts.fit(read_data(path), tmp_path / "api", fit=("a",), fix=fix, workers=0, **TINY)
    assert again.ran == 0 and again.skipped == 6


def test_cli_fit_writes_the_files(tmp_path, capsys):
    path = _exact_data(tmp_path, a=3.0)
    out = tmp_path / "cli"
    code = main(["fit", str(path), "--fit", "a", "--fix", "m=5,sigma0=20", "--workers", "0",
                 "--seeds", "2", "--size", "3", "--max-grains", "5000", "--refinements", "0",
                 "--out", str(out), "--truth", "a=3"])
    assert code == 0
    text = capsys.readouterr().out
    assert text.startswith("     a = ") and "95 % region" in text
    for name in ("fit.json", "setup.json", "candidates.csv", "bootstrap.csv", "best_curves.csv",
                 "fit_gradings.png", "fit_misfit.png"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "fit.json").read_text())["best_candidate"]["a"] == 3.0


@pytest.mark.parametrize("content, extra, words", [
    (HEAD + "10,-1,50\n", [], "d_mm: expected a positive number, got -1"),
    (HEAD + "10,1,120\n", [], "percent_finer: expected 0-100, got 120"),
    (HEAD + "10,1,50\n10,0.5,60\n", [], "expected not to decrease with d_mm"),
    ("sigma_MPa,d_mm,percent_finer,x\n", [], "unknown column 'x'"),
    (HEAD + "10,1,100\n10,0.5,40\n", [], "fit m: expected gradings at two or more stresses"),
    (GOOD, ["--fit", "m,b"], "--fit 'b': expected some of m, a, sigma0"),
    (GOOD, ["--fix", "d0"], "--fix 'd0': expected KEY=NUMBER"),
    (GOOD, ["--fix", "rho=2"], "--fix 'rho': expected one of"),
    (GOOD, ["--seeds", "0"], "--seeds: expected an integer >= 1, got 0"),
    (GOOD, ["--compression", "/nonexistent/e.csv"], "compression '/nonexistent/e.csv': expected "
                                                   "a readable CSV file"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, content, extra, words):
    path = tmp_path / "d.csv"
    path.write_text(content)
    out = tmp_path / "never"
    assert main(["fit", str(path), "--workers", "0", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("trisplit: error: ") and words in err, err
    assert not out.exists()
