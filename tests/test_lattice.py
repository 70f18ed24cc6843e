import numpy as np
import pytest

from trisplit.engine.lattice import (
    DIR_X,
    DIR_Y,
    half_step,
    max_level,
    scale_exponent,
    vertices,
)
from trisplit.errors import DepthLimitError


def _area2(v):
    a, b = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    return [abs(int(x0) * int(y1) - int(y0) * int(x1)) for (x0, y0), (x1, y1) in zip(a, b)]


@pytest.mark.parametrize("quarter", range(4))
@pytest.mark.parametrize("k", [0, 1, 2, 7, 40])
def test_children_halve_the_parent_exactly(quarter, k):
    # even levels have axis legs, so R -> M is diagonal (odd direction index)
    d = 2 * quarter + (1 if k % 2 == 0 else 0)
    S = 30
    parent = vertices([1 << 29], [1 << 29], [d], [k], S)[0]
    R, P, Q = (np.array(p, dtype=object) for p in parent)
    M = (P + Q) // 2
    kids = vertices([M[0]] * 2, [M[1]] * 2, [(d + 3) % 8, (d + 5) % 8], [k + 1] * 2, S)
    # (M; R, P) and (M; Q, R): right angle at M, the parent's corners in Fig. 4 order
    assert kids[0].tolist() == [list(M), list(R), list(P)]
    assert kids[1].tolist() == [list(M), list(Q), list(R)]
    assert sum(_area2(kids)) == _area2(parent[None])[0]


def test_leg_length_and_right_angle_per_level():
    S = 20
    for k in range(2 * S - 1):
        v = vertices([0], [0], [1 if k % 2 == 0 else 0], [k], S)[0].astype(object)
        a, b = v[1] - v[0], v[2] - v[0]
        assert a.dot(b) == 0
        assert a.dot(a) == b.dot(b) == 2 ** (2 * S - k)  # leg = 2**(S - k/2) lattice units


def test_depth_limit_is_an_error_not_a_rounding():
    S = 5
    assert max_level(S) == 9
    assert half_step(np.array([max_level(S)]), S)[0] == 1
    with pytest.raises(DepthLimitError, match="exceeds the exact lattice limit"):
        half_step(np.array([max_level(S) + 1]), S)


def test_scale_exponent_keeps_coordinates_in_int64():
    for n in (1, 2, 5, 40, 1000, 2**20):
        S = scale_exponent(n, n)
        assert n * 2**S < 2**61
    assert DIR_X.dtype == DIR_Y.dtype == np.int64
