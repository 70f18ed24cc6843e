"""The engine's names a scene chooses among, importable without numba.

The scene schema (:mod:`trisplit.model.scene`) checks its choices against
these; the modules that implement them (:mod:`trisplit.engine.loading`,
:mod:`trisplit.engine.sampler`, :mod:`trisplit.engine.specimen`) import them
from here, so reading a scene does not compile or load a kernel. The rule
names live in :data:`trisplit.engine.rules.RULES` (numba-free too), read
when a scene is checked, so :func:`~trisplit.engine.rules.register_rule`
adds to them.
"""

from __future__ import annotations

__all__ = ["SCHEMES", "SAMPLERS", "PATTERNS", "BOUNDARIES"]

SCHEMES = ("paper", "quenched")
SAMPLERS = ("per-class", "per-grain")
PATTERNS = ("alike", "alternating")
BOUNDARIES = ("walls", "periodic")
