import numpy as np
import pytest

from helpers import SPECIMENS, crushed
from trisplit.analysis import measures as analysis
from trisplit.model.scene import MaterialKeys


def test_grading_of_a_uniform_sample_follows_the_stated_rule():
    counts = np.array([50, 0, 0])
    assert analysis.percent_finer_by_mass(counts).tolist() == [100.0, 0.0, 0.0]
    # joined in log2 d to 0 one level below: d60/d10 = 2**((0.9 - 0.4)/2)
    assert analysis.uniformity(counts) == pytest.approx(2 ** 0.25)


def test_percentages_by_number_and_mass():
    counts = np.array([1, 2, 4])
    np.testing.assert_allclose(analysis.percent_larger(counts), [100 / 7, 300 / 7, 100])
    mass = np.array([1, 1, 1]) * 1.0  # 1*1, 2*1/2, 4*1/4
    np.testing.assert_allclose(analysis.percent_finer_by_mass(counts), [100, 200 / 3, 100 / 3])
    assert mass.sum() == 3


@pytest.mark.parametrize("D", [1.1, 1.36, 1.8])
def test_fractal_fit_recovers_a_constructed_dimension(D):
    n = 7.0 * 2 ** (D / 2 * np.arange(14))
    counts = np.diff(n, prepend=0)
    counts = np.append(counts, counts[-1] / 10)
    fit = analysis.fractal_dimension(counts)
    assert fit.D == pytest.approx(D, rel=1e-9) and fit.A == pytest.approx(7.0, rel=1e-9)
    assert fit.levels == (0, 12)  # up to the level before the most populous


def test_voids_ratio_by_eq20():
    mat = MaterialKeys()
    # one split of a full-size grain of the 5 x 5 specimen at sigma = 1
    e = analysis.voids_ratio([np.sqrt(2)], [1.0], 25, mat)
    d0, s0 = 0.5e-3, 50e6
    expected = 0.7 - 50 * np.sqrt(2) * d0 / ((1 - mat.mu) * s0 * 25 * d0**2)
    assert e[0] == pytest.approx(expected, rel=1e-12)
    assert mat.mu == pytest.approx(2 / 9 * 2.2)


def test_new_surface_and_area_are_conserved_over_a_run():
    state = crushed(SPECIMENS["paper"], 3, sigma_max=1.8)
    levels = state.levels()
    assert np.sum(np.exp2(-levels.astype(float))) == 50  # area (x2) of 25 unit squares
    assert state.level_splits.sum() == state.n_leaves - 50
    assert analysis.new_surface(state.level_splits) == pytest.approx(
        np.sum(state.level_splits * np.sqrt(2) * 2 ** (-np.arange(state.level_splits.size) / 2)))


def test_fit_skips_levels_with_no_grain_that_coarse():
    n = 3.0 * 2 ** (1.5 / 2 * np.arange(10))
    counts = np.concatenate([[0, 0], np.diff(n, prepend=0), [1]])  # levels 0-1 empty
    assert np.isnan(analysis.fractal_dimension(counts).D)  # the default: no power law from 0
    fit = analysis.fractal_dimension(counts, skip_empty=True)
    assert fit.levels[0] == 2 and np.isfinite(fit.D)
    assert fit.D == pytest.approx(1.5)


def test_compression_index_and_exponent_by_hand():
    sig = 0.458 * 1.01 ** np.arange(220)
    e = 0.7 - 0.05 * np.log(sig)
    assert analysis.compression_index(sig, e) == pytest.approx(0.05)
    assert analysis.compression_exponent(sig, e) == pytest.approx(0.0, abs=1e-9)
    # -de/dln(sigma) = 0.05 sigma**0.4  ->  e = 0.7 - 0.05 (sigma**0.4 - 1) / 0.4
    e2 = 0.7 - 0.05 * (sig**0.4 - 1) / 0.4
    assert analysis.compression_exponent(sig, e2) == pytest.approx(0.4, abs=2e-3)
    # only sigma >= 1 is fitted
    e3 = np.where(sig < 1, 0.0, e)
    assert analysis.compression_index(sig, e3) == pytest.approx(0.05)


def test_spacing_follows_a_translating_distribution():
    # a fixed shape moved one level finer per factor 2**(1/m) (eq. 33 with m = 4:
    # d ln d / d ln sigma = -(1/2) ln 2 / ((1/4) ln 2) = -2)
    shape = np.array([1, 2, 4, 8, 3])
    rows = [np.concatenate([np.zeros(j), shape, np.zeros(10 - j)]) for j in range(8)]
    sig = 2 ** (np.arange(8) / 4)
    assert analysis.spacing_slope(sig, rows) == pytest.approx(-2.0)


