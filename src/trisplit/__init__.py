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

from importlib import import_module as _import_module
from importlib import metadata as _metadata

# name -> the module that defines it. Loaded on first use (PEP 562), so that
# ``import trisplit.io.export`` does not load the engine's numba kernels and
# ``import trisplit`` stays fast; ``dir(trisplit)`` and ``__all__`` list them all.
_WHERE = {
    "load_scene": "trisplit.model.scene", "Scene": "trisplit.model.scene",
    "simulate": "trisplit.model.run", "Run": "trisplit.model.run",
    "Simulation": "trisplit.model.simulation",
    "open_run": "trisplit.io.run_reader", "RunDir": "trisplit.io.rundir",
    "export": "trisplit.api", "validate": "trisplit.api", "fit": "trisplit.api",
    "register_rule": "trisplit.engine.rules", "RULES": "trisplit.engine.rules",
    "TrisplitError": "trisplit.errors", "SceneError": "trisplit.errors",
    "RunDirError": "trisplit.errors", "DepthLimitError": "trisplit.errors",
    "CapacityError": "trisplit.errors",
}

try:
    __version__ = _metadata.version("trisplit")
except _metadata.PackageNotFoundError:  # a source tree on sys.path, not installed
    __version__ = "0.2.0"

__all__ = ["__version__", *_WHERE]


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(_import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'trisplit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
