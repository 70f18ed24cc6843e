"""Numerically stable at the extremes: Pf, deep chains, comminution limit, tiny specimens."""

import json
import math

import mpmath
import numpy as np
import pytest

from trisplit.cli.main import main
from trisplit.engine.breakage import PaperRule, failure_probability
from trisplit.engine.grains import Grains
from trisplit.engine.lattice import float_exact_level, half_step, to_float
from trisplit.engine.loading import TABLE_COORD, Loading, crush
from trisplit.engine.memory import Budget
from trisplit.engine.specimen import Specimen
from trisplit.errors import DepthLimitError, SceneError
from trisplit.io.validate.geometry import check_state, check_state_exact
from trisplit.model.run import simulate
from trisplit.model.scene import Scene, min_size_level

mpmath.mp.dps = 60


def _ref_pf(k, c, sigma, m, a):
    """``x``, ``Pf`` in 60 digits and the size of the terms summed for ``ln x``."""
    x = mpmath.power(2, -int(k)) * mpmath.power(mpmath.mpf(sigma), m) / mpmath.power(int(c) - 2, a)
    terms = k * math.log(2) + m * abs(math.log(sigma)) + a * math.log(c - 2)
    return x, -mpmath.expm1(-x), terms


def _assert_matches(p, refs):
    """Equal to the reference within the error of log-space evaluation.

    ``ln x`` is a sum of terms of size ``k ln 2``, ``m |ln sigma|`` and
    ``a ln(C - 2)``; their rounding (an ulp of each) becomes a relative error
    of ``x``, and of ``Pf <= x``, of about ``terms`` ulps: 1.5e-13 at ``x ~
    1e-300``, 1e-15 near ``x ~ 1`` with small terms. Below the normal range
    the result is a subnormal or 0, off by at most that plus the smallest one.
    """
    assert np.all((p >= 0) & (p <= 1)) and np.all(np.isfinite(p))
    for pk, (_x, ref, terms) in zip(p.ravel(), refs):
        rel = 8 * 2.0**-53 * (1 + terms)
        if ref >= mpmath.mpf(2) ** -1022:
            assert pk == pytest.approx(float(ref), rel=rel, abs=0)
        else:
            assert abs(pk - float(ref)) <= float(ref) * rel + 2.0**-1074


# -- failure probability, eq. (13) ----------------------------------------

@pytest.mark.parametrize("m", [0.5, 1.0, 3.7, 50.0, 1000.0])
@pytest.mark.parametrize("a", [0.0, 0.5, 5.0, 100.0])
@pytest.mark.parametrize("sigma", [1e-300, 1e-30, 1e-3, 0.9999, 1.0, 1.0001, 3.0, 1e3, 1e6])
def test_pf_table_used_by_the_loop_matches_mpmath(m, a, sigma):
    rule = PaperRule(m, a)
    levels = [0, 1, 7, 53, 106, 119]
    coords = [3, 4, 5, 17, TABLE_COORD - 1]
    with np.errstate(invalid="raise", divide="raise"):  # no NaN or division warning escapes
        table = rule.table(sigma, 120, TABLE_COORD)
        exact = rule.probability(np.array(levels)[:, None], np.array(coords)[None, :], sigma)
    picked = table[np.ix_(levels, coords)]
    np.testing.assert_array_equal(picked, exact)
    _assert_matches(picked, [_ref_pf(k, c, sigma, m, a) for k in levels for c in coords])


def test_pf_where_the_naive_formula_gives_zero():
    # x ~ 1e-20 .. 1e-300: Pf = x to full precision, 1 - exp(-x) = 0
    for k, sigma, m in [(0, 1e-4, 5.0), (60, 0.5, 5.0), (119, 1.0, 1000.0), (10, 1e-150, 2.0)]:
        x, ref, _ = _ref_pf(k, 3, sigma, m, 0.0)
        naive = 1.0 - math.exp(-float(x))
        p = float(failure_probability(k, 3, sigma, m, 0.0))
        assert naive == 0.0 and p > 0.0
        assert p == pytest.approx(float(ref), rel=1e-13) and p == pytest.approx(float(x), rel=1e-13)


def test_pf_where_x_is_huge_is_one_and_never_nan():
    for k, c, sigma, m, a in [(0, 3, 1e6, 1000.0, 0.0), (0, 3, 1e6, 50.0, 100.0),
                              (119, 63, 1e6, 1000.0, 100.0), (0, 3, 2.0, 1000.0, 0.0)]:
        x, ref, _ = _ref_pf(k, c, sigma, m, a)
        assert x > 1e30
        with np.errstate(invalid="raise", divide="raise"):
            p = failure_probability(k, c, sigma, m, a)
        assert p == 1.0 == float(ref)
    # the middle of the curve, where Pf and 1 - Pf are both ordinary numbers
    x, ref, _ = _ref_pf(3, 4, 2.0, 5.0, 1.0)
    assert failure_probability(3, 4, 2.0, 5.0, 1.0) == pytest.approx(float(ref), rel=1e-14)


