"""The section 1 rules on tetrahedra: exact geometry, reproducible, and their 3D signatures."""

import numpy as np
import pytest

from helpers import slow_but
from trisplit.engine.breakage import PaperRule
from trisplit.engine.rules import SammisRule, epstein_levels, make_rule
from trisplit.engine3d.lattice3 import sizes3
from trisplit.errors import SceneError
from trisplit.io.validate.tetrahedra import check_state3, recompute_contacts
from trisplit.model.run import simulate
from trisplit.model.scene import Scene, min_size_level
from trisplit.model.simulation import Simulation

SELECTING = ("epstein", "palmer-sanderson", "sammis")


def _scene(rule, seed=0, n=(2, 1, 1), p=None, **loading):
    return Scene.from_dict({"seed": seed, "specimen": {"dim": 3, "nx": n[0], "ny": n[1],
                                                        "nz": n[2]},
                            "breakage": {"rule": rule, **({"p": p} if p else {})},
                            "loading": {"max_grains": 600, "sigma_max": 3.0, **loading},
                            "output": {"geometry": False}})


def _sem(v):
    v = np.asarray(v, float)
    return float(v.std(ddof=1) / np.sqrt(v.size))


@pytest.mark.parametrize("rule", slow_but(SELECTING, "epstein", "palmer-sanderson"))
def test_every_3d_rule_keeps_the_geometry_and_contacts_exact(rule):
    sim = Simulation(_scene(rule, seed=2))
    steps = 0
    while sim.step() is not None:
        rep = check_state3(sim.state)
        assert rep.ok, (rule, sim.increment, rep.failures)
        steps += 1
    assert steps >= 3 and sim.state.n_leaves > 100


@pytest.mark.parametrize("rule", SELECTING)
def test_every_3d_rule_is_reproducible(rule, tmp_path):
    a = simulate(_scene(rule, seed=7)).write(tmp_path / "a")
    b = simulate(_scene(rule, seed=7)).write(tmp_path / "b")
    c = simulate(_scene(rule, seed=8)).write(tmp_path / "c")
    for name in ("summary.json", "series.csv", "levels.csv", "grains.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    assert (a / "grains.npz").read_bytes() != (c / "grains.npz").read_bytes()


def test_the_paper_rule_is_the_2d_function_with_w_3():
    r = make_rule(_scene("paper"))
    assert r == PaperRule(5.0, 5.0, w=3) and np.isnan(r.table(1.0, 3, 8)[:, :4]).all()
    assert r.probability(2, 5, 1.3) == pytest.approx(-np.expm1(-2.0**-2 * 1.3**5 / 2.0**5))
    assert make_rule(_scene("weibull")).a == 0.0 and make_rule(_scene("weibull")).w == 3


def test_3d_scene_checks_of_the_selecting_rules():
    with pytest.raises(SceneError, match="loading.scheme: rule 'sammis' chooses"):
        _scene("sammis", scheme="quenched")
    with pytest.raises(SceneError, match="grows without bound"):
        Scene.from_dict({"specimen": {"dim": 3}, "breakage": {"rule": "epstein"}})
    # min_size as in 2D: the deepest level still at least that size
    assert min_size_level(0.5, 3) == 3 and min_size_level(0.4, 3) == 3
    assert make_rule(_scene("paper", min_size=0.4)).max_level == 3


@pytest.mark.parametrize("p", [0.7, 0.9])
def test_palmer_sanderson_3d_D_is_eq_29_with_w_3(p):
    """``n_k = N0 (1-p) (2p)**k`` below the finest order and ``d_k = 2**(-k/3)``:
    ``D = 3 (1 + ln p / ln 2)`` (eq. 29, ``w = 3``, ``n = 2``)."""
    D = []
    for s in range(5):
        counts = simulate(_scene("palmer-sanderson", s, (4, 4, 4), p=p, max_grains=20000,
                                 sigma_max=1e3)).state.level_counts.astype(float)
        finest = int(np.argmax(counts))
        D.append(-np.polyfit(np.log(sizes3(finest)), np.log(counts[:finest]), 1)[0])
    theory = 3 * (1 + np.log(p) / np.log(2))
    assert abs(np.mean(D) - theory) < 4 * _sem(D) + 0.02, (np.mean(D), _sem(D), theory)


def test_epstein_3d_mass_by_level_is_binomial():
    p, g = 0.5, 6
    k = np.arange(g + 1)
    means = []
    for s in range(5):
        st = simulate(_scene("epstein", s, (3, 3, 3), p=p, max_increments=g,
                             max_grains=None)).state
        c = st.level_counts[: g + 1].astype(float)
        assert c.sum() == st.n_leaves
        w = c * np.exp2(-k)  # a level-k tetrahedron holds 2**-k of a level-0 one's volume
        means.append((w * k).sum() / w.sum())
    mass = epstein_levels(g, p)
    assert abs(np.mean(means) - (mass * k).sum()) < 4 * _sem(means) + 1e-9


def test_sammis_3d_equal_neighbours_match_the_recompute():
    sim = Simulation(_scene("sammis", seed=4, stop_fraction=0.0))
    rule = sim.rule
    assert isinstance(rule, SammisRule)
    for _ in range(60):
        if sim.step() is None:
            break
    st = sim.state
    finest = int(st.levels().max())  # deeper than the loaded orders: equal pairs exist
    lv = st.levels()
    pairs, _, _ = recompute_contacts(st.vertices(), st.specimen.box)
    want = sorted({i for a, b in pairs if lv[a] == lv[b] for i in (a, b) if lv[i] <= finest})
    from trisplit.engine3d.rules3 import equal_neighbours3

    assert equal_neighbours3(st, finest).tolist() == want and want
    # at the end of an increment (rounds until none is endangered) no loaded grain has one
    assert rule.endangered(st, sim.recorder.sigma[-1]).size == 0


def test_compare_refuses_a_3d_scene_in_one_line(tmp_path, capsys):
    from trisplit.cli.main import main

    assert main(["compare", "--grains", "200", "--seeds", "1", "--out", str(tmp_path / "c"),
                 "--set", "specimen.dim=3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "specimen.dim: expected 2 for trisplit compare" in err
    assert not (tmp_path / "c").exists()
