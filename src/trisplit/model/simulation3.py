"""What :class:`~trisplit.model.simulation.Simulation` builds when ``[specimen] dim = 3``."""

from __future__ import annotations

from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.loading3 import run_increment3
from trisplit.engine3d.records3 import Recorder3
from trisplit.engine3d.rules3 import make_rule3
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.model.run3 import Run3

__all__ = ["setup3"]


def setup3(sim, scene, budget) -> None:
    """Give ``sim`` a 3D state (under ``budget``), rule (eq. 13, ``w = 3``), recorder, loop and run class."""
    sp, lo = scene.specimen, scene.loading
    sim.state = Grains3(Specimen3(sp.nx, sp.ny, sp.nz, sp.boundary), capacity=lo.max_grains,
                        budget=budget)
    sim.rule = make_rule3(scene)
    sim.recorder = Recorder3(scene.output.snapshot_every, scene.output.geometry)
    sim._run_increment, sim._run_class = run_increment3, Run3