# m * dlnsigma / ln 2 is how many levels deeper splitting reaches per increment:
# keep it near one, so max_grains stops the run within a factor ~2 of its value
@pytest.mark.parametrize("m, a, sigma_max, dlnsigma", [
    (0.5, 0.0, 1e6, 0.05), (0.5, 100.0, 1e6, 0.05), (1000.0, 0.0, 1.05, 0.0005),
    (1000.0, 100.0, 1.05, 0.0005), (5.0, 100.0, 1e6, 0.05)])
def test_runs_at_extreme_parameters_stay_exact(m, a, sigma_max, dlnsigma):
    state = Grains(Specimen(1, 1), budget=Budget(0.05))
    rule = PaperRule(m, a)
    reason = crush(state, rule, Loading(sigma_max=sigma_max, dlnsigma=dlnsigma, max_grains=3000),
                   np.random.default_rng(3), rule.start_stress())
    assert reason in ("sigma_max", "max_grains") and state.n_leaves > 2
    report = check_state_exact(state)
    assert report.ok, report.failures


# -- deep chains and the lattice depth limit --------------------------------

class ChainRule:
    """Splits only the grain that contains a target point: one chain, as deep as it goes.

    The target has coordinates ``(n + 1/4, m + 1/2)`` lattice units, never on a
    grain side (sides lie on x, y, y - x or y + x = integer); ``n, m`` carry
    ~60 significant bits so deep vertices need more than float64 holds.
    """

    def __init__(self, specimen):
        L = 1 << specimen.S
        self.p4 = (4 * int(L * 0.3183098861837907) + 1, 4 * int(L * 0.7071067811865476) + 2)
        self.cur = None

    def start_stress(self, survival=0.98):
        return 1.0

    def select(self, state, sigma, rng):
        leaves = state.leaf_ids()
        if self.cur is None or state.child[self.cur] >= 0:
            cands = leaves if self.cur is None else (state.child[self.cur], state.child[self.cur] + 1)
            self.cur = next(int(g) for g in cands if self._inside(state, int(g)))
        return np.flatnonzero(leaves == self.cur)

    def _inside(self, state, g):
        r, p, q = ([4 * int(c) for c in v] for v in state.vertices([g])[0])
        px, py = self.p4

        def cross(a, b):
            return (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])

        s = (cross(r, p), cross(p, q), cross(q, r))
        return all(v > 0 for v in s) or all(v < 0 for v in s)


class _Watch:
    def __init__(self):
        self.exact, self.floats = {}, {}

    def on_increment(self, state, row):
        k = int(state.levels().max())
        if k % 8 == 0 or k >= 98:
            self.exact[k] = check_state_exact(state)
            self.floats[k] = check_state(state).ok

    def on_end(self, state, reason):
        pass


@pytest.mark.parametrize("nx, deepest, float_exact", [(1, 119, 106), (5, 113, 100)])
def test_deep_chain_stays_exact_and_stops_clearly_at_the_lattice_limit(nx, deepest, float_exact):
    spec = Specimen(nx, nx)
    assert spec.max_level == deepest and float_exact_level(nx, nx) == float_exact
    state, watch = Grains(spec), _Watch()
    with pytest.raises(DepthLimitError) as err:
        # stop_fraction 0.5: one chain split per increment
        crush(state, ChainRule(spec), Loading(sigma_max=1e300, stop_fraction=0.5),
              np.random.default_rng(0), 1.0, (watch,))
    msg = str(err.value)
    assert f"a grain at level {deepest} was selected to split" in msg
    assert f"set [loading] max_level (a comminution limit) to at most {deepest}" in msg
    # nothing wrong was computed: exact geometry and contacts at every depth, the stop included
    assert int(state.levels().max()) == deepest
    assert state.n_leaves == spec.n_grains + deepest
    for k, report in watch.exact.items():
        assert report.ok, (k, report.failures)
    final = check_state_exact(state)
    assert final.ok, final.failures
    # float64 vertices: exact down to float_exact_level, rounded below it (here from level 107)
    assert all(ok for k, ok in watch.floats.items() if k <= float_exact)
    assert not watch.floats[deepest]
    deep = state.leaf_ids()[state.levels() == deepest]
    exact = state.vertices(deep)
    back = np.ldexp(to_float(exact, spec.S), spec.S)  # to lattice units again, in float
    assert np.any(back.astype(np.int64) != exact)
    assert "right-isosceles of their level" in check_state(state).failures


def test_200_levels_cannot_be_held_and_say_so():
    with pytest.raises(DepthLimitError, match="level 200 exceeds the exact lattice limit 119"):
        half_step(np.array([200]), Specimen(1, 1).S)
    expected = "loading.max_level: expected an integer >= 1 and <= 127 \\(or absent\\), got 200"
    with pytest.raises(SceneError, match=expected):
        Scene.from_dict({"loading": {"max_level": 200}})
    with pytest.raises(SceneError, match=r"loading.max_level: expected an integer <= 113 \(the exact "
                                         r"lattice depth of a 5 x 5 specimen\), got 120"):
        Scene.from_dict({"loading": {"max_level": 120}})


