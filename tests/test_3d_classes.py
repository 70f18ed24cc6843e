"""The per-class sampler on tetrahedra (trisplit.engine3d.classes3): exact contacts, class
lists, the same law as the per-grain sampler (both dimensions), the exact cap, resume."""

import numpy as np
import pytest

from helpers import killed_and_resumed, slow_but
from trisplit.engine.breakage import PaperRule
from trisplit.engine.classes import W
from trisplit.engine.grains import Grains
from trisplit.engine.loading import Loading, crush
from trisplit.engine.specimen import Specimen
from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.io.validate.tetrahedra import check_state3


def _crushed3(specimen, seed, observers=(), **loading):
    rule = PaperRule(5.0, 2.0, w=3)
    state = Grains3(specimen)
    crush(state, rule, Loading(**{"sigma_max": 1e9, **loading}), np.random.default_rng(seed),
          rule.start_stress(0.98), observers)
    return state


class _Every:
    def __init__(self, check):
        self.check, self.calls = check, 0

    def on_increment(self, state, row):
        self.check(state)
        self.calls += 1

    def on_end(self, state, reason):
        pass


def _assert_ok(state):
    """Contacts equal the exact recompute; every live grain in its (level, C) block at its slot."""
    report = check_state3(state)
    assert report.ok, report
    live = np.sort(state.leaf_ids())
    scheme = state._leaf_source.__self__
    ix = scheme.index
    assert not scheme._moving and np.array_equal(scheme._sizes, ix.size)
    assert np.array_equal(live, np.flatnonzero(state.child[: state.n_nodes] == -1))
    c = np.minimum(state.cnt[live].sum(axis=1), W - 1) + state.level[live].astype(np.int64) * W
    assert np.array_equal(ix.pool[ix.start[c] + ix.slot[live]], live)
    assert int(ix.size.sum()) == state.n_leaves
    assert np.array_equal(np.bincount(state.level[live], minlength=state.level_counts.size),
                          state.level_counts)
    if "ln_strength" in state.extra:  # quenched: every block a min-heap on strength
        key = state.extra["ln_strength"]
        up = ix.slot[live] > 0
        parent = ix.pool[ix.start[c[up]] + (ix.slot[live[up]] - 1) // 2]
        assert (key[parent] <= key[live[up]]).all()


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
@pytest.mark.parametrize("scheme", slow_but(["paper", "quenched"], "paper"))
def test_per_class_3d_contacts_and_classes_exact_after_every_increment(boundary, scheme):
    watch = _Every(_assert_ok)
    sp = Specimen3(2, 1, 1, boundary)
    state = _crushed3(sp, 2, (watch,), max_grains=3000, scheme=scheme, sampler="per-class")
    assert watch.calls > 20 and state.n_leaves == 3000


def test_per_class_3d_stops_exactly_at_max_grains():
    for cap in (100, 1001, 5000):
        assert _crushed3(Specimen3(2, 2, 2), 1, max_grains=cap, sampler="per-class").n_leaves == cap


def test_per_class_3d_same_seed_same_state():
    a, b, c = (_crushed3(Specimen3(2, 2, 1), s, max_grains=4000, sampler="per-class")
               for s in (5, 5, 6))
    assert np.array_equal(a.leaf_ids(), b.leaf_ids())
    assert np.array_equal(a.V[: a.n_nodes], b.V[: b.n_nodes])
    assert not np.array_equal(a.level_counts, c.level_counts)


def _counts(dim, sampler, seed):
    """Grains per level after loading to a fixed stress (the law the samplers must share)."""
    if dim == 2:
        rule, state, smax = PaperRule(5.0, 5.0), Grains(Specimen(5, 5)), 1.6
    else:
        rule, state, smax = PaperRule(5.0, 5.0, w=3), Grains3(Specimen3(2, 2, 2)), 1.25
    crush(state, rule, Loading(sigma_max=smax, sampler=sampler), np.random.default_rng(seed),
          rule.start_stress(0.98))
    return state.level_counts.copy()


@pytest.mark.parametrize("dim", [2, 3])
def test_per_class_draws_the_per_grain_law(dim):
    """Mean grains per level and in all agree within 4.5 standard errors of the difference
    over 40 seeds a sampler (scripts/sampler_equivalence.py runs the full tests)."""
    runs = {s: np.array([_counts(dim, s, seed) for seed in range(40)])
            for s in ("per-class", "per-grain")}
    c, g = runs["per-class"], runs["per-grain"]
    assert c.sum(axis=1).mean() > 10 * 50  # the stress broke a good part (50 or 48 grains at first)
    for x, y in [(c.sum(axis=1), g.sum(axis=1)), *zip(c.T, g.T)]:
        se = np.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)
        assert abs(x.mean() - y.mean()) <= 4.5 * se + 0.05, (x.mean(), y.mean(), se)


def _args(scheme):
    return ["--set", "specimen.dim=3", "--set", "specimen.nx=2", "--set", "specimen.ny=2",
            "--set", "specimen.nz=2", "--set", "loading.sampler=per-class",
            "--set", "loading.max_grains=4000", "--set", f"loading.scheme={scheme}",
            "--set", "output.checkpoint_every=1", "--set", "output.checkpoint_seconds=0",
            "--set", "output.snapshot_every=10", "--seed", "4", "--quiet"]


def _tree(d):
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


@pytest.mark.parametrize("scheme", slow_but(["paper", "quenched"], "paper"))
def test_per_class_3d_sigkill_then_resume_is_byte_identical(tmp_path, scheme):
    ref, cut = killed_and_resumed(tmp_path, _args(scheme))
    assert _tree(cut) == _tree(ref)
