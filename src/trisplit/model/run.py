"""One run in memory: scene -> specimen -> rule -> loading -> records.

:func:`simulate` runs a scene and returns a :class:`Run`; nothing is
written. Files are :mod:`trisplit.io.rundir`'s business.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.engine.breakage import start_stress
from trisplit.engine.grains import Grains
from trisplit.engine.loading import Loading, crush, stress_at
from trisplit.engine.memory import Budget
from trisplit.engine.numerics import beyond, floor_count
from trisplit.engine.records import Recorder
from trisplit.engine.rules import make_rule
from trisplit.engine.specimen import Specimen
from trisplit.model.scene import Scene

__all__ = ["Run", "RunResult", "simulate", "n_increments"]


@dataclass(eq=False)
class Run:
    """A finished run: its scene, final state, records and the numbers of ``summary.json``.

    ``summary`` (a dict, the content of ``summary.json``), ``series`` (numpy
    columns of ``series.csv`` plus the per-level arrays), ``levels`` (the
    counts per level at each snapshot) and ``snapshots`` are computed once,
    on first use.
    """

    scene: Scene
    state: Grains
    recorder: Recorder
    reason: str
    sigma_start: float
    wall_time: float

    @property
    def snapshots(self) -> list:
        """The snapshots ``A, B, C, ...`` (:class:`~trisplit.engine.records.Snapshot`)."""
        return self.recorder.snapshots

    @cached_property
    def levels(self) -> dict[str, np.ndarray]:
        """Counts per level at each snapshot: ``snapshot`` labels, ``increment``,
        ``sigma`` and ``counts`` (snapshots x levels, zero-padded)."""
        snaps = self.snapshots
        width = max([sn.level_counts.size for sn in snaps] + [0])
        counts = np.zeros((len(snaps), width), np.int64)
        for i, sn in enumerate(snaps):
            counts[i, : sn.level_counts.size] = sn.level_counts
        return {"snapshot": np.array([sn.label for sn in snaps], dtype=str),
                "increment": np.array([sn.increment for sn in snaps], np.int64),
                "sigma": np.array([sn.sigma for sn in snaps], np.float64), "counts": counts}

    @cached_property
    def series(self) -> dict[str, np.ndarray]:
        """Per-increment columns of ``series.csv`` (plus the per-level arrays)."""
        arr = self.recorder.arrays()
        surface = analysis.new_surface(arr["level_splits"])
        sp = self.scene.specimen
        arr["new_surface"] = surface
        arr["voids_ratio"] = analysis.voids_ratio(surface, arr["sigma"], sp.nx * sp.ny,
                                                  self.scene.material)
        arr["uniformity"] = analysis.uniformity(arr["level_counts"]) if len(surface) else surface
        return arr

    @cached_property
    def summary(self) -> dict:
        """The content of ``summary.json``."""
        s = self.series
        counts = self.state.level_counts
        fit = analysis.fractal_dimension(counts)
        deepest = int(np.flatnonzero(counts)[-1]) if counts.any() else 0
        last = lambda key, default: float(s[key][-1]) if len(s[key]) else default  # noqa: E731
        return {
            "grains": int(self.state.n_leaves),
            "sigma": last("sigma", self.sigma_start),
            "sigma_start": self.sigma_start,
            "increments": int(len(s["increment"])),
            "splits": int(s["splits"].sum()),
            "rounds": int(s["rounds"].sum()),
            "fractal_dimension": fit.D,
            "fractal_intercept": fit.A,
            "fractal_levels": list(fit.levels),
            "fractal_r2": fit.r2,
            "compression_index": analysis.compression_index(s["sigma"], s["voids_ratio"]),
            "compression_exponent": analysis.compression_exponent(
                s["sigma"], s["voids_ratio"], every=self.scene.output.snapshot_every),
            "spacing_slope": analysis.spacing_slope(s["sigma"], s["level_counts"]),
            "voids_ratio": last("voids_ratio", self.scene.material.e0),
            "uniformity": last("uniformity", 1.0),
            "deepest_level": deepest,
            "level_counts": [int(c) for c in counts[: deepest + 1]],
            "stop_reason": self.reason,
            "seed": self.scene.seed,
            "scene": self.scene.to_dict(),
            "lattice_scale_exponent": self.state.S,
        }


def n_increments(scene: Scene) -> int:
    """Increments a run takes to reach ``sigma_max`` (eq. 23)."""
    lo = scene.loading
    s0 = start_stress(scene.material.m, lo.start_survival)
    if lo.sigma_max < s0:
        return 0
    n = floor_count(math.log(lo.sigma_max / s0) / math.log1p(lo.dlnsigma)) + 1
    # the loop's own stop test decides (trisplit.engine.numerics.beyond)
    while n > 0 and beyond(stress_at(n, s0, lo.dlnsigma), lo.sigma_max):
        n -= 1
    while not beyond(stress_at(n + 1, s0, lo.dlnsigma), lo.sigma_max):
        n += 1
    return min(n, lo.max_increments) if lo.max_increments else n


def _budget(scene: Scene) -> Budget:
    return Budget(scene.output.max_memory_gb)


@dataclass
class _Parts:
    """A run set up and not yet loaded: what :func:`crush` is called with."""

    scene: Scene
    state: Grains
    rule: object
    loading: Loading
    rng: np.random.Generator
    recorder: Recorder
    sigma_start: float
    first_increment: int = 1
    elapsed: float = 0.0

    @classmethod
    def fresh(cls, scene: Scene) -> _Parts:
        sp, lo = scene.specimen, scene.loading
        specimen = Specimen(sp.nx, sp.ny, sp.pattern, sp.boundary)
        state = Grains(specimen, capacity=lo.max_grains, budget=_budget(scene))
        rule = make_rule(scene)  # [breakage] rule, trisplit.engine.rules
        recorder = Recorder(scene.output.snapshot_every, scene.output.geometry)
        loading = Loading(lo.start_survival, lo.dlnsigma, lo.stop_fraction, lo.sigma_max,
                          lo.max_grains, lo.max_increments, lo.scheme)
        return cls(scene, state, rule, loading, np.random.default_rng(scene.seed), recorder,
                   rule.start_stress(lo.start_survival))

    def crush(self, observers: tuple = ()) -> Run:
        t0 = time.perf_counter()
        reason = crush(self.state, self.rule, self.loading, self.rng, self.sigma_start,
                       (self.recorder, *observers), self.first_increment)
        return self.result(reason, t0)

    def result(self, reason: str, t0: float) -> Run:
        return Run(self.scene, self.state, self.recorder, reason, self.sigma_start,
                         self.elapsed + time.perf_counter() - t0)


def simulate(scene: Scene, observers: tuple = ()) -> Run:
    """Run a scene in memory; no files."""
    return _Parts.fresh(scene).crush(observers)


RunResult = Run  # the 0.1 name
