"""The per-class sampler: exact geometry, class lists, determinism, resume, the cap."""

import hashlib
import json

import numpy as np
import pytest

from helpers import SEEDS, SPECIMENS, EveryIncrement, crushed, slow_but
from trisplit.engine import classes, sampler
from trisplit.engine.breakage import PaperRule, start_stress
from trisplit.engine.classes import W
from trisplit.engine.grains import Grains
from trisplit.engine.loading import Loading, crush
from trisplit.engine.specimen import Specimen
from trisplit.errors import DepthLimitError, SceneError
from trisplit.io.runner import resume_run, run_scene
from trisplit.io.validate.geometry import check_state
from trisplit.model.run import simulate
from trisplit.model.scene import Scene


def _assert_ok(state):
    report = check_state(state)
    assert report.ok, report.failures
    _assert_classes(state)


def _assert_classes(state):
    """Every live grain sits in the block of its (level, C) class at its slot."""
    live = np.sort(state.leaf_ids())  # (once the sampler's class moves are made)
    scheme = state._leaf_source.__self__
    ix = scheme.index
    assert not scheme._moving and np.array_equal(scheme._sizes, ix.size)  # the draws' sizes
    assert np.array_equal(live, np.flatnonzero(state.child[: state.n_nodes] == -1))
    c = np.minimum(state.cnt[live].sum(axis=1), W - 1) + state.level[live].astype(np.int64) * W
    assert np.array_equal(ix.pool[ix.start[c] + ix.slot[live]], live)
    assert int(ix.size.sum()) == state.n_leaves
    if "ln_strength" in state.extra:  # quenched: every block a min-heap on strength
        key = state.extra["ln_strength"]
        up = ix.slot[live] > 0
        parent = ix.pool[ix.start[c[up]] + (ix.slot[live[up]] - 1) // 2]
        assert (key[parent] <= key[live[up]]).all()


@pytest.mark.parametrize("name", slow_but(sorted(SPECIMENS), "thin", "single-square"))
@pytest.mark.parametrize("seed", slow_but(SEEDS[:2], 0))
def test_per_class_contacts_equal_shapely_after_every_increment(name, seed):
    watch = EveryIncrement(_assert_ok)
    state = crushed(SPECIMENS[name], seed, sigma_max=1.15, observers=(watch,),
                    sampler="per-class")
    assert watch.calls > 50 and state.n_leaves > SPECIMENS[name].n_grains


@pytest.mark.parametrize("name", slow_but(["alternating", "periodic"], "periodic"))
def test_quenched_per_class_contacts_and_heaps_after_every_increment(name):
    watch = EveryIncrement(_assert_ok)
    state = crushed(SPECIMENS[name], 1, sigma_max=1.6, observers=(watch,),
                    scheme="quenched", sampler="per-class")
    assert watch.calls > 50 and state.n_leaves > 2 * SPECIMENS[name].n_grains


def test_quenched_per_class_breaks_exactly_the_grains_whose_strength_is_reached():
    # after an increment no live grain's load reaches its strength (rounds ran to the end)
    from trisplit.engine.breakage import log_load

    def check(state):
        ids = state.leaf_ids()
        lnx = log_load(state.level[ids], state.cnt[ids].sum(axis=1), state_sigma[0], 5.0, 4.0)
        assert (state.extra["ln_strength"][ids] > lnx).all()

    class Sigma:
        def on_increment(self, state, row):
            state_sigma[0] = row.sigma
            check(state)

        def on_end(self, state, reason):
            pass

    state_sigma = [0.0]
    crushed(SPECIMENS["paper"], 2, sigma_max=2.0, observers=(Sigma(),), scheme="quenched",
            sampler="per-class")


@pytest.mark.slow
def test_per_class_contacts_at_sampled_increments_past_ten_thousand_grains():
    state = crushed(SPECIMENS["paper"], 1, sigma_max=2.6, a=5.0, sampler="per-class",
                    observers=(EveryIncrement(_assert_ok, every=40),))
    assert state.n_leaves > 10_000
    _assert_ok(state)


def test_tail_grains_beyond_the_table_are_drawn_exactly(monkeypatch):
    # a table 6 wide sends every grain with C >= 5 to the per-grain tail
    monkeypatch.setattr(classes, "W", 6)
    monkeypatch.setattr(sampler, "W", 6)
    monkeypatch.setitem(globals(), "W", 6)
    state = crushed(SPECIMENS["paper"], 3, sigma_max=1.4, a=2.0, sampler="per-class",
                    observers=(EveryIncrement(_assert_ok, every=20),))
    tail = state.cnt[state.leaf_ids()].sum(axis=1) >= 5
    assert tail.any() and (state.level_splits > 0).sum() > 5


@pytest.mark.parametrize("width", [W, 6])
def test_deepest_selected_level_comes_from_the_classes_drawn(monkeypatch, width):
    # the depth check reads the deepest class a round drew from (and the tail's
    # grains) instead of every selected grain: the same number, round by round
    monkeypatch.setattr(classes, "W", width)
    monkeypatch.setattr(sampler, "W", width)
    monkeypatch.setitem(globals(), "W", width)
    seen = {"drawn": 0, "truncated": 0}
    deepest = sampler.PerClassFresh.deepest

    def checked(self, state, sel):
        seen["drawn" if sel is self._deepest[0] else "truncated"] += 1
        got = deepest(self, state, sel)
        assert got == int(state.level[sel].max())
        return got

    monkeypatch.setattr(sampler.PerClassFresh, "deepest", checked)
    state = Grains(Specimen(5, 5))
    crush(state, PaperRule(5.0, 2.0), Loading(sigma_max=1e9, max_grains=30_000,
                                              sampler="per-class"),
          np.random.default_rng(2), start_stress(5.0))
    assert state.n_leaves == 30_000 and int(state.levels().max()) > 12
    assert seen["drawn"] > 100 and seen["truncated"] == 1


@pytest.mark.parametrize("scheme", ["paper", "quenched"])
def test_per_class_stops_at_the_lattice_depth(monkeypatch, scheme):
    # a lattice pretended 6 levels deep: the first round that selects a grain
    # at level 6 stops the run before splitting it
    monkeypatch.setattr(Specimen, "max_level", property(lambda self: 6))
    state = Grains(Specimen(5, 5))
    with pytest.raises(DepthLimitError, match="a grain at level 6 was selected to split"):
        crush(state, PaperRule(5.0, 5.0), Loading(sigma_max=1e9, sampler="per-class",
                                                  scheme=scheme),
              np.random.default_rng(0), start_stress(5.0))
    assert int(state.levels().max()) == 6
    _assert_ok(state)


def _digest(state):
    h = hashlib.sha256()
    for name, col in sorted(state.columns().items()):
        h.update(name.encode())
        h.update(np.ascontiguousarray(col).tobytes())
    return h.hexdigest()


def test_same_seed_same_state_different_seed_different():
    a, b, c = (crushed(SPECIMENS["alternating"], s, sigma_max=1.8, sampler="per-class")
               for s in (4, 4, 5))
    assert _digest(a) == _digest(b) != _digest(c)


@pytest.mark.parametrize("cap", [700, 2500])
def test_max_grains_is_exact_under_per_class(cap):
    state = Grains(Specimen(5, 5))
    rule = PaperRule(5.0, 5.0)
    reason = crush(state, rule, Loading(sigma_max=1e9, max_grains=cap, sampler="per-class"),
                   np.random.default_rng(0), start_stress(5.0))
    assert reason == "max_grains" and state.n_leaves == cap
    assert int(state.level_counts.sum()) == cap
    _assert_ok(state)


def test_a_cap_below_the_initial_grains_splits_nothing():
    state = crushed(SPECIMENS["paper"], 0, sigma_max=1e9, max_grains=10, sampler="per-class")
    assert state.n_leaves == SPECIMENS["paper"].n_grains


def test_per_grain_still_overshoots_as_documented():
    state = crushed(SPECIMENS["paper"], 0, sigma_max=1e9, max_grains=2500)
    assert state.n_leaves > 2500


def test_unknown_sampler_is_one_clear_error():
    with pytest.raises(SceneError, match="loading.sampler"):
        Loading(sampler="per-cls")
    with pytest.raises(SceneError, match="sampler"):
        Scene.from_dict({"loading": {"sampler": "fast"}})


# digests of the engine's output (final columns and per-increment records)
# computed with trisplit 0.2.0 (main before the per-class sampler)
_GOLDEN = {
    "paper": ({"seed": 5, "loading": {"sigma_max": 1.6}}, "69f7b6ab03859fbb", 2326),
    # the quenched strengths are logs of uniforms, whose last bits depend on the SIMD
    # code numpy picks for the CPU (AVX-512 or not): this case hashes the integer
    # columns and records only (0.2.0, commit 3e82d67, gives the same on any CPU)
    "quenched-alternating": ({"seed": 2, "specimen": {"pattern": "alternating"},
                              "loading": {"sigma_max": 2.0, "scheme": "quenched"}},
                             "7a4312ab1c9fd256", 700),
    "periodic-a2-cap": ({"seed": 7, "specimen": {"nx": 4, "ny": 3, "boundary": "periodic"},
                         "material": {"a": 2.0}, "loading": {"max_grains": 3000}},
                        "dda9f0a0e1f01e36", 3028),
    "sammis": ({"seed": 3, "breakage": {"rule": "sammis"}, "loading": {"max_grains": 3000}},
               "51144ffe9c0b58cf", 4225),
}


@pytest.mark.parametrize("name", sorted(_GOLDEN))
def test_per_grain_reproduces_the_runs_of_0_2_0(name):
    data, digest, grains = _GOLDEN[name]
    data = json.loads(json.dumps(data))
    data["loading"]["sampler"] = "per-grain"
    data["output"] = {"geometry": False, "state": False}
    r = simulate(Scene.from_dict(data))
    exact = name.startswith("quenched")  # integers only (see _GOLDEN)
    h = hashlib.sha256()
    for key, col in sorted(r.state.columns().items()):
        if not exact or col.dtype.kind in "iub":
            h.update(key.encode())
            h.update(np.ascontiguousarray(col).tobytes())
    for key, col in sorted(r.recorder.arrays().items()):
        if not exact or key != "sigma":
            h.update(key.encode())
            h.update(np.ascontiguousarray(col).tobytes())
    assert (h.hexdigest()[:16], int(r.state.n_leaves)) == (digest, grains)


class _Crash(Exception):
    pass


class _CrashAt:
    def __init__(self, n):
        self.n = n

    def on_increment(self, state, row):
        if row.increment == self.n:
            raise _Crash

    def on_end(self, state, reason):
        pass


@pytest.mark.parametrize("scheme", slow_but(["paper", "quenched"], "quenched"))
@pytest.mark.parametrize("crash_at", slow_but([9, 40], 40))
def test_per_class_resume_gives_the_same_bytes(tmp_path, scheme, crash_at):
    scene = Scene.from_dict({"seed": 5, "loading": {"sigma_max": 1.6, "sampler": "per-class",
                                                    "scheme": scheme},
                             "output": {"checkpoint_every": 7, "checkpoint_seconds": 0,
                                        "snapshot_every": 20}})
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_scene(scene, ref)
    with pytest.raises(_Crash):
        run_scene(scene, cut, (_CrashAt(crash_at),))
    resume_run(cut)
    for name in ("summary.json", "series.csv", "levels.csv", "grains.npz"):
        assert (cut / name).read_bytes() == (ref / name).read_bytes(), name
    snaps = sorted(p.name for p in (ref / "snapshots").glob("*.npz"))
    assert snaps and all((cut / "snapshots" / s).read_bytes() == (ref / "snapshots" / s).read_bytes()
                         for s in snaps)


def test_memory_guard_stops_a_per_class_run_before_it_allocates():
    from trisplit.engine.memory import Budget
    from trisplit.errors import CapacityError

    budget = Budget(0.004)  # 4 MB: about 40 000 grains
    state = Grains(Specimen(5, 5), budget=budget)
    rule = PaperRule(5.0, 5.0)
    with pytest.raises(CapacityError, match="memory"):
        crush(state, rule, Loading(sigma_max=1e9, sampler="per-class"),
              np.random.default_rng(0), start_stress(5.0))
    assert 10_000 < state.n_leaves and state.nbytes <= 4e6