@pytest.mark.parametrize("sampler", ["per-grain", "per-class"])
def test_depth_stop_in_the_cli_keeps_partial_files(tmp_path, capsys, monkeypatch, sampler):
    # a shallow stand-in for the lattice depth, so an ordinary run reaches it
    monkeypatch.setattr(Specimen, "max_level", property(lambda self: 9))
    out = tmp_path / "o"
    assert main(["run", "--out", str(out), "--quiet", "--set", "loading.sigma_max=3",
                 "--set", f"loading.sampler={sampler}",
                 "--set", "output.checkpoint_every=10", "--set", "output.checkpoint_seconds=0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "a grain at level 9 was selected to split" in err
    assert not (out / "summary.json").exists()
    stopped = json.loads((out / "stopped.json").read_text())
    assert stopped["error"] == "DepthLimitError" and stopped["deepest_level"] == 9
    rows = (out / "series.csv").read_text().splitlines()
    assert len(rows) - 1 == stopped["increments_done"] > 10
    assert (out / "scene.toml").exists() and (out / "grains.npz").exists()
    assert (out / "checkpoint" / "manifest.json").is_file()


# -- comminution limit -------------------------------------------------------

@pytest.mark.parametrize("sampler", ["per-grain", "per-class"])
@pytest.mark.parametrize("keys, limit", [({"max_level": 6}, 6), ({"min_size": 0.1}, 6),
                                         ({"min_size": 0.125}, 6), ({"min_size": 0.3, "max_level": 9}, 3)])
def test_comminution_limit_conserves_mass_and_piles_up(keys, limit, sampler):
    scene = Scene.from_dict({"seed": 2, "loading": {"sigma_max": 12.0, "sampler": sampler, **keys},
                             "output": {"snapshot_every": 60}})
    assert scene.loading.comminution_level == limit
    result = simulate(scene)
    state = result.state
    levels = state.levels()
    # mass: sum of 2**-k over live grains is 2 nx ny squares' worth (twice the area, exact)
    assert sum(1 << (limit - int(k)) for k in levels) == 2 * 25 * (1 << limit)
    assert levels.max() == limit and state.level_splits[limit:].sum() == 0
    counts = state.level_counts
    assert counts.argmax() == limit and counts[limit] > 0.5 * state.n_leaves
    # the pile at the limit only grows with stress
    at_limit = [sn.level_counts[limit] for sn in result.recorder.snapshots]
    assert at_limit == sorted(at_limit) and at_limit[-1] > at_limit[0]
    assert check_state_exact(state).ok


def test_min_size_maps_to_the_smallest_size_not_below_it():
    for k in range(0, 40):
        d = 2.0 ** (-k / 2)
        assert min_size_level(d) == k
        assert min_size_level(d * 0.999) == k
        assert min_size_level(d * 1.001) == k - 1 if k else True
    with pytest.raises(SceneError, match="loading.min_size: expected a number > 0 and <= 1"):
        Scene.from_dict({"loading": {"min_size": 0}})


# -- the smallest and the thinnest specimens ---------------------------------

@pytest.mark.parametrize("spec", [Specimen(1, 1), Specimen(1, 200), Specimen(200, 1, "alternating"),
                                  Specimen(3, 3, "alike", "periodic"),
                                  Specimen(3, 3, "alternating", "periodic")],
                         ids=["1x1", "1x200", "200x1", "periodic-3x3", "periodic-3x3-alt"])
def test_small_and_thin_specimens_stay_exact(spec):
    state = Grains(spec)
    rule = PaperRule(5.0, 4.0)
    crush(state, rule, Loading(sigma_max=1.4, max_grains=3000), np.random.default_rng(1),
          rule.start_stress())
    assert state.n_leaves > spec.n_grains
    report = check_state_exact(state)
    assert report.ok, report.failures
    assert check_state(state).ok


def test_zero_and_one_grain():
    # no specimen has fewer than two grains (a square is two triangles)
    for bad in ({"nx": 0}, {"ny": 0}, {"nx": -3}):
        with pytest.raises(SceneError, match="expected an integer >= 1"):
            Scene.from_dict({"specimen": bad})
    with pytest.raises(SceneError, match="periodic needs nx >= 3 and ny >= 3, got 2 x 3"):
        Scene.from_dict({"specimen": {"nx": 2, "ny": 3, "boundary": "periodic"}})
    # a run that stops at the first grain split, and one that never starts
    one = simulate(Scene.from_dict({"specimen": {"nx": 1, "ny": 1},
                                    "loading": {"sigma_max": 50.0, "max_grains": 1}}))
    assert one.reason == "max_grains" and len(one.recorder.increment) == 1
    none = simulate(Scene.from_dict({"specimen": {"nx": 1, "ny": 1}, "loading": {"sigma_max": 0.1}}))
    s = none.summary
    assert (s["increments"], s["grains"], s["splits"]) == (0, 2, 0)


def test_a_run_that_never_loads_writes_a_complete_directory(tmp_path):
    assert main(["run", "--out", str(tmp_path), "--quiet", "--set", "loading.sigma_max=0.1"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["increments"] == 0 and summary["grains"] == 50
    assert (tmp_path / "series.csv").read_text().count("\n") == 1
