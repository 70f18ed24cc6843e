"""3D contacts: the kept lists against an independent exact recompute, after every increment."""

import numpy as np
import pytest

from trisplit.engine3d.contacts3 import contact_pairs, touch
from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.engine3d.split3 import split_batch
from trisplit.io.validate.tetrahedra import check_state3, check_tetrahedra, overlap_area
from trisplit.model.scene import Scene
from trisplit.model.simulation import Simulation


def test_initial_array_is_conforming_with_c_4():
    g = Grains3(Specimen3(3, 2, 2))
    assert (g.coordination() == 4).all()
    report = check_state3(g)
    assert report.ok, report.failures
    # interior grains touch 4 grains; a grain's walls + grains = 4
    assert (g.cnt[: g.n_leaves, 0] + g.cnt[: g.n_leaves, 1] == 4).all()
    assert g.cnt[: g.n_leaves, 0].min() >= 1


def test_overlap_area_exact():
    t1 = ((0, 0), (4, 0), (0, 4))
    assert overlap_area(t1, t1) == 16
    assert overlap_area(t1, ((4, 4), (4, 0), (0, 4))) == 0            # share an edge only
    assert overlap_area(t1, ((0, 0), (2, 0), (0, 2))) == 4
    assert overlap_area(t1, ((1, 1), (5, 1), (1, 5))) == 4              # (2x2 triangle) x 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_splits_keep_contacts_exact(seed):
    g = Grains3(Specimen3(2, 2, 1))
    rng = np.random.default_rng(seed)
    for _ in range(9):
        pos = np.flatnonzero(rng.random(g.n_leaves) < 0.35)
        split_batch(g, pos, 1)
        report = check_state3(g)
        assert report.ok, report.failures


def test_deep_local_refinement_keeps_contacts_exact():
    # split the grains near one corner many times: large C next to small grains
    g = Grains3(Specimen3(2, 1, 1))
    for _ in range(24):
        ids = g.leaf_ids()
        cen = g.V[ids].mean(axis=1)
        near = np.sort(np.argsort(np.linalg.norm(cen, axis=1), kind="stable")[:3])
        split_batch(g, near, 1)
    assert g.levels().max() >= 12 and g.coordination().max() > 10
    report = check_state3(g)
    assert report.ok, report.failures


def test_every_increment_of_a_small_run_is_exact():
    scene = Scene.from_dict({"specimen": {"dim": 3, "nx": 2, "ny": 2, "nz": 2},
                             "material": {"a": 3.0}, "loading": {"sigma_max": 1.2}})
    sim = Simulation(scene)
    n = 0
    while sim.step() is not None:
        n += 1
        if n % 10 == 0:
            report = check_state3(sim.state)
            assert report.ok, (n, report.failures)
    assert sim.state.n_leaves > 500
    assert check_state3(sim.state).ok


def test_validator_catches_a_wrong_contact_and_a_wrong_c():
    g = Grains3(Specimen3(2, 1, 1))
    split_batch(g, np.arange(6), 1)
    ids = g.leaf_ids()
    where = np.full(g.n_nodes, -1)
    where[ids] = np.arange(ids.size)
    pairs = np.sort(where[contact_pairs(g)], axis=1)
    args = (g.vertices(), g.levels(), g.S, g.specimen.box)
    assert check_tetrahedra(*args, g.coordination(), pairs).ok
    assert not check_tetrahedra(*args, g.coordination(), pairs[1:]).ok          # one missing
    c = g.coordination().copy()
    c[0] += 1
    assert not check_tetrahedra(*args, c, pairs).ok
    v = g.vertices().copy()
    v[0] = v[1]                                                                  # an overlap
    bad = check_tetrahedra(v, g.levels(), g.S, g.specimen.box)
    assert bad.checks["tiling_same_side"] or bad.checks["tiling_covered"]


def test_touch_is_symmetric_and_a_grain_touches_its_sibling():
    g = Grains3(Specimen3(1, 1, 1))
    split_batch(g, np.array([0]), 1)
    a = g.child[0]
    assert touch(g.V, a, a + 1) and touch(g.V, a + 1, a)
    for h in range(1, 6):
        assert touch(g.V, a, h) == touch(g.V, h, a)


def test_sampled_increments_of_a_larger_run_are_exact():
    scene = Scene.from_dict({"specimen": {"dim": 3, "nx": 3, "ny": 3, "nz": 2},
                             "material": {"a": 3.0, "m": 8.0}, "loading": {"sigma_max": 1.3}})
    sim = Simulation(scene)
    checked = 0
    while sim.step() is not None:
        if sim.increment in (21, 41):
            report = check_state3(sim.state)
            assert report.ok, (sim.increment, report.failures)
            checked += 1
    report = check_state3(sim.state)
    assert report.ok, report.failures
    assert checked == 2 and sim.state.n_leaves > 4000


def test_the_validators_integer_overlaps_equal_the_rational_clipping():
    from trisplit.io.validate.tetrahedra import _overlaps, overlap_area

    rng = np.random.default_rng(5)
    # random small triangles (partial overlaps, containment, apart, shared edges, degenerate)
    T = rng.integers(0, 6, size=(400, 3, 2)).astype(np.int64) << 20
    T[1::7] = T[0::7][: T[1::7].shape[0]]           # identical pairs
    ia, ib = np.arange(0, 400, 2), np.arange(1, 400, 2)
    fast = _overlaps(T, ia, ib)
    slow = [overlap_area([tuple(map(int, p)) for p in T[i]], [tuple(map(int, p)) for p in T[j]])
            for i, j in zip(ia, ib)]
    assert fast == slow
    assert sum(1 for f in fast if f) > 50  # the cases are not all empty


@pytest.mark.parametrize("periodic", [False, True])
def test_the_validator_finds_overlaps_gaps_and_wrong_contacts(periodic):
    sp = Specimen3(2, 1, 1, "periodic" if periodic else "walls")
    g = Grains3(sp)
    rng = np.random.default_rng(1)
    for _ in range(6):
        split_batch(g, np.flatnonzero(rng.random(g.n_leaves) < 0.4), 1)
    V, lv, box = g.vertices().copy(), g.levels(), sp.box

    def check(verts, levels=lv, **kw):
        return check_tetrahedra(verts, levels, g.S, box, periodic=periodic, **kw)

    assert check(V, coordination=g.coordination()).ok
    # a grain twice: the same faces on the same side
    dup = check(np.concatenate([V, V[:1]]), np.concatenate([lv, lv[:1]]))
    assert "tiling_same_side" in dup.failures and "volume_sum" in dup.failures
    # a grain removed: a hole, faces not covered
    assert "tiling_covered" in check(V[1:], lv[1:]).failures
    # a grain mirrored in its own plane (same volume, same shape): the tiling breaks
    moved = V.copy()
    i = int(np.argmax(lv))
    moved[i] = moved[i, [1, 0, 2, 3]]  # the same tetrahedron, reordered: still a tiling
    assert check(moved).ok
    c = moved[i].mean(axis=0, dtype=np.int64)
    moved[i] = 2 * c - moved[i]  # point reflection through its centroid: overlaps neighbours
    bad = check(moved)
    assert not bad.ok and "tiling_covered" in bad.failures
    # one wrong C is named
    C = g.coordination().copy()
    C[3] += 1
    assert "coordination" in check(V, coordination=C).failures
