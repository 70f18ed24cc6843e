import math

import mpmath
import numpy as np
import pytest

from trisplit.engine.breakage import (
    PaperRule,
    failure_probability,
    log_load,
    start_stress,
)


def test_eq21_start_stress_for_m5():
    assert round(start_stress(5.0), 6) == 0.458228
    # one full-size grain with C = 3 in 50 is expected to break there
    assert failure_probability(0, 3, start_stress(5.0), 5.0, 5.0) == pytest.approx(0.02, rel=1e-12)


@pytest.mark.parametrize("m", [0.5, 1, 5, 10, 100, 1000])
@pytest.mark.parametrize("a", [0, 1, 5, 20, 100])
@pytest.mark.parametrize("sigma", [1e-6, 0.3, 1.0, 7.0, 1e6])
def test_pf_matches_high_precision_reference(m, a, sigma):
    levels = np.array([0, 1, 10, 60, 113])
    coord = np.array([3, 4, 7, 40, 200])
    p = failure_probability(levels, coord, sigma, m, a)
    assert np.all((p >= 0) & (p <= 1)) and not np.any(np.isnan(p))
    mpmath.mp.dps = 50
    for k, c, pk in zip(levels, coord, p):
        x = mpmath.power(2, -int(k)) * mpmath.power(sigma, m) / mpmath.power(int(c) - 2, a)
        ref = -mpmath.expm1(-x)
        if ref < mpmath.mpf("1e-300"):
            assert pk < 1e-290
        else:
            assert pk == pytest.approx(float(ref), rel=1e-12, abs=0)


def test_tiny_x_is_not_rounded_to_zero():
    # the naive 1 - exp(-x) gives exactly 0 here
    sigma = 1e-4
    naive = 1.0 - math.exp(-(sigma**5))
    assert naive == 0.0
    assert failure_probability(0, 3, sigma, 5.0, 5.0) == pytest.approx(sigma**5, rel=1e-12)


def test_log_load_terms_eq13():
    # ln x = 2 ln(d/d0) + m ln sigma - a ln(C - 2), d/d0 = 2**(-k/2)
    expected = -4 * math.log(2) + 5 * math.log(2) - 3 * math.log(4)
    assert log_load(4, 6, 2.0, 5.0, 3.0) == pytest.approx(expected)


def test_table_matches_probability_and_comminution_limit():
    rule = PaperRule(5.0, 4.0, max_level=6)
    t = rule.table(1.3, 10, 12)
    k, c = np.meshgrid(np.arange(10), np.arange(3, 12), indexing="ij")
    np.testing.assert_array_equal(t[:, 3:], rule.probability(k, c, 1.3))
    assert np.all(t[6:, 3:] == 0) and np.all(t[:6, 3:] > 0)
    assert np.isnan(t[:, :3]).all()
