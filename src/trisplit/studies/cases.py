"""The paper's cases and the numbers measured on each run (for :mod:`trisplit.studies.reproduce`).

Cases (``m``, ``a``; stress to ``sigma_max = 4``; grain caps bound the
exploding ones, and the report says where a cap stopped a run):

1. Figs. 5 and 6: (5, 5) and (5, 4).
2. ``m`` at fixed ``a = 5``: ``m = 5, 8, 10``.
3. ``a`` from 2 to 8 at ``m = 5`` (section 5, eq. 49).
4. The quartz case of section 4: ``m = 8``, ``a = 8``, ``mu = 0.5``.
5. Uniformity: (5, 5) and (5, 4) continued to ``sigma_max = 8``.

Examples
--------
>>> CASES["m5_a4"].a, CASES["quartz"].material
(4.0, (('K0', 0.625),))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis import theory
from trisplit.model.run import simulate
from trisplit.model.scene import Scene, load_scene

__all__ = ["Case", "CASES", "A_VALUES", "QUICK", "EQUAL_DEPTH", "LAMBDA_FROM", "measure", "run_case"]

#: Fixed fit levels 0..EQUAL_DEPTH for comparing D across m at equal depth.
EQUAL_DEPTH = 12
#: Stress from which the e-ln sigma line is fitted: curve C, sigma/sigma0 ~ 1
#: (the one definition, :data:`trisplit.analysis.compression.FIT_FROM`).
LAMBDA_FROM = analysis.FIT_FROM


@dataclass(frozen=True)
class Case:
    """One parameter set run over seeds."""

    name: str
    m: float
    a: float
    sigma_max: float = 4.0
    max_grains: int | None = None
    material: tuple = ()  # extra (key, value) material overrides

    def scene(self, base: Scene, seed: int) -> Scene:
        """``base`` with this case's material and loading, ``seed``, and no files."""
        return base.replace(seed=seed, material={"m": self.m, "a": self.a, **dict(self.material)},
                            loading={"sigma_max": self.sigma_max, "max_grains": self.max_grains},
                            output={"geometry": False, "state": False, "figures": False})


#: The ``a`` of the section-5 cases at ``m = 5``.
A_VALUES = (2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 7.0, 8.0)
#: Every case of the reproduction, by name.
CASES = {
    **{f"m5_a{a:g}": Case(f"m5_a{a:g}", 5.0, a, max_grains=400_000) for a in A_VALUES},
    "m8_a5": Case("m8_a5", 8.0, 5.0, max_grains=600_000),
    "m10_a5": Case("m10_a5", 10.0, 5.0, max_grains=600_000),
    # K0 = 0.625 makes mu = 2/9 (1 + 2 K0) = 0.5 exactly, the paper's quartz value
    "quartz": Case("quartz", 8.0, 8.0, max_grains=600_000, material=(("K0", 0.625),)),
    "m5_a5_long": Case("m5_a5_long", 5.0, 5.0, sigma_max=8.0, max_grains=1_500_000),
    "m5_a4_long": Case("m5_a4_long", 5.0, 4.0, sigma_max=8.0, max_grains=1_500_000),
}
#: Stress reached per case in a quick (smoke) reproduction.
QUICK = {"m5_a5": 1.6, "m5_a4": 1.6, "m5_a2": 1.6, "m5_a8": 1.6, "m8_a5": 1.3, "quartz": 1.3,
         "m5_a5_long": 2.0}


def _equal_depth_D(level_counts: np.ndarray, depth: int = EQUAL_DEPTH) -> float:
    """D over levels 0..depth at the first increment whose default fit range reaches ``depth``."""
    for row in level_counts:
        if int(np.argmax(row)) - 1 >= depth:
            return analysis.fractal_dimension(row, 0, depth, skip_empty=True).D
    return float("nan")


def _theory_slope(fit, mat, sig, vs) -> float:
    """Eq. (44) (``vs`` None) or eq. (41) with the true ``vs``, averaged like :func:`measure`'s fit."""
    if not (1.0 < fit.D < 2.0) or sig.size == 0 or sig[-1] <= LAMBDA_FROM:
        return float("nan")
    args = (mat.m, mat.gamma, mat.sigma0 * 1e6, mat.d0 * 1e-3, mat.mu)
    lam = (theory.lambda_normalised(fit.D, *args) if vs is None
           else theory.lambda_eq41(fit.A, fit.D, *args, vs))
    q = theory.compression_exponent(fit.D, mat.m)
    return lam * theory.mean_rate_factor(q, LAMBDA_FROM, float(sig[-1]))


def measure(result) -> dict:
    """The per-run numbers the report aggregates over seeds."""
    s = result.series
    sc = result.scene
    fit = analysis.fractal_dimension(result.state.level_counts, skip_empty=True)
    snaps = result.recorder.snapshots
    mat = sc.material
    sig, e, U = s["sigma"], s["voids_ratio"], s["uniformity"]
    every = sc.output.snapshot_every
    U_snap = [float(U[sn.increment - 1]) for sn in snaps]
    return {
        "seed": sc.seed, "grains": int(result.state.n_leaves), "sigma_end": float(sig[-1]),
        "stop": result.reason, "D": fit.D, "A": fit.A, "levels": list(fit.levels), "r2": fit.r2,
        "D_equal_depth": _equal_depth_D(s["level_counts"]),
        "spacing": analysis.spacing_slope(sig, s["level_counts"], LAMBDA_FROM),
        "Lambda": analysis.compression_index(sig, e, LAMBDA_FROM),
        "q": analysis.compression_exponent(sig, e, LAMBDA_FROM, every=every),
        "Lambda_eq44": _theory_slope(fit, mat, sig, None),
        "Lambda_eq41": _theory_slope(fit, mat, sig, sc.specimen.nx * sc.specimen.ny),
        "e_end": float(e[-1]), "U_end": float(U[-1]),
        "e_curve": [[float(x), float(y)] for x, y in zip(sig[::every // 7 or 1], e[::every // 7 or 1])],
        "snapshots": [{"label": sn.label, "sigma": sn.sigma, "A": f.A, "D": f.D, "U": u,
                       "levels": list(f.levels)}
                      for sn, f, u in zip(snaps, analysis.fractal_fits([x.level_counts for x in snaps], True),
                                          U_snap)],
    }


def run_case(case: Case, seeds, base: Scene | None = None, on_run=None) -> list[dict]:
    """Run ``case`` for each seed and :func:`measure` it."""
    base = base or load_scene()
    out = []
    for seed in seeds:
        r = simulate(case.scene(base, seed))
        out.append(measure(r))
        if on_run is not None:
            on_run(case, seed, r)
    return out
