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
    **dict.fromkeys(("TrisplitError", "SceneError", "RunDirError", "DepthLimitError",
                     "CapacityError", "ExportError", "SweepError", "FitDataError"),
                    "trisplit.errors"),
}

__all__ = ["__version__", *_WHERE]


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("trisplit")
    except metadata.PackageNotFoundError:  # a source tree on sys.path, not installed
        return "0.2.0"


def __getattr__(name: str):
    if name == "__version__":  # importlib.metadata only when asked
        value = _version()
    elif name in _WHERE:
        value = getattr(_import_module(_WHERE[name]), name)
    else:
        raise AttributeError(f"module 'trisplit' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE, "__version__"})
