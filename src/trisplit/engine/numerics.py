"""The package's float tolerances, each defined once.

Exact work (the lattice, contacts) needs none; these are for the few places
where a float decides a discrete outcome.

Examples
--------
>>> beyond(4.0 * (1 + 1e-13), 4.0), beyond(4.0 * (1 + 1e-9), 4.0)
(False, True)
>>> floor_count(2.9999999999), floor_count(2.5)
(3, 2)
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STRESS_RTOL", "FLOOR_SLACK", "beyond", "in_range", "floor_count"]

STRESS_RTOL = 1e-12
"""Relative slack of a stress limit: ``sigma`` within it of ``sigma_max`` has reached it."""

FLOOR_SLACK = 1e-9
"""Added before ``floor`` when a count of steps is computed from logs, so that
``log(b) / log(a)`` landing just below an integer does not lose a step."""


def beyond(sigma: float, limit: float) -> bool:
    """Whether ``sigma`` lies past ``limit`` (a stop: ``sigma_max``)."""
    return sigma > limit * (1.0 + STRESS_RTOL)


def in_range(sigma: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Mask of ``lo <= sigma <= hi`` with :data:`STRESS_RTOL` slack at both ends."""
    sigma = np.asarray(sigma, float)
    return (sigma >= lo * (1.0 - STRESS_RTOL)) & (sigma <= hi * (1.0 + STRESS_RTOL))


def floor_count(x: float) -> int:
    """``floor(x)``, forgiving ``x`` a rounding error just below an integer."""
    return int(math.floor(x + FLOOR_SLACK))
