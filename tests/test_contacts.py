import pytest

from helpers import SEEDS, SPECIMENS, EveryIncrement, crushed, slow_but
from trisplit.engine.contacts import contact_pairs, locate_point
from trisplit.engine.grains import Grains
from trisplit.engine.specimen import Specimen
from trisplit.io.validate.geometry import check_state


def _assert_ok(state):
    report = check_state(state)
    assert report.ok, report.failures


@pytest.mark.parametrize("name", slow_but(sorted(SPECIMENS), "periodic", "periodic-alike", "thin",
                                          "single-square"))
@pytest.mark.parametrize("seed", slow_but(SEEDS, 0))
def test_contacts_equal_strtree_after_every_increment(name, seed):
    watch = EveryIncrement(_assert_ok)
    state = crushed(SPECIMENS[name], seed, sigma_max=1.15, observers=(watch,))
    assert watch.calls > 50 and state.n_leaves > SPECIMENS[name].n_grains


@pytest.mark.parametrize("seed", slow_but(SEEDS[:2], 0))
def test_contacts_at_sampled_increments_past_ten_thousand_grains(seed):
    seen = []

    def check(state):
        seen.append(state.n_leaves)
        _assert_ok(state)

    state = crushed(SPECIMENS["paper"], seed, sigma_max=2.6, a=5.0,
                    observers=(EveryIncrement(check, every=30),))
    assert state.n_leaves > 10_000
    _assert_ok(state)
    assert len(seen) >= 5


@pytest.mark.parametrize("seed", SEEDS)
def test_contact_pairs_are_symmetric_and_c_at_least_3(seed):
    state = crushed(SPECIMENS["alternating"], seed, sigma_max=2.0, a=5.0)
    pairs = contact_pairs(state)
    grain = pairs[pairs[:, 2] >= 0]
    forward = {(int(a), int(b)) for a, _, b in grain}
    assert forward == {(b, a) for a, b in forward}
    assert state.coordination().min() >= 3
    # C is the number of distinct bodies touched
    distinct = {}
    for g, _, b in pairs:
        distinct.setdefault(int(g), set()).add(int(b))
    c = dict(zip(state.leaf_ids().tolist(), state.coordination().tolist()))
    assert all(len(distinct[g]) == c[g] for g in c)


def test_locate_point_finds_walls_and_grains():
    g = Grains(Specimen(2, 1))
    L = 1 << g.S
    # just inside the bottom edge of square 0, moving right: the lower-right grain
    assert locate_point(g, L // 2, 0, (1, 0), (0, 1)) == 0
    assert locate_point(g, L // 2, 0, (1, 0), (0, -1)) == -3
    assert locate_point(g, 0, L // 2, (0, 1), (-1, 0)) == -1
    assert locate_point(g, 2 * L, L // 2, (0, 1), (1, 0)) == -2
    assert locate_point(g, L // 2, L, (1, 0), (0, 1)) == -4


def test_periodic_contacts_wrap_around():
    state = crushed(SPECIMENS["periodic"], 5, sigma_max=1.3)
    _assert_ok(state)
    assert (contact_pairs(state)[:, 2] >= 0).all()


@pytest.mark.parametrize("name", sorted(SPECIMENS))
def test_hypotenuse_region_from_ids_holds_the_body_across(name):
    """``_hyp_region`` (ids' parity only) against a search from the squares, every node."""
    import numpy as np

    from trisplit.engine.locate import _DX, _DY, _grain_vertices, _hyp_region, _locate

    state = crushed(SPECIMENS[name], 0, sigma_max=2.0, a=5.0)
    nx, ny, S, periodic, diag = state.specimen_arrays
    n0, side = 2 * nx * ny, 1 << S
    seen = {-1: 0, "inside": 0}
    for g in range(state.n_nodes):
        region = _hyp_region(g, n0, state.parent)
        _, _, Px, Py, Qx, Qy = _grain_vertices(g, S, state.rx, state.ry, state.dirs, state.level)
        on_square_side = (Px == Qx and Px % side == 0) or (Py == Qy and Py % side == 0)
        assert (region == -1) == on_square_side, g
        if region == -1:
            seen[-1] += 1
            continue
        # the body just across the hypotenuse's midpoint, searched from the squares
        d = state.dirs[g]
        ex, ey = np.sign(Qx - Px), np.sign(Qy - Py)
        body, _, _ = _locate((Px + Qx) >> 1, (Py + Qy) >> 1, ex, ey, _DX[d], _DY[d],
                             nx, ny, S, periodic, diag, state.rx, state.ry, state.dirs,
                             state.child)
        a = body
        while a >= 0 and a != region:
            a = state.parent[a]
        assert a == region, (g, region, body)
        seen["inside"] += 1
    assert seen[-1] > 0 and seen["inside"] > 500
