"""The paper's closed-form theory, eqs. (25)-(49), as plain functions.

These are what the simulations are checked against; nothing here runs a
simulation. Conventions follow the paper: ``n`` fragments per split (2 in
GRANALOGY), ``w`` the Weibull size exponent of eq. (5) (2 for laminae, 3 for
solid grains), ``d`` the grain size, ``A`` and ``D`` the constants of
eq. (25) ``N(L > d) = A d**-D``.

Units: in :func:`lambda_eq44` ``gamma`` is in J/m^2, ``d0`` in m and
``sigma0`` in Pa; ``Lambda`` is then dimensionless when ``D = 2/m + 1``
(eq. 45) and carries ``Pa**(m(D-1)/2 - 1)`` otherwise, exactly as eq. (44)
is written. :func:`lambda_normalised` is the same coefficient for stress
measured in units of ``sigma0`` (always dimensionless).

The quartz substitution of section 4 (``sigma0 = 50 MPa``, ``Gamma = 50
J/m^2``, ``mu = 0.5``, ``m = 8``, ``D = 1.25``, ``d0 = 0.5 mm``) gives
``Lambda = 0.0781`` (:func:`quartz_lambda`), "of order 0.1" as the paper says.

Examples
--------
>>> round(fractal_dimension_from_p(2 ** -0.32), 6)  # eq. (29), n = 2, w = 2
1.36
>>> round(quartz_lambda(), 4)
0.0781
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "BETA",
    "QUARTZ",
    "fractal_dimension_from_p",
    "fracture_probability",
    "number_ratio",
    "f_constant",
    "finest_size",
    "level_shift_per_lnsigma",
    "mass_finer",
    "surface_larger",
    "compression_exponent",
    "lambda_eq44",
    "lambda_normalised",
    "compression_rate",
    "lambda_eq41",
    "mean_rate_factor",
    "linear_D_2d",
    "linear_D_3d",
    "toughness_exponent",
    "uniformity_limit",
    "watershed_a",
    "quartz_lambda",
]

#: Perimeter of a right-isosceles triangle per unit leg, ``2 + sqrt(2)`` (eq. 37, Fig. 4).
BETA = 2.0 + math.sqrt(2.0)

#: The paper's quartz substitution into eq. (44) (section 4), SI units.
QUARTZ = {"sigma0": 50e6, "gamma": 50.0, "mu": 0.5, "m": 8.0, "D": 1.25, "d0": 0.5e-3}


def _out(x):
    """A Python float for scalar input, an array otherwise."""
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def fractal_dimension_from_p(p, n: float = 2.0, w: float = 2.0):
    """Eq. (29): ``D = w (1 + ln p / ln n)``, the Palmer-Sanderson dimension.

    The package's one definition of eq. (29): the palmer-sanderson rule's
    expected ``D`` (:mod:`trisplit.studies.compare`) comes from here.

    Parameters
    ----------
    p : float or array
        Fractal probability of fracture (same at every order), in ``(0, 1]``.
    n : float
        Fragments per fracture (2 for a triangle split along its altitude).
    w : float
        Size exponent of eq. (5): 2 in two dimensions, 3 in three.

    Examples
    --------
    >>> fractal_dimension_from_p(0.5), fractal_dimension_from_p(1.0)
    (0.0, 2.0)
    """
    return _out(w * (1.0 + np.log(p) / math.log(n)))  # eq. (29)


def fracture_probability(D, n: float = 2.0, w: float = 2.0):
    """Eq. (32) (the inverse of eq. 29): ``p = n**(D/w - 1)``.

    Examples
    --------
    >>> fracture_probability(2.0), fracture_probability(0.0)
    (1.0, 0.5)
    """
    return _out(np.power(n, np.asarray(D, dtype=float) / w - 1.0))  # eq. (32)


def number_ratio(D, n: float = 2.0, w: float = 2.0):
    """Eq. (28): ``N(L > d_i) / N(L > d_{i+1}) = (n**(1/w))**-D = 1 / (n p)``.

    Examples
    --------
    >>> round(number_ratio(2.0), 12)  # D = 2: every grain splits, 1/n
    0.5
    """
    return _out(np.power(n ** (1.0 / w), -np.asarray(D, dtype=float)))  # eq. (28)


def f_constant(D, n: float = 2.0, w: float = 2.0):
    """Eq. (31): ``f = ln(1 / (1 - p))`` with ``p`` from eq. (32).

    Examples
    --------
    >>> round(f_constant(0.0), 6)  # p = 1/2: f = ln 2
    0.693147
    """
    p = fracture_probability(D, n, w)
    return _out(-np.log1p(-p))  # eq. (31)


def finest_size(sigma, m: float, f: float, d0: float = 1.0, sigma0: float = 1.0):
    """Eq. (31): the finest size at stress ``sigma``, ``d_s = d0 sqrt(f) (sigma/sigma0)**(-m/2)``.

    So ``d_s**2 sigma**m`` is constant (eq. 33).

    Examples
    --------
    >>> finest_size(2.0, m=4.0, f=1.0)  # 2**-2
    0.25
    """
    return _out(d0 * np.sqrt(f) * np.power(np.asarray(sigma, dtype=float) / sigma0, -m / 2.0))


def level_shift_per_lnsigma(m: float, w: float = 2.0) -> float:
    """Eq. (33) on GRANALOGY's levels: ``dk / d ln(sigma) = m / ln 2`` (for w = 2).

    Eq. (31) with exponent ``w`` gives ``d ln d_s = -(m/w) d ln sigma``; a
    level is a factor ``2**(-1/2)`` in size, so the finest level moves by
    ``2 m / (w ln 2)`` per unit of ``ln sigma``. Between the paper's snapshots (35 increments of
    ``ln 1.01``) that is ``2.51`` levels for ``m = 5``.

    Examples
    --------
    >>> round(level_shift_per_lnsigma(5.0) * 35 * math.log(1.01), 2)
    2.51
    """
    return m / (w / 2.0) / math.log(2.0)


def mass_finer(d, A: float, D: float):
    """Eq. (36): mass (plan area) finer than ``d``, ``A D d**(2-D) / (2 (2-D))``.

    Examples
    --------
    >>> mass_finer(1.0, A=2.0, D=1.5)  # 2 * 1.5 / (2 * 0.5)
    3.0
    """
    return _out(A * D * np.power(d, 2.0 - D) / (2.0 * (2.0 - D)))  # eq. (36)


def surface_larger(d, A: float, D: float, beta: float = BETA):
    """Eq. (38)/(39): sectional surface of grains larger than ``d``, ``beta A D d**(1-D) / (D-1)``.

    Examples
    --------
    >>> surface_larger(1.0, A=1.0, D=2.0, beta=1.0)  # 1 * 1 * 2 / 1
    2.0
    """
    return _out(beta * A * D * np.power(d, 1.0 - D) / (D - 1.0))  # eq. (38)


def compression_exponent(D, m: float, w: int = 2):
    """Exponent ``q = m (D-1)/2 - 1`` of eq. (43): ``-de/d ln sigma`` grows as ``sigma**q``.

    ``q = 0`` (a straight e-log sigma line) exactly when ``D = 2/m + 1`` (eq. 45).
    In ``w`` dimensions ``q = m (D - w + 1) / w - 1`` (3D: ``m (D - 2) / 3 - 1``,
    zero at eq. 46's ``D = 3/m + 2``; the derivation is in
    :class:`trisplit.engine.geometry.Geometry`'s 3D notes, docs/3d.md).

    Examples
    --------
    >>> compression_exponent(1.25, 8.0)
    0.0
    >>> round(compression_exponent(2.6, 5.0, w=3), 12)
    0.0
    """
    return _out(m * (np.asarray(D, dtype=float) - (w - 1.0)) / float(w) - 1.0)  # eq. (43)


def lambda_eq44(D: float, m: float, gamma: float, sigma0: float, d0: float, mu: float,
                n: float = 2.0, beta: float = BETA) -> float:
    """Eq. (44): ``Lambda = beta f**((1-D)/2) Gamma (2-D) m / ((1-mu) d0 sigma0**(m(D-1)/2))``.

    Parameters
    ----------
    D, m : float
        Fractal dimension and Weibull modulus.
    gamma : float
        Surface free energy, J/m^2.
    sigma0 : float
        Strength of a ``d0`` grain, Pa.
    d0 : float
        Initial grain size, m.
    mu : float
        ``(2/9) M (1 + 2 K0)``, eq. (18).
    n, beta : float
        Fragments per split (sets ``f`` through eqs. 31-32) and eq. (37)'s ``beta``.

    Examples
    --------
    >>> round(lambda_eq44(1.25, 8.0, 50.0, 50e6, 0.5e-3, 0.5), 5)  # the quartz case
    0.07806
    """
    f = float(f_constant(D, n))
    return (beta * f ** ((1.0 - D) / 2.0) * gamma * (2.0 - D) * m
            / ((1.0 - mu) * d0 * sigma0 ** (m * (D - 1.0) / 2.0)))  # eq. (44)


def lambda_normalised(D: float, m: float, gamma: float, sigma0: float, d0: float, mu: float,
                      n: float = 2.0, beta: float = BETA) -> float:
    """Eq. (43)-(44) with stress in units of ``sigma0``.

    ``-de/d ln sigma = Lambda_n (sigma/sigma0)**q`` with ``q`` from
    :func:`compression_exponent` and ``Lambda_n = Lambda sigma0**q``
    ``= beta f**((1-D)/2) Gamma (2-D) m / ((1-mu) d0 sigma0)``: dimensionless
    for any ``D``, and equal to :func:`lambda_eq44` when ``D = 2/m + 1``.

    Examples
    --------
    >>> round(lambda_normalised(1.25, 8.0, 50.0, 50e6, 0.5e-3, 0.5), 5)
    0.07806
    """
    f = float(f_constant(D, n))
    return beta * f ** ((1.0 - D) / 2.0) * gamma * (2.0 - D) * m / ((1.0 - mu) * d0 * sigma0)


def compression_rate(sigma, D: float, m: float, gamma: float, sigma0: float, d0: float,
                     mu: float, n: float = 2.0):
    """Eq. (43): ``-de/d ln sigma`` at normalised stress ``sigma`` (units of ``sigma0``).

    Examples
    --------
    >>> lam = lambda_normalised(1.25, 8.0, 50.0, 50e6, 0.5e-3, 0.5)
    >>> bool(np.allclose(compression_rate([1.0, 4.0], 1.25, 8.0, 50.0, 50e6, 0.5e-3, 0.5), lam))
    True
    """
    lam = lambda_normalised(D, m, gamma, sigma0, d0, mu, n)
    return _out(lam * np.power(np.asarray(sigma, dtype=float), compression_exponent(D, m)))  # eq. (43)


def lambda_eq41(A: float, D: float, m: float, gamma: float, sigma0: float, d0: float,
                mu: float, vs: float, n: float = 2.0, beta: float = BETA) -> float:
    """Eq. (41) before eq. (36) replaces ``Vs``: the coefficient of ``-de/d ln sigma``.

    ``-de/d ln sigma = Lambda_41 (sigma/sigma0)**q`` with ``A`` the measured
    intercept of ``N(L > d) = A (d/d0)**-D`` (a count) and ``vs`` the true
    solid area in units of ``d0**2`` (``nx ny`` for the specimen):
    ``Lambda_41 = beta f**((1-D)/2) Gamma A D m / (2 vs (1-mu) sigma0 d0)``.
    :func:`lambda_normalised` is this with ``vs`` from eq. (36),
    ``A D / (2 (2-D))``.

    Examples
    --------
    >>> A, D = 20.0, 1.4
    >>> vs36 = A * D / (2 * (2 - D))
    >>> l41 = lambda_eq41(A, D, 5.0, 50.0, 50e6, 0.5e-3, 0.5, vs36)
    >>> bool(np.isclose(l41, lambda_normalised(D, 5.0, 50.0, 50e6, 0.5e-3, 0.5)))
    True
    """
    f = float(f_constant(D, n))
    return (beta * f ** ((1.0 - D) / 2.0) * gamma * A * D * m
            / (2.0 * vs * (1.0 - mu) * sigma0 * d0))  # eq. (41)


def mean_rate_factor(q: float, lo: float, hi: float) -> float:
    """Mean of ``sigma**q`` over ``ln sigma`` in ``[ln lo, ln hi]``.

    A slope of e against ln sigma fitted over that range sees roughly
    ``Lambda_n`` times this factor when the local rate is ``Lambda_n sigma**q``.

    Examples
    --------
    >>> mean_rate_factor(0.0, 1.0, 4.0), round(mean_rate_factor(1.0, 1.0, math.e), 6)
    (1.0, 1.718282)
    """
    if abs(q) < 1e-12:
        return 1.0
    return (hi**q - lo**q) / (q * math.log(hi / lo))


def linear_D_2d(m):
    """Eq. (45): the ``D`` that makes e-ln sigma straight in 2D, ``2/m + 1``.

    Examples
    --------
    >>> linear_D_2d(8.0)
    1.25
    """
    return _out(2.0 / np.asarray(m, dtype=float) + 1.0)  # eq. (45)


def linear_D_3d(m):
    """Eq. (46): the same in 3D (``w = 3``), ``3/m + 2``.

    Examples
    --------
    >>> linear_D_3d(6.0)
    2.5
    """
    return _out(3.0 / np.asarray(m, dtype=float) + 2.0)  # eq. (46)


def toughness_exponent(D, m: float):
    """Eq. (47): ``Lambda ~ Gamma**(1 - m (D-1)/4)`` when ``sigma0 ~ sqrt(Gamma)``.

    On the linear line ``D = 2/m + 1`` this is ``1/2`` (eq. 48).

    Examples
    --------
    >>> round(toughness_exponent(linear_D_2d(5.0), 5.0), 12)
    0.5
    """
    return _out(1.0 - m * (np.asarray(D, dtype=float) - 1.0) / 4.0)  # eq. (47)


def uniformity_limit(D, low: float = 10.0, high: float = 60.0):
    """``U = d60/d10`` of the final mass distribution of eq. (36).

    With ``M(L < d) ~ d**(2-D)`` up to ``d0`` (no lower cut-off), the fraction
    finer than ``d`` is ``(d/d0)**(2-D)``, so ``U = (60/10)**(1/(2-D))``: the
    constant Fig. 5(f) tends to (a consequence of eq. 36, not a number the
    paper prints).

    Examples
    --------
    >>> round(uniformity_limit(1.5), 6)  # 6**2
    36.0
    """
    return _out(np.power(high / low, 1.0 / (2.0 - np.asarray(D, dtype=float))))


def watershed_a(size_ratio: float = 2.0, C: int = 3) -> float:
    """Eq. (49): the ``a`` at which a grain and its finer neighbour are equally likely to split.

    The grain has coordination ``C + 1``, its neighbour size ``1/size_ratio``
    of it and coordination ``C``: ``a = 2 ln(size_ratio) / ln((C-1)/(C-2))``.

    The paper's case (``d`` against ``d/2``, ``C = 3``) gives ``a = 2``.
    One GRANALOGY split shrinks a grain by ``sqrt 2``, for which the same
    balance gives ``a = 1``.

    Examples
    --------
    >>> watershed_a(), round(watershed_a(math.sqrt(2)), 12)
    (2.0, 1.0)
    """
    return 2.0 * math.log(size_ratio) / math.log((C - 1.0) / (C - 2.0))  # eq. (49)


def quartz_lambda(**changes) -> float:
    """Eq. (44) with the paper's quartz substitution (:data:`QUARTZ`), optionally changed.

    Examples
    --------
    >>> round(quartz_lambda(), 4), round(quartz_lambda(mu=2 / 9 * 2.2), 4)
    (0.0781, 0.0764)
    """
    p = {**QUARTZ, **changes}
    return lambda_eq44(p["D"], p["m"], p["gamma"], p["sigma0"], p["d0"], p["mu"])
