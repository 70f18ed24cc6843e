"""trisplit: fractal crushing of granular materials (the GRANALOGY model, 1996).

The public API; everything else is reachable through the subpackages, which
follow the data: :mod:`trisplit.engine` (lattice, grains, contacts, rules,
loading), :mod:`trisplit.model` (scenes, the simulation), :mod:`trisplit.analysis`,
:mod:`trisplit.io` (run directories, exports, validation), :mod:`trisplit.plots`,
:mod:`trisplit.studies` and :mod:`trisplit.cli`.

Examples
--------
>>> import trisplit as ts
>>> scene = ts.load_scene("paper_fig6", set={"material.m": 8, "loading.sigma_max": 1.5}, seed=3)
>>> run = ts.simulate(scene)          # in memory, nothing written
>>> bool(run.summary["grains"] == run.series["grains"][-1])
True
>>> sim = ts.Simulation(scene)        # or one stress increment at a time
>>> sim.step().increment
1
"""

from __future__ import annotations

from importlib import metadata as _metadata

from trisplit.api import export, validate
from trisplit.engine.rules import RULES, register_rule
from trisplit.errors import CapacityError, DepthLimitError, RunDirError, SceneError, TrisplitError
from trisplit.io.rundir import RunDir, open_run
from trisplit.model.run import Run, simulate
from trisplit.model.scene import Scene, load_scene
from trisplit.model.simulation import Simulation

try:
    __version__ = _metadata.version("trisplit")
except _metadata.PackageNotFoundError:  # a source tree on sys.path, not installed
    __version__ = "0.2.0"

__all__ = ["__version__", "load_scene", "Scene", "simulate", "Simulation", "Run", "open_run",
           "RunDir", "export", "validate", "register_rule", "RULES", "TrisplitError",
           "SceneError", "RunDirError", "DepthLimitError", "CapacityError"]
