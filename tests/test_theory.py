"""Theory functions (eqs. 25-49) against values worked by hand."""

import math

import numpy as np
import pytest

from trisplit.analysis import theory as th

LN2 = math.log(2.0)


@pytest.mark.parametrize("p, n, w, D", [
    (0.5, 2, 2, 0.0),            # 2 (1 - 1)
    (1.0, 2, 2, 2.0),            # every grain splits: space filling
    (2 ** -0.32, 2, 2, 1.36),    # 2 (1 - 0.32): the paper's m = 5, a = 5 value
    (2 ** -0.275, 2, 2, 1.45),   # 2 (1 - 0.275): the a = 4 value
    (0.5, 8, 3, 2.0),            # 3 (1 - 1/3), cubes into 8
    (0.25, 2, 2, -2.0),
])
def test_eq29_dimension_from_p(p, n, w, D):
    assert th.fractal_dimension_from_p(p, n, w) == pytest.approx(D, abs=1e-12)
    assert th.fracture_probability(D, n, w) == pytest.approx(p, rel=1e-12)  # eq. (32)


def test_eq28_number_ratio_is_one_over_np():
    for D in (0.5, 1.36, 1.9):
        assert th.number_ratio(D) == pytest.approx(1 / (2 * th.fracture_probability(D)))
    assert th.number_ratio(1.0) == pytest.approx(2 ** -0.5)


def test_eq31_f_and_finest_size():
    # D = 1: p = 2**-0.5 = 0.70711, f = -ln(1 - 0.70711) = 1.22795
    assert th.f_constant(1.0) == pytest.approx(1.2279471772995156, rel=1e-12)
    assert th.f_constant(0.0) == pytest.approx(LN2)
    # d_s = d0 sqrt(f) (sigma/sigma0)**(-m/2): f = 4, m = 2, sigma = 2 -> 2 * 1/2 = 1 (d0 = 1)
    assert th.finest_size(2.0, m=2.0, f=4.0) == pytest.approx(1.0)
    assert th.finest_size(4.0, m=5.0, f=1.0, d0=0.5) == pytest.approx(0.5 * 4 ** -2.5)


@pytest.mark.parametrize("m", [2.0, 5.0, 8.0, 10.0])
def test_eq33_invariant_and_level_shift(m):
    f = 1.7
    sig = np.array([0.5, 1.0, 3.0])
    ds = th.finest_size(sig, m, f)
    np.testing.assert_allclose(ds**2 * sig**m, f)  # eq. (33)
    # 35 increments of ln 1.01: m * 0.348 / ln 2 levels; for m = 5 that is 2.512
    shift = th.level_shift_per_lnsigma(m) * 35 * math.log(1.01)
    assert shift == pytest.approx(m * 35 * 0.00995033085 / 0.69314718056, rel=1e-9)
    k = -2 * np.log2(ds)  # levels
    assert np.diff(k) / np.diff(np.log(sig)) == pytest.approx(th.level_shift_per_lnsigma(m))


def test_eq36_mass_and_eq38_surface_by_hand():
    # A = 3, D = 1.5, d = 4: 3 * 1.5 * 4**0.5 / (2 * 0.5) = 9
    assert th.mass_finer(4.0, 3.0, 1.5) == pytest.approx(9.0)
    # beta A D d**(1-D) / (D-1): 3.41421 * 3 * 1.5 * 0.5 / 0.5 = 15.364
    assert th.surface_larger(4.0, 3.0, 1.5) == pytest.approx((2 + 2**0.5) * 4.5 * 0.5 / 0.5)
    assert th.BETA == pytest.approx(3.414213562373095)


def test_eq36_is_the_integral_of_eq35():
    A, D = 2.0, 1.4
    d = np.linspace(1e-6, 1.0, 400001)
    dM = 0.5 * A * D * d ** (1 - D)  # eq. (35)
    integral = np.sum((dM[1:] + dM[:-1]) / 2 * np.diff(d))
    assert integral == pytest.approx(th.mass_finer(1.0, A, D) - th.mass_finer(1e-6, A, D), rel=1e-4)


