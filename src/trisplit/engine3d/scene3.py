"""The scene checks that hold when ``[specimen] dim = 3`` (called by ``check_scene``)."""

from __future__ import annotations

from trisplit.engine.rules import RULE_DIMS
from trisplit.engine3d.specimen3 import check_periodic3
from trisplit.errors import SceneError

__all__ = ["check_scene3"]


def check_scene3(scene) -> None:
    """Refuse what the 3D engine does not do, naming the key (thin periodic boxes too).

    The checks every dimension shares (a rule and its scheme, the lattice
    depth, eq. 20's ``mu``, float64 arithmetic) follow in
    :func:`trisplit.model.scene_checks.check_scene`.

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
    sp = scene.specimen
    check_periodic3(sp.nx, sp.ny, sp.nz, sp.boundary)
    if sp.pattern != "alike":
        raise SceneError(f"specimen.pattern: expected 'alike' when dim = 3 (every cube is cut "
                         f"around the same diagonal), got {sp.pattern!r}")
    rule = scene.breakage.rule
    runs = [name for name, dims in RULE_DIMS.items() if 3 in dims]
    if rule not in runs:
        raise SceneError(f"breakage.rule: expected one of {runs} when dim = 3 (a rule registered "
                         f"with dims=(2, 3)), got {rule!r}")
