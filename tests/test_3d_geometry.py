"""The 3D lattice: Kuhn cubes, Maubach bisection, exact volumes, shapes and sizes."""

import itertools

import numpy as np
import pytest

from trisplit.engine.breakage import PaperRule
from trisplit.engine.loading import Loading, make_scheme, run_increment
from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.lattice3 import (
    EDGE_CLASSES,
    bisect,
    kuhn_cube,
    max_level3,
    new_face_area,
    scale_exponent3,
    sizes3,
    volume6,
)
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.engine3d.split3 import split_batch
from trisplit.errors import DepthLimitError, SceneError


def _edges2(v):
    return sorted(int(((v[a] - v[b]) ** 2).sum()) for a, b in itertools.combinations(range(4), 2))


def _tree(levels, side=1 << 6):
    cur = kuhn_cube((0, 0, 0), side)
    out = [cur]
    for k in range(levels):
        a, b = bisect(cur, k)
        cur = np.concatenate([a, b])
        out.append(cur)
    return out


def test_kuhn_cube_tiles_the_cube_around_one_diagonal():
    t = kuhn_cube((0, 0, 0), 4)
    assert sum(abs(v) for v in volume6(t)) == 6 * 4 ** 3
    assert all(v != 0 for v in volume6(t))
    assert (t[:, 0] == 0).all() and (t[:, 3] == 4).all()   # the shared main diagonal


def test_bisection_halves_volume_keeps_three_classes_and_longest_edge():
    side = 1 << 6
    for k, tets in enumerate(_tree(9, side)):
        assert len(tets) == 6 * 2 ** k
        assert {abs(v) for v in volume6(tets)} == {side ** 3 >> k}
        unit = (side >> (k // 3)) ** 2 // 4
        for v in tets:
            e = _edges2(v)
            assert e == [c * unit for c in EDGE_CLASSES[k % 3]]
            t = 3 - k % 3
            assert int(((v[0] - v[t]) ** 2).sum()) == e[-1]   # the refinement edge is longest


def test_three_bisections_give_half_size_kuhn_copies():
    side = 8
    three = _tree(3, side)[3]
    for v in three:   # each is a Kuhn path of side 4: three steps along distinct axes
        assert (np.abs(v[3] - v[0]) == 4).all()
        steps = np.diff(v, axis=0)
        assert sorted(map(tuple, np.abs(steps).tolist())) == [(0, 0, 4), (0, 4, 0), (4, 0, 0)]


def test_new_face_area_matches_the_exact_geometry():
    side = 1 << 6
    for k, tets in enumerate(_tree(6, side)):
        t = 3 - k % 3
        for v in tets[:5]:
            z = (v[0] + v[t]) // 2
            others = [v[i] for i in range(4) if i not in (0, t)]
            area = 0.5 * np.linalg.norm(np.cross(others[0] - z, others[1] - z)) / side ** 2
            assert area == pytest.approx(float(new_face_area(k)), rel=1e-12)


def test_sizes_convention_is_cube_root_of_volume():
    assert np.allclose(sizes3(7) ** 3, 2.0 ** -np.arange(7))
    assert sizes3(4)[3] == 0.5


def test_scale_keeps_coordinates_below_2_29():
    for n in (1, 2, 3, 10, 17, 100, 1000):
        assert n * 2 ** scale_exponent3(n, 1, 1) <= 2 ** 29
        assert 2 * n * 2 ** scale_exponent3(n, 1, 1) > 2 ** 29
    assert max_level3(4) == 12


def test_bisection_is_exact_to_the_lattice_depth():
    # a chain of splits of one grain: every midpoint an integer, down to the deepest level
    S = 3
    v = kuhn_cube((0, 0, 0), 1 << S)[:1]
    for k in range(max_level3(S)):
        t = 3 - k % 3
        assert ((v[0, 0] + v[0, t]) % 2 == 0).all()
        a, _ = bisect(v, k)
        v = a
    assert abs(volume6(v)[0]) == 1   # (2**S)**3 / 2**(3S)


def test_depth_limit_is_a_clear_error():
    state = Grains3(Specimen3(1, 1, 1))
    state.level[: state.n_leaves] = state.specimen.max_level  # pretend the grains are deepest
    lo = Loading(sigma_max=1e9)
    rule = PaperRule(5.0, 0.0, w=3)
    scheme = make_scheme(state, rule, lo, np.random.default_rng(0))
    with pytest.raises(DepthLimitError, match="deepest the exact lattice of this specimen"):
        run_increment(state, scheme, lo, 1, 1e8)   # Pf = 1 at any level, the one loop


def test_kernel_split_equals_reference_bisection():
    state = Grains3(Specimen3(2, 1, 1))
    rng = np.random.default_rng(3)
    for _ in range(6):
        before = {int(g): (state.V[g].copy(), int(state.level[g])) for g in state.leaf_ids()}
        pos = np.flatnonzero(rng.random(state.n_leaves) < 0.5)
        parents = state.leaves[pos].copy()
        split_batch(state, pos, 1)
        for g in parents:
            v, k = before[int(g)]
            a, b = bisect(v[None], k)
            ca = state.child[g]
            assert (state.V[ca] == a[0]).all() and (state.V[ca + 1] == b[0]).all()
            assert state.level[ca] == k + 1 and state.parent[ca + 1] == g


def test_specimen_refuses_bad_boundaries_and_sizes():
    assert Specimen3(1, 1, 1, "periodic").periodic and not Specimen3(1, 1, 1).periodic
    with pytest.raises(SceneError, match="expected 'walls' or 'periodic', got 'tiled'"):
        Specimen3(3, 3, 3, "tiled")
    with pytest.raises(SceneError, match="specimen.nz"):
        Specimen3(1, 1, 0)
