"""The section-1 comminution models: each rule's signature outcome against its theory.

Statistical claims are checked over seeds; tolerances are a multiple of the
standard error of the seed mean (plus, where a finite-size bias is known,
its size), never one lucky seed.
"""

import json

import numpy as np
import pytest

from trisplit.analysis.measures import sizes
from trisplit.analysis.theory import fractal_dimension_from_p as palmer_sanderson_dimension
from trisplit.cli.main import main
from trisplit.engine.rules import (
    RULES,
    EpsteinRule,
    PalmerSandersonRule,
    SammisRule,
    WeibullRule,
    epstein_levels,
    make_rule,
)
from trisplit.errors import SceneError
from trisplit.io.validate.geometry import check_state
from trisplit.model.run import simulate
from trisplit.model.scene import Scene
from trisplit.studies.compare import tail_dimension

SEEDS = (0, 1, 2, 3, 4, 5)
BOUNDED = {"max_grains": 3000}  # stress-free rules need a bound; shapely checks stay quick


def run(rule: str, seed: int, specimen=None, p=None, **loading):
    data = {"seed": seed, "breakage": {"rule": rule, **({"p": p} if p is not None else {})},
            "loading": loading, "output": {"geometry": False, "state": False}}
    if specimen:
        data["specimen"] = specimen
    return simulate(Scene.from_dict(data))