def test_run_writes_distributions_and_fits(tmp_path):
    import csv

    from trisplit.cli.main import main

    assert main(["run", "--out", str(tmp_path), "--quiet", "--set", "loading.sigma_max=1.5"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "distributions.csv")))
    levels = list(csv.DictReader(open(tmp_path / "levels.csv")))
    last = [r for r in rows if r["snapshot"] == levels[-1]["snapshot"]]
    counts = np.array([int(r["count"]) for r in last])
    assert counts.sum() == int(levels[-1]["grains"])
    assert float(last[-1]["percent_larger"]) == pytest.approx(100.0)
    assert float(last[0]["percent_finer_by_mass"]) == pytest.approx(100.0)
    assert float(last[1]["d_mm"]) == pytest.approx(0.5 / np.sqrt(2))
    fits = list(csv.DictReader(open(tmp_path / "fits.csv")))
    assert [f["snapshot"] for f in fits] == [r["snapshot"] for r in levels]
    fit = analysis.fractal_dimension(counts)
    assert float(fits[-1]["D"]) == pytest.approx(fit.D) and float(fits[-1]["A"]) == pytest.approx(fit.A)


# -- one definition per quantity: the single definitions give what the duplicates gave ------


def _old_fractal_from_populated(counts):
    """The sweep table's former ``D_pop`` (studies/sweep.py before issue 11), kept as an oracle."""
    counts = np.asarray(counts, dtype=np.float64)
    if not counts.any():
        return float("nan")
    return analysis.fractal_dimension(counts, first=int(np.flatnonzero(counts)[0])).D


@pytest.mark.parametrize("seed", range(40))
def test_skip_empty_is_the_former_populated_fit(seed):
    rng = np.random.default_rng(seed)
    counts = np.round(10 * 2 ** (rng.uniform(0.5, 0.9) * np.arange(14))).astype(int)
    counts[: rng.integers(0, 5)] = 0  # 0-4 empty coarse levels
    counts[-1] = rng.integers(0, 3)
    new = analysis.fractal_dimension(counts, skip_empty=True).D
    old = _old_fractal_from_populated(counts)
    assert new == old or (np.isnan(new) and np.isnan(old))
    if counts[0] > 0:  # with full-size grains left it is the summary's D
        assert new == analysis.fractal_dimension(counts).D


def test_t95_is_the_former_tables_and_scipy():
    from trisplit.analysis.stats import T95_TABLE, t95

    scipy_t = pytest.importorskip("scipy.stats").t
    # the former seed_stats table (df 1-30) is kept value for value
    assert [t95(df + 1) for df in range(1, 31)] == list(T95_TABLE)
    assert T95_TABLE[:3] == (12.706, 4.303, 3.182) and T95_TABLE[-1] == 2.042
    # the former plots/sweep.py quantile (scipy) to the table's 3 decimals, and beyond df = 30
    # (where seed_stats used 1.96) to 1e-5
    for n in range(2, 32):
        assert t95(n) == pytest.approx(scipy_t.ppf(0.975, n - 1), abs=5e-4)
    for n in (32, 40, 64, 100, 1000):
        assert t95(n) == pytest.approx(scipy_t.ppf(0.975, n - 1), abs=1e-5)
    assert round(t95(64), 3) == 1.998 and np.isnan(t95(1))


def test_group_stats_interval_is_seed_stats():
    from trisplit.plots.sweep import group_stats

    vals = [1.40, 1.43, 1.38, 1.45, 1.41]
    rows = [{"a": "4", "D": repr(v), "error": ""} for v in vals]
    mean, half, n = group_stats(rows, ("a",), "D")[(4.0,)]
    st = analysis.seed_stats(vals)
    assert (mean, half, n) == (st.mean, st.ci95, 5)
    assert half == pytest.approx(2.776 * np.std(vals, ddof=1) / np.sqrt(5), rel=1e-12)


def test_lambda_of_summary_and_sweep_is_one_fit_over_sigma_ge_1():
    from trisplit.model.run import simulate
    from trisplit.model.scene import load_scene

    r = simulate(load_scene().replace(material={"a": 4.0}))
    sig, e = r.series["sigma"], r.series["voids_ratio"]
    fit = analysis.compression_fit(sig, e)
    assert fit.Lambda == r.summary["compression_index"]
    assert fit.ln_sigma_from == np.log(sig[sig >= 1.0][0]) and fit.ln_sigma_to == np.log(sig[-1])
    # the sweep table's former value (last half of the increments) on this scene was 0.0829;
    # the one definition gives the summary's 0.0815 (docs/sweeps.md)
    half = sig.size // 2
    former = -np.polyfit(np.log(sig[half:]), e[half:], 1)[0]
    assert round(former, 4) == 0.0829 and round(fit.Lambda, 4) == 0.0815
