"""The side-by-side comparison: fits, matched runs, figure, table, CLI."""

import json

import numpy as np
import pytest

from trisplit.analysis.measures import sizes
from trisplit.analysis.theory import fractal_dimension_from_p as palmer_sanderson_dimension
from trisplit.cli.main import main
from trisplit.engine.rules import RULES
from trisplit.errors import TrisplitError
from trisplit.studies.compare import (
    FIGURE,
    TABLE,
    compare_rules,
    gilvarry_fit,
    gilvarry_fraction,
    table,
    tail_dimension,
    write_comparison,
)


def eq2_counts(x: float, n: int = 34, grains: float = 1.0) -> np.ndarray:
    """Grains per level whose grading is exactly eq. (2) at the level sizes."""
    finer = gilvarry_fraction(sizes(n), x)
    finer /= finer[0]
    mass = finer - np.append(finer[1:], 0.0)
    return grains * mass * np.exp2(np.arange(n))


@pytest.mark.parametrize("x", [0.02, 0.1, 0.4, 1.5])
def test_gilvarry_fit_recovers_eq_2(x):
    fit, rms = gilvarry_fit(eq2_counts(x))
    # the grading is renormalised to 100 % at d0, which eq. (2) is not for x ~ d0
    assert rms < 0.05
    if x < 0.2:
        assert fit == pytest.approx(x, rel=1e-3) and rms < 1e-4


def test_gilvarry_fit_of_nothing_is_nan():
    assert all(np.isnan(gilvarry_fit(np.zeros(5))))


def test_tail_dimension_of_an_exact_power_law():
    n = np.round(50 * 2 ** (0.55 * np.arange(16)))  # N(L >= d_k), D = 1.1
    counts = np.append(np.diff(n, prepend=0), 10 * n[-1])
    assert tail_dimension(counts) == pytest.approx(1.1, abs=0.01)


@pytest.fixture(scope="module")
def runs():
    return compare_rules(grains=1500, seeds=(1, 2))


def test_every_rule_reaches_the_matched_count(runs):
    assert [r.rule for r in runs] == list(RULES)
    for r in runs:
        assert (r.grains >= 1500).all() and (r.grains < 1500 * 2.5).all(), r.rule
        assert r.D.shape == (2,) and r.gilvarry.shape == (2, 2)


def test_palmer_sanderson_tail_D_in_the_comparison_is_eq_29():
    """At the README's grain count the tail fit has outgrown the finite-order bias."""
    (ps,) = compare_rules(grains=20000, seeds=(1, 2, 3, 4), rules=["palmer-sanderson"])
    D = ps.D_tail
    assert abs(D.mean() - palmer_sanderson_dimension(ps.params["p"])) < 4 * D.std(ddof=1) / 2 + 0.02


def test_comparison_numbers_follow_each_rule(runs):
    by = {r.rule: r for r in runs}
    # Epstein's grains are all about one size: most mass within a few levels, no power law
    assert np.isnan(by["epstein"].D).all() or (by["epstein"].full_size_left == 0).all()
    # the paper's rule protects full-size grains
    assert (by["paper"].full_size_left > 0).all()


def test_write_comparison(runs, tmp_path):
    paths = write_comparison(runs, tmp_path)
    assert paths["figure"] == tmp_path / FIGURE and paths["table"] == tmp_path / TABLE
    assert 10_000 < paths["figure"].stat().st_size < 300_000
    lines = [ln for ln in paths["table"].read_text().splitlines() if ln.startswith("|")]
    assert len(lines) == 2 + len(RULES)
    assert all(f"| {name} |" in "\n".join(lines) for name in RULES)
    data = json.loads(paths["json"].read_text())
    assert [d["rule"] for d in data] == list(RULES)
    assert [p.name for p in (tmp_path / "figures").iterdir()] == ["compare_rules.png"]  # no temporary
    assert sorted(p.name for p in tmp_path.iterdir()) == ["compare_rules.json", "compare_rules.md", "figures"]


def test_table_says_what_its_columns_and_blanks_mean(runs):
    text = table(runs)
    head = text.splitlines()[0]
    assert "levels 0-)" not in head and "levels 0 to one coarser than the most populous" in head
    assert "the 8 levels just coarser than the most populous" in head
    assert "| none |" not in text  # a missing fit is "no fit", explained under the table
    no_fit = [r.rule for r in runs if not np.isfinite(r.D).any()]
    assert ("no fit: the eq. (25) fit gives no 0 < D <= 2" in text) == bool(no_fit)
    for rule in no_fit:
        assert next(ln for ln in text.splitlines() if ln.startswith(f"| {rule} |")).count("no fit") >= 1


@pytest.mark.parametrize("kwargs, start", [
    ({"grains": 50}, "grains: expected an integer >= 100, got 50"),
    ({"grains": 2.5e3}, "grains: expected an integer >= 100"),
    ({"seeds": ()}, "seeds: expected one or more integer seeds, got ()"),
    ({"rules": ["paper", "nope"]}, "rules: expected names from"),
    ({"rules": []}, "rules: expected names from"),
    ({"params": {"nope": {"p": 0.3}}}, "params: expected rule names from"),
])
def test_library_errors_name_the_argument_not_a_flag(kwargs, start):
    with pytest.raises(TrisplitError) as info:
        compare_rules(**kwargs)
    assert str(info.value).startswith(start) and "--" not in str(info.value)


def test_cli_compare(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--grains", "400", "--seeds", "1", "--rules", "paper,epstein",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| epstein |" in printed and (out / FIGURE).exists()
    assert main(["compare", "--rules", "paper,nope", "--out", str(out)]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["compare", "--grains", "300", "--seeds", "1", "--rules", "epstein", "--quiet",
                 "--p", "epstein=0.3", "--out", str(out)]) == 0
    assert json.loads((out / "compare_rules.json").read_text())[0]["params"] == {"p": 0.3}
    assert main(["compare", "--p", "epstein=2", "--out", str(out)]) == 2
    assert "breakage.p" in capsys.readouterr().err
    for argv, err in ((["--grains", "50"], "--grains: expected an integer >= 100, got 50"),
                      (["--seeds", "0"], "--seeds: expected an integer >= 1, got 0"),
                      (["--p", "nope=0.3"], "--p: expected rule names from"),
                      (["--p", "epstein=x"], "--p epstein=x: expected RULE=NUMBER, got 'x'")):
        assert main(["compare", *argv, "--out", str(out)]) == 2
        assert capsys.readouterr().err.startswith(f"trisplit: error: {err}")