def test_eq44_quartz_substitution_by_hand():
    # D = 1.25, m = 8: q = 0; p = 2**-0.375 = 0.771105, f = 1.474543, f**-0.125 = 0.952616
    # beta * 0.952616 * 50 / (0.5 * 0.5e-3) * 0.75 * 8 / 50e6 = 3.414214 * 0.952616 * 0.024
    expected = 3.414213562 * 0.952616 * 0.024
    assert th.quartz_lambda() == pytest.approx(expected, rel=1e-5)
    assert th.quartz_lambda() == pytest.approx(0.078059, abs=1e-6)
    assert 0.03 < th.quartz_lambda() < 0.3  # "of order 0.1"
    # on the linear line Lambda is dimensionless and equals the normalised form
    q = th.QUARTZ
    assert th.lambda_normalised(q["D"], q["m"], q["gamma"], q["sigma0"], q["d0"], q["mu"]) == \
        pytest.approx(th.quartz_lambda())


def test_eq44_scalings():
    base = dict(D=1.25, m=8.0, gamma=50.0, sigma0=50e6, d0=0.5e-3, mu=0.5)
    lam = th.lambda_eq44(**base)
    assert th.lambda_eq44(**{**base, "gamma": 100.0}) == pytest.approx(2 * lam)
    assert th.lambda_eq44(**{**base, "d0": 1e-3}) == pytest.approx(lam / 2)
    assert th.lambda_eq44(**{**base, "mu": 0.75}) == pytest.approx(2 * lam)
    # off the linear line Lambda carries sigma0**-(m(D-1)/2): D = 1.5, m = 8 -> sigma0**-2
    off = {**base, "D": 1.5}
    assert th.lambda_eq44(**off) * 50e6 ** 2 == pytest.approx(
        th.lambda_normalised(**off) * 50e6, rel=1e-12)


def test_eq43_rate_and_eq45_linearity():
    assert th.compression_exponent(1.25, 8.0) == 0.0
    assert th.compression_exponent(1.4, 5.0) == pytest.approx(0.0)
    assert th.compression_exponent(1.36, 5.0) == pytest.approx(-0.1)
    assert th.compression_exponent(1.6, 10.0) == pytest.approx(2.0)
    for m in (2.0, 5.0, 8.0, 10.0):
        assert th.compression_exponent(th.linear_D_2d(m), m) == pytest.approx(0.0, abs=1e-12)
    assert th.linear_D_2d(5.0) == pytest.approx(1.4)
    assert th.linear_D_3d(5.0) == pytest.approx(2.6)
    assert th.linear_D_3d(10.0) == pytest.approx(2.3)
    lam = th.lambda_normalised(1.5, 8.0, 50.0, 50e6, 0.5e-3, 0.5)
    # q = 8 * 0.5 / 2 - 1 = 1: the rate doubles when stress doubles
    r = th.compression_rate([1.0, 2.0], 1.5, 8.0, 50.0, 50e6, 0.5e-3, 0.5)
    np.testing.assert_allclose(r, [lam, 2 * lam])


def test_eq47_48_toughness_scaling():
    assert th.toughness_exponent(1.25, 8.0) == pytest.approx(0.5)   # eq. (48)
    assert th.toughness_exponent(1.4, 5.0) == pytest.approx(0.5)
    assert th.toughness_exponent(1.36, 5.0) == pytest.approx(1 - 5 * 0.36 / 4)  # 0.55
    # eq. (47) from eq. (44) with sigma0 ~ sqrt(Gamma): doubling Gamma
    D, m = 1.5, 6.0

    def lam(g):
        return th.lambda_eq44(D, m, g, 50e6 * math.sqrt(g / 50.0), 0.5e-3, 0.5)

    assert math.log(lam(100.0) / lam(50.0)) / LN2 == pytest.approx(th.toughness_exponent(D, m))


def test_eq49_watershed():
    assert th.watershed_a() == pytest.approx(2.0)
    assert th.watershed_a(math.sqrt(2.0)) == pytest.approx(1.0)
    # at a = 2 both sides of eq. (49) are equal: (d)**2 / 2**a == (d/2)**2 / 1
    a = th.watershed_a()
    assert 1.0 / 2**a == pytest.approx(0.25)


def test_uniformity_limit_from_eq36():
    assert th.uniformity_limit(1.0) == pytest.approx(6.0)
    assert th.uniformity_limit(1.5) == pytest.approx(36.0)
    # the grading of eq. (36) really has that d60/d10
    D = 1.36
    d60, d10 = 0.6 ** (1 / (2 - D)), 0.1 ** (1 / (2 - D))
    assert th.mass_finer(d60, 1, D) / th.mass_finer(1, 1, D) == pytest.approx(0.6)
    assert d60 / d10 == pytest.approx(th.uniformity_limit(D))


def test_eq29_values():
    assert round(th.fractal_dimension_from_p(0.75), 4) == 1.1699
    assert round(th.fractal_dimension_from_p(0.75, n=8, w=3), 4) == 2.585
