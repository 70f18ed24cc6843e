import numpy as np
import pytest

from trisplit.engine.breakage import PaperRule, start_stress
from trisplit.engine.grains import Grains
from trisplit.engine.loading import Loading, crush, stress_at
from trisplit.engine.records import Recorder
from trisplit.engine.specimen import Specimen


class ScriptedRng:
    """Stands in for numpy's Generator: hands out scripted uniforms per round."""

    def __init__(self, *rounds):
        self.rounds = list(rounds)
        self.asked = []

    def random(self, n):
        self.asked.append(n)
        make = self.rounds.pop(0) if self.rounds else (lambda n: np.ones(n))
        u = make(n)
        assert u.shape == (n,)
        return u


def pick(*idx):
    def make(n):
        u = np.ones(n)
        u[list(idx)] = 0.0
        return u
    return make


def run(spec, rng, **loading):
    state, rec = Grains(spec), Recorder()
    crush(state, PaperRule(5.0, 5.0), Loading(**{"max_increments": 1, **loading}), rng,
          start_stress(5.0), (rec,))
    return state, rec


def test_two_percent_rule_counts_against_the_round_start():
    # 1 of 50 is 2 %: not below the threshold, so a second round runs;
    # 1 of 51 is below it, so the increment ends after round 2.
    rng = ScriptedRng(pick(7), pick(3))
    state, rec = run(Specimen(5, 5), rng)
    assert rng.asked == [50, 51]
    assert rec.rounds == [2] and rec.splits == [2] and state.n_leaves == 52


def test_round_selection_uses_the_state_at_the_start_of_the_round():
    # u = 0.019 < Pf = 0.02 for every C = 3 grain at eq. (21); grains 0 and 1
    # share the diagonal, so splitting 0 first raises C of 1 and lowers its Pf
    # below 0.019, yet 1 was selected on the round's starting state and splits.
    def make(n):
        u = np.ones(n)
        u[:2] = 0.019
        return u
    rng = ScriptedRng(make, lambda n: np.ones(n))
    state, rec = run(Specimen(1, 1), rng)
    assert state.n_leaves == 4 and rec.rounds == [2]
    # four quarters, each touching two quarters and one wall
    assert state.coordination().tolist() == [3, 3, 3, 3]
    # had grain 1 been judged after grain 0 split (C = 4), u = 0.019 would not select it
    assert PaperRule(5.0, 5.0).probability(0, 4, start_stress(5.0)) < 0.019


def test_selection_is_u_at_most_pf():
    pf = 0.02  # eq. (21) by construction
    rng = ScriptedRng(lambda n: np.full(n, pf * (1 + 1e-9)))
    state, _ = run(Specimen(1, 1), rng)
    assert state.n_leaves == 2
    rng = ScriptedRng(lambda n: np.full(n, pf * (1 - 1e-9)))
    state, _ = run(Specimen(1, 1), rng)
    assert state.n_leaves == 4


def test_stop_fraction_zero_runs_until_a_round_splits_nothing():
    rng = ScriptedRng(pick(0), pick(0), pick(1), lambda n: np.ones(n))
    state, rec = run(Specimen(5, 5), rng, stop_fraction=0.0)
    assert rec.rounds == [4] and rec.splits == [3]


def test_stress_steps_follow_eq23():
    rec = Recorder()
    crush(Grains(Specimen(5, 5)), PaperRule(), Loading(sigma_max=1.0), np.random.default_rng(0),
          start_stress(5.0), (rec,))
    sigma = np.array(rec.sigma)
    assert sigma[0] == pytest.approx(0.458228, abs=5e-7)
    np.testing.assert_allclose(sigma[1:] / sigma[:-1], 1.01, rtol=1e-12)
    assert sigma[-1] <= 1.0 < sigma[-1] * 1.01
    assert stress_at(36, sigma[0], 0.01) == pytest.approx(sigma[0] * 1.01**35)


def test_quenched_strengths_are_drawn_once_and_cascades_run_to_the_end():
    # one draw per grain at birth: 50 initial, then 2 per split; rounds end on a round with no split
    rng = ScriptedRng(lambda n: np.full(n, 0.5), lambda n: np.full(n, 0.5))
    state, rec = Grains(Specimen(5, 5)), Recorder()
    crush(state, PaperRule(5.0, 5.0), Loading(max_increments=1, scheme="quenched"), rng,
          start_stress(5.0), (rec,))
    assert rng.asked == [50]  # t = -ln 0.5 = 0.69 > x = 0.0202: nothing breaks
    assert rec.rounds == [1] and state.n_leaves == 50

    def weak(idx):
        def make(n):
            u = np.full(n, 0.999)  # t = 0.001 < x: breaks
            u[idx:] = 0.5
            return u
        return make

    rng = ScriptedRng(weak(3), lambda n: np.full(n, 0.999), lambda n: np.full(n, 0.5))
    state, rec = Grains(Specimen(5, 5)), Recorder()
    crush(state, PaperRule(5.0, 5.0), Loading(max_increments=1, scheme="quenched"), rng,
          start_stress(5.0), (rec,))
    # 3 weak grains split; their 6 children are weak too and split (cascade); the 12 after are strong
    assert rng.asked == [50, 6, 12] and rec.splits == [9] and rec.rounds == [3]


def test_max_grains_stops_the_run():
    state = Grains(Specimen(5, 5))
    reason = crush(state, PaperRule(), Loading(sigma_max=100, max_grains=3000),
                   np.random.default_rng(1), start_stress(5.0))
    assert reason == "max_grains" and state.n_leaves >= 3000


@pytest.mark.parametrize("scheme", ["paper", "quenched"])
def test_crush_takes_the_scenes_loading_keys_as_they_are(scheme):
    from trisplit.engine.loading import make_scheme, run_increment
    from trisplit.model.scene import Scene

    keys = Scene.from_dict({"loading": {"sigma_max": 1.2, "scheme": scheme}}).loading
    a, b = Grains(Specimen(5, 5)), Grains(Specimen(5, 5))
    assert crush(a, PaperRule(), keys, np.random.default_rng(4), start_stress(5.0)) == "sigma_max"
    crush(b, PaperRule(), Loading(sigma_max=1.2, scheme=scheme), np.random.default_rng(4),
          start_stress(5.0))
    assert a.n_leaves == b.n_leaves > 50 and np.array_equal(a.level_counts, b.level_counts)
    # crush is a loop over run_increment: the same increments, one at a time
    c, rng = Grains(Specimen(5, 5)), np.random.default_rng(4)
    scheme_ = make_scheme(c, PaperRule(), keys, rng)
    rows, inc, reason = [], 1, None
    while reason is None:
        row, reason = run_increment(c, scheme_, keys, inc, start_stress(5.0))
        rows.append(row)
        inc += 1
    assert rows[-1] is None and reason == "sigma_max"
    assert [r.increment for r in rows[:-1]] == list(range(1, len(rows)))
    assert np.array_equal(c.level_counts, a.level_counts)