def sem(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(values.std(ddof=1) / np.sqrt(values.size))


# -- plumbing ------------------------------------------------------------

def test_default_scene_runs_the_paper_rule_and_records_it():
    scene = Scene()
    rule = make_rule(scene)
    assert type(rule).__name__ == "PaperRule" and (rule.m, rule.a) == (5.0, 5.0)
    assert scene.to_dict()["breakage"] == {"rule": "paper"}


@pytest.mark.parametrize("name", list(RULES))
def test_every_rule_keeps_the_geometry_and_contacts_exact(name):
    result = run(name, 2, sigma_max=1.3, **BOUNDED)
    state = result.state
    assert state.n_leaves > 50
    report = check_state(state)
    assert report.ok, report.lines()
    summary = result.summary
    assert summary["scene"]["breakage"]["rule"] == name
    assert json.loads(json.dumps(summary, allow_nan=True))["grains"] == state.n_leaves


@pytest.mark.parametrize("name", list(RULES))
def test_every_rule_is_reproducible(name):
    a = run(name, 7, sigma_max=1.2, **BOUNDED)
    b = run(name, 7, sigma_max=1.2, **BOUNDED)
    assert np.array_equal(a.state.level_counts, b.state.level_counts)
    assert np.array_equal(a.state.leaf_ids(), b.state.leaf_ids())


def test_cli_runs_a_rule_and_writes_its_table(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--quiet", "--out", str(out), "--set", "breakage.rule=palmer-sanderson",
                 "--set", "breakage.p=0.8", "--set", "loading.max_grains=2000"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["breakage"] == {"rule": "palmer-sanderson", "p": 0.8}
    assert summary["stop_reason"] == "max_grains"


@pytest.mark.parametrize("data, words", [
    ({"breakage": {"rule": "sammi"}}, ["breakage.rule", "sammis", "'sammi'"]),
    ({"breakage": {"rule": "epstein", "x": 1}}, ["breakage.x", "unknown"]),
    ({"breakage": {"rule": "epstein", "p": 1.5}}, ["breakage.p", "<= 1", "1.5"]),
    ({"breakage": {"rule": "epstein", "p": 0}, "loading": {"max_grains": 10}},
     ["breakage.p", "> 0", "got 0"]),
    ({"breakage": {"rule": "epstein"}}, ["loading.max_grains", "got neither"]),
    ({"breakage": {"rule": "sammis"}, "loading": {"scheme": "quenched"}},
     ["loading.scheme", "'paper'", "'quenched'"]),
])
def test_bad_breakage_tables_name_key_expected_and_given(data, words):
    with pytest.raises(SceneError) as err:
        Scene.from_dict(data)
    for word in words:
        assert word in str(err.value)


def test_p_defaults_per_rule_and_is_recorded():
    assert Scene.from_dict({"breakage": {"rule": "sammis"}}).breakage.p == 0.5
    scene = Scene.from_dict({"breakage": {"rule": "palmer-sanderson"}, "loading": {"max_grains": 9}})
    assert isinstance(make_rule(scene), PalmerSandersonRule) and make_rule(scene).p == 0.75


def test_weibull_ignores_coordination_and_matches_the_paper_at_c3():
    w, k = WeibullRule(5.0), np.arange(6)
    assert np.array_equal(w.probability(k, 3, 1.3), w.probability(k, 17, 1.3))
    from trisplit.engine.breakage import PaperRule

    assert np.allclose(w.probability(k, 3, 1.3), PaperRule(5.0, 5.0).probability(k, 3, 1.3))


def test_generation_rules_split_once_per_stress():
    from trisplit.engine.contacts import apply_splits
    from trisplit.engine.grains import Grains
    from trisplit.engine.specimen import Specimen

    rng = np.random.default_rng(0)
    for rule in (EpsteinRule(0.9), PalmerSandersonRule(0.9)):
        state = Grains(Specimen(5, 5))
        first = rule.select(state, 1.0, rng)
        state.round = 1  # the loop's clock, in the state: a later round at the same stress
        assert first.size > 0 and rule.select(state, 1.0, rng).size == 0
        apply_splits(state, first, 1)
        state.increment, state.round = 2, 0
        assert rule.select(state, 1.01, rng).size > 0


def test_generation_rules_keep_no_memory_of_their_own():
    # a fresh rule object on the same state selects what the used one does
    from trisplit.engine.grains import Grains
    from trisplit.engine.specimen import Specimen

    state = Grains(Specimen(2, 2))
    used = PalmerSandersonRule(0.3)
    state.increment = 2  # increment 1 split nothing: the hierarchy has ended
    assert used.select(state, 1.0, np.random.default_rng(0)).size == 0
    assert PalmerSandersonRule(0.3).select(state, 1.0, np.random.default_rng(0)).size == 0
    state.increment = 1
    a = used.select(state, 1.0, np.random.default_rng(3))
    b = PalmerSandersonRule(0.3).select(state, 1.0, np.random.default_rng(3))
    assert a.size > 0 and np.array_equal(a, b)


# -- signatures against theory -------------------------------------------

def level_dimension(counts) -> float:
    """D from the per-level counts ``n_k ~ d_k**-D`` over the tried orders."""
    counts = np.asarray(counts, dtype=float)
    finest = int(np.argmax(counts))  # the order not yet tried
    return float(-np.polyfit(np.log(sizes(finest)), np.log(counts[:finest]), 1)[0])


@pytest.mark.parametrize("p", [0.6, 0.7, 0.8, 0.9])
def test_palmer_sanderson_D_is_eq_29(p):
    """n p grains split per grain per order (eq. 28): ``n_k = N0 (1-p) (2p)**k``
    below the finest order, so ``D = 2 (1 + ln p / ln 2)`` (eq. 29)."""
    D = [level_dimension(run("palmer-sanderson", s, {"nx": 10, "ny": 10}, p=p,
                             max_grains=40000, sigma_max=1e3).state.level_counts) for s in SEEDS]
    assert abs(np.mean(D) - palmer_sanderson_dimension(p)) < 4 * sem(D) + 0.01


def test_palmer_sanderson_hierarchy_ends_when_an_order_splits_nothing():
    result = run("palmer-sanderson", 0, p=0.05, max_increments=30)
    counts = result.state.level_counts
    deepest = int(np.flatnonzero(counts)[-1])
    assert result.summary["increments"] == 30 and deepest < 5
    assert result.recorder.splits[-1] == 0


@pytest.mark.parametrize("p, g", [(0.3, 16), (0.5, 12), (0.7, 10)])
def test_epstein_levels_are_binomial(p, g):
    """Mass by level after ``g`` generations is Binomial(g, p), numbers are
    Binomial(g, 2p/(1+p)) (:func:`epstein_levels`): log-size by mass is a sum
    of independent steps, hence log-normal in the limit."""
    k = np.arange(g + 1)
    stats = []
    for s in SEEDS:
        state = run("epstein", s, p=p, max_increments=g).state
        c = state.level_counts[: g + 1].astype(float)
        assert c.sum() == state.n_leaves  # no grain deeper than g generations
        w = c * np.exp2(-k)
        w /= w.sum()
        n = c / c.sum()
        mean = (w * k).sum()
        stats.append((mean, (w * k * k).sum() - mean**2, (n * k).sum()))
    stats = np.array(stats)
    mass, number = epstein_levels(g, p), epstein_levels(g, p, "number")
    theory = [(mass * k).sum(), (mass * k * k).sum() - (mass * k).sum() ** 2, (number * k).sum()]
    assert np.isclose(theory[0], g * p) and np.isclose(theory[1], g * p * (1 - p))
    for col in range(3):
        assert abs(stats[:, col].mean() - theory[col]) < 4 * sem(stats[:, col]) + 1e-9


def test_sammis_D_is_stable_across_stress_and_seeds():
    """The tail D of the constrained rule settles: the same within seeds'
    spread at sigma = 2.4 and 2.8, and the same from seed to seed."""
    at = {2.4: [], 2.8: []}
    for s in SEEDS[:4]:
        rec = run("sammis", s, sigma_max=2.8).recorder.arrays()
        for sigma in at:
            i = min(int(np.searchsorted(rec["sigma"], sigma * 0.9999)), rec["sigma"].size - 1)
            at[sigma].append(tail_dimension(rec["level_counts"][i], 6))
    lo, hi = np.array(at[2.4]), np.array(at[2.8])
    assert hi.std(ddof=1) < 0.05 and lo.std(ddof=1) < 0.08
    assert abs(hi.mean() - lo.mean()) < 4 * np.hypot(sem(lo), sem(hi)) + 0.03
    assert 1.0 < hi.mean() < 1.4  # well below 2 (no lock-step refinement), above a chain's 0


def test_sammis_leaves_no_equal_neighbours_in_the_loaded_orders():
    rule = SammisRule()
    scene = Scene.from_dict({"seed": 3, "breakage": {"rule": "sammis"},
                             "loading": {"sigma_max": 1.5, "stop_fraction": 0.0},
                             "output": {"geometry": False}})
    result = simulate(scene)
    assert rule.endangered(result.state, result.recorder.sigma[-1]).size == 0
    assert result.state.level_counts[0] > 0  # large grains survive, shielded by unequal neighbours


def test_weibull_scavenges_large_grains_the_paper_rule_keeps():
    """Section 5: with a << 2 size dominates and large grains go; with a = 5
    their coordination protects some."""
    for s in SEEDS[:4]:
        assert run("weibull", s, sigma_max=1.7).state.level_counts[0] == 0
        assert run("paper", s, sigma_max=1.7).state.level_counts[0] > 0


def test_sammis_kept_flags_equal_a_full_walk_after_every_increment():
    from helpers import EveryIncrement
    from trisplit.engine.contacts import contact_pairs
    from trisplit.engine.grains import Grains
    from trisplit.engine.loading import Loading, crush
    from trisplit.engine.specimen import Specimen

    rule = SammisRule()

    def check(state):
        sigma = 4.0
        kept = rule.endangered(state, sigma)  # flags refreshed from the last call
        pairs = contact_pairs(state)
        g, body = pairs[:, 0], pairs[:, 2]
        other = np.where(body >= 0, state.level[np.maximum(body, 0)], -1)
        same = (body >= 0) & (other == state.level[g]) & (state.level[g] <= rule.finest_loaded(sigma))
        pos = np.full(state.n_nodes, -1, dtype=np.int64)
        pos[state.leaf_ids()] = np.arange(state.n_leaves)
        assert np.array_equal(kept, np.unique(pos[g[same]]))

    watch = EveryIncrement(check)
    state = Grains(Specimen(4, 4))
    crush(state, rule, Loading(sigma_max=1e9, max_grains=4000), np.random.default_rng(2),
          rule.start_stress(), (watch,))
    assert watch.calls > 10 and state.n_leaves >= 4000
