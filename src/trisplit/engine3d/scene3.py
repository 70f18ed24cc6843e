"""The scene checks that hold when ``[specimen] dim = 3`` (called by ``check_scene``)."""

from __future__ import annotations

from trisplit.engine.rules import SELECTING_RULES, STRESS_FREE_RULES
from trisplit.engine3d.lattice3 import max_level3, scale_exponent3
from trisplit.engine3d.rules3 import RULES3
from trisplit.engine3d.specimen3 import check_periodic3
from trisplit.errors import SceneError

__all__ = ["check_scene3"]


def check_scene3(scene) -> None:
    """Refuse what the 3D engine does not do, naming the key (thin periodic boxes too).

    Examples
    --------
    >>> from trisplit.model.scene import Scene
    >>> Scene.from_dict({"specimen": {"dim": 3, "nz": 2}}).specimen.nz
    2
    >>> Scene.from_dict({"specimen": {"dim": 3, "pattern": "alternating"}})
    Traceback (most recent call last):
    ...
    trisplit.errors.SceneError: specimen.pattern: expected 'alike' when dim = 3 (every ...
    """
    sp, lo = scene.specimen, scene.loading
    check_periodic3(sp.nx, sp.ny, sp.nz, sp.boundary)
    if sp.pattern != "alike":
        raise SceneError(f"specimen.pattern: expected 'alike' when dim = 3 (every cube is cut "
                         f"around the same diagonal), got {sp.pattern!r}")
    rule = scene.breakage.rule
    if rule not in RULES3:
        raise SceneError(f"breakage.rule: expected one of {list(RULES3)} when dim = 3, got "
                         f"{rule!r}")
    if rule in SELECTING_RULES and lo.scheme != "paper":
        raise SceneError(f"loading.scheme: rule {rule!r} chooses its grains itself, so "
                         f"expected 'paper', got {lo.scheme!r}")
    if rule in STRESS_FREE_RULES and lo.max_grains is None and lo.max_increments is None:
        raise SceneError(f"loading.max_grains, loading.max_increments: rule {rule!r} grows "
                         f"without bound, expected at least one of them, got neither")
    if getattr(lo, "sampler", "per-grain") != "per-grain":
        raise SceneError(f"loading.sampler: expected 'per-grain' when dim = 3 (the per-class "
                         f"sampler splits 2D grains), got {lo.sampler!r}")
    deepest = max_level3(scale_exponent3(sp.nx, sp.ny, sp.nz))
    if lo.max_level is not None and lo.max_level > deepest:
        raise SceneError(f"loading.max_level: expected an integer <= {deepest} (the exact 3D "
                         f"lattice depth of a {sp.nx} x {sp.ny} x {sp.nz} specimen), "
                         f"got {lo.max_level}")
    if scene.material.mu >= 1.0:
        raise SceneError(f"material.M, material.K0: the work equation (20) needs "
                         f"mu = 2/9 M (1 + 2 K0) < 1, got mu = {scene.material.mu:.4g}")
