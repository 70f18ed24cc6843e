"""Every comminution model of :mod:`trisplit.engine.rules` on one specimen, side by side.

:func:`compare_rules` runs each rule from the same scene to the same grain
count (``loading.max_grains``; the stress ceiling is lifted so that every
rule stops there, at the first increment reaching it) over a few seeds and
reduces each run to

* its number distribution ``N(L >= d)`` and grading (% finer by mass),
* ``D`` by the package's fit of eq. (25) (:func:`trisplit.analysis.measures.fractal_dimension`,
  levels 0 to the one coarser than the most populous) and ``D_tail``, the
  same fit over the ``window`` levels just coarser than the most populous
  one: the start is a uniform array, so the coarse levels carry a transient
  that the finer, self-similar part of a distribution has outgrown (either
  is reported only if ``0 < D <= 2``, the range a 2D fractal can have),
* Gilvarry's eq. (2), ``Phi(L < d) = 1 - exp(-d/x)``, fitted by least squares
  to the mass-finer points ``(d_k, Phi(L <= d_k))`` (:func:`gilvarry_fit`),
* the number of full-size (level 0) grains left: the scavenging of large
  grains that section 5 expects when size dominates coordination.

:func:`write_comparison` draws the figure and writes the table; the CLI's
``trisplit compare`` calls both.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trisplit.analysis import measures as analysis
from trisplit.analysis.theory import fractal_dimension_from_p
from trisplit.engine.rules import RULE_SOURCES, RULES
from trisplit.errors import TrisplitError
from trisplit.io.files import atomic_write
from trisplit.model.run import simulate
from trisplit.model.scene import Scene
from trisplit.plots.common import save_as

__all__ = ["RuleRuns", "compare_rules", "gilvarry_fit", "gilvarry_fraction",
           "tail_dimension", "table", "write_comparison", "FIGURE", "TABLE"]

FIGURE = Path("figures") / "compare_rules.png"
TABLE = Path("compare_rules.md")

# what the literature gives beside each rule's measured D
_THEORY = {
    "paper": "1.36 (paper Fig. 5, a = 5)",
    "weibull": "none: large grains scavenged (section 5, a << 2)",
    "epstein": "none: log-normal (Epstein 1949)",
    "palmer-sanderson": "eq. (29): {ps:.3f}",
    "sammis": "3D 2.58; 2D cut 2.58 - 1 = 1.58",
}


def gilvarry_fraction(d, x: float) -> np.ndarray:
    """Eq. (2): ``Phi(L < d) = 1 - exp(-d/x)``.

    Examples
    --------
    >>> round(float(gilvarry_fraction(1.0, 1.0)), 4)
    0.6321
    """
    return -np.expm1(-np.asarray(d, dtype=np.float64) / x)


def gilvarry_fit(counts: np.ndarray) -> tuple[float, float]:
    """Least-squares ``x`` (units of ``d0``) of eq. (2) on the grading points.

    The points are ``(d_k, Phi(L <= d_k))`` for every level from 0 to the
    finest present. ``ln x`` is found on a grid and refined by golden-section
    search; the cost has one minimum in practice.

    Returns
    -------
    x, rms : float
        The flaw spacing of eq. (2) and the RMS misfit in fraction finer.

    Examples
    --------
    >>> d = analysis.sizes(30)
    >>> mass = np.diff(np.concatenate([[0.0], gilvarry_fraction(d, 0.05)[::-1]]))[::-1]
    >>> x, rms = gilvarry_fit(mass * 2.0 ** np.arange(30))  # grains by level from eq. (2) itself
    >>> round(x, 4), rms < 1e-6
    (0.05, True)
    """
    counts = np.asarray(counts, dtype=np.float64)
    present = np.flatnonzero(counts)
    if present.size == 0:
        return float("nan"), float("nan")
    n = int(present[-1]) + 1
    d = analysis.sizes(n)
    phi = analysis.percent_finer_by_mass(counts)[:n] / 100.0

    def cost(lnx):
        return float(np.mean((phi - gilvarry_fraction(d, np.exp(lnx))) ** 2))

    grid = np.linspace(np.log(d[-1]) - 5.0, 5.0, 201)
    i = int(np.argmin([cost(g) for g in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    golden = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(60):
        a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
        if cost(a) < cost(b):
            hi = b
        else:
            lo = a
    lnx = 0.5 * (lo + hi)
    return float(np.exp(lnx)), float(np.sqrt(cost(lnx)))


def _planar(D: float) -> float:
    """``D`` if it can be a 2D fractal dimension, else NaN.

    A 2D fractal has ``0 < D <= 2`` (section 4 after eq. 29); a value
    outside is a fit through a hump, not a power law.
    """
    return D if 0.0 < D <= 2.0 else float("nan")


def tail_dimension(counts: np.ndarray, window: int = 8) -> float:
    """``D`` of eq. (25) over the ``window`` levels just coarser than the most populous one.

    NaN if fewer than three such levels exist.

    Examples
    --------
    >>> n = np.round(10 * 2 ** (0.6 * np.arange(14)))
    >>> counts = np.append(np.diff(n, prepend=0), n[-1])  # most populous last
    >>> round(tail_dimension(counts), 2)
    1.2
    """
    counts = np.asarray(counts)
    last = int(np.argmax(counts)) - 1
    return _planar(analysis.fractal_dimension(counts, max(0, last - window + 1), last).D)


@dataclass
class RuleRuns:
    """One rule's runs at a matched grain count (one entry per seed)."""

    rule: str
    params: dict
    seeds: list[int]
    counts: list[np.ndarray] = field(repr=False)
    sigma: list[float]

    @property
    def grains(self) -> np.ndarray:
        """Grains at the end of each run."""
        return np.array([int(c.sum()) for c in self.counts])

    def _each(self, fn) -> np.ndarray:
        return np.array([fn(c) for c in self.counts], dtype=np.float64)

    @property
    def D(self) -> np.ndarray:
        """Eq. (25) fit per run (NaN outside ``0 < D <= 2``)."""
        return self._each(lambda c: _planar(analysis.fractal_dimension(c).D))

    @property
    def D_tail(self) -> np.ndarray:
        """:func:`tail_dimension` per run."""
        return self._each(tail_dimension)

    @property
    def gilvarry(self) -> np.ndarray:
        """``(n_seeds, 2)``: ``x`` and RMS misfit per seed."""
        return np.array([gilvarry_fit(c) for c in self.counts])

    @property
    def full_size_left(self) -> np.ndarray:
        """Level-0 (full-size) grains left at the end of each run."""
        return np.array([int(c[0]) for c in self.counts])

    def mean_counts(self) -> np.ndarray:
        """Grains per level, averaged over the runs (shorter runs padded with 0)."""
        n = max(c.size for c in self.counts)
        return np.mean([np.pad(c, (0, n - c.size)) for c in self.counts], axis=0)

    def theory(self) -> str:
        """What the literature gives for this rule's D (the table's column)."""
        ps = float(fractal_dimension_from_p(self.params.get("p", 1.0)))
        return _THEORY.get(self.rule, "").format(ps=ps)


def compare_rules(scene: Scene | None = None, grains: int = 20000, seeds=(1, 2, 3),
                  rules=None, params: dict | None = None) -> list[RuleRuns]:
    """Run each rule from one scene to a matched grain count.

    ``rules`` defaults to all of :data:`trisplit.engine.rules.RULES`,
    ``scene`` to the paper's Fig. 5 scene; each run stops at the first
    increment reaching ``grains`` grains, once per seed of ``seeds``.

    ``params`` maps a rule name to ``[breakage]`` keys for it (e.g.
    ``{"epstein": {"p": 0.3}}``).

    Raises
    ------
    TrisplitError
        If ``grains`` is below 100, ``seeds`` is empty, or ``rules`` or
        ``params`` name an unknown rule (the message begins with the argument).
    SceneError
        If a rule's scene is invalid (e.g. ``breakage.p`` out of range).

    Examples
    --------
    >>> runs = compare_rules(grains=300, seeds=(1,), rules=["epstein"])
    >>> runs[0].rule, bool(runs[0].grains[0] >= 300)
    ('epstein', True)
    """
    scene = scene or Scene()
    params = params or {}
    _check_arguments(grains, seeds, rules, params)
    bases = [scene.replace(breakage={"rule": rule, "p": None, **params.get(rule, {})},
                           loading={"max_grains": grains, "sigma_max": 1e6},
                           output={"geometry": False, "state": False})
             for rule in rules or list(RULES)]  # every scene valid before any run
    out = []
    for base in bases:
        rule = base.breakage.rule
        counts, sigma = [], []
        for seed in seeds:
            result = simulate(base.replace(seed=seed))
            c = result.state.level_counts
            counts.append(c[: int(np.flatnonzero(c)[-1]) + 1].copy())
            sigma.append(float(result.recorder.sigma[-1]) if result.recorder.sigma else result.sigma_start)
        kept = {k: v for k, v in vars(base.breakage).items() if k != "rule" and v is not None}
        out.append(RuleRuns(rule, kept, list(seeds), counts, sigma))
    return out


def _check_arguments(grains, seeds, rules, params: dict) -> None:
    if isinstance(grains, bool) or not isinstance(grains, (int, np.integer)) or grains < 100:
        raise TrisplitError(f"expected an integer >= 100, got {grains!r}", argument="grains")
    if len(seeds) < 1 or not all(isinstance(s, (int, np.integer)) for s in seeds):
        raise TrisplitError(f"expected one or more integer seeds, got {seeds!r}", argument="seeds")
    unknown = [r for r in rules or [] if r not in RULES]
    if unknown or (rules is not None and not rules):
        raise TrisplitError(f"expected names from {list(RULES)}, got {unknown or rules!r}", argument="rules")
    unknown = [r for r in params if r not in RULES]
    if unknown:
        raise TrisplitError(f"expected rule names from {list(RULES)}, got {unknown}", argument="params")


NO_FIT = "no fit"  # what the table says where no run gives 0 < D <= 2


def _pm(values: np.ndarray, fmt: str = "{:.3f}") -> str:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return NO_FIT
    return fmt.format(v.mean()) + (" ± " + fmt.format(v.std(ddof=1)) if v.size > 1 else "")


def table(runs: list[RuleRuns]) -> str:
    """The comparison as a Markdown table, one row per rule.

    Values are mean ± sd over seeds; "no fit" where no run of the rule
    gives ``0 < D <= 2`` (no power law a 2D fractal can have), followed by
    a note saying so.
    """
    head = ("| rule | source | p | grains | sigma/sigma0 reached "
            "| D (eq. 25, levels 0 to one coarser than the most populous) "
            "| D tail (the 8 levels just coarser than the most populous) "
            "| D in theory / literature | Gilvarry x/d0 (eq. 2) "
            "| Gilvarry RMS misfit | full-size grains left |")
    rows = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in runs:
        g = r.gilvarry
        rows.append(
            f"| {r.rule} | {RULE_SOURCES.get(r.rule, '')} | {r.params.get('p', '-')} "
            f"| {_pm(r.grains.astype(float), '{:.0f}')} | {_pm(np.array(r.sigma), '{:.2f}')} "
            f"| {_pm(r.D)} | {_pm(r.D_tail)} | {r.theory()} | {_pm(g[:, 0], '{:.4f}')} "
            f"| {_pm(g[:, 1], '{:.3f}')} | {_pm(r.full_size_left.astype(float), '{:.1f}')} |")
    if any(not np.isfinite(r.D).any() for r in runs):
        rows += ["", f"{NO_FIT}: the eq. (25) fit gives no 0 < D <= 2 in any run of the rule "
                     "(no power-law range a 2D fractal can have)."]
    return "\n".join(rows) + "\n"


def _figure(runs: list[RuleRuns], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.6), layout="constrained")
    ax_n, ax_m = fig.subplots(1, 2)
    for i, r in enumerate(runs):
        color = f"C{i}"
        c = r.mean_counts()
        d = analysis.sizes(c.size)
        pct = analysis.percent_larger(c)
        ok = pct > 0
        ax_n.plot(d[ok], pct[ok], "o-", ms=3, color=color,
                  label=f"{r.rule}: D = {_pm(r.D, '{:.2f}')}, tail {_pm(r.D_tail, '{:.2f}')}")
        finer = analysis.percent_finer_by_mass(c)
        x = float(np.nanmean(r.gilvarry[:, 0]))
        ax_m.semilogx(d, finer, "o-", ms=3, color=color, base=2, label=f"{r.rule}")
        dd = np.exp2(np.linspace(np.log2(d[-1]) - 1, 0, 200))
        ax_m.semilogx(dd, 100 * gilvarry_fraction(dd, x), "--", lw=1, color=color, base=2,
                      label=f"  eq. (2), x = {x:.3g} d0")
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ax_n.set_xscale("log", base=2)
    ax_n.set_yscale("log", base=10)
    ax_n.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g} %"))
    ax_n.yaxis.set_minor_formatter(NullFormatter())
    n = int(min(r.grains.min() for r in runs))
    ax_n.set(xlabel="d / d0", ylabel="% by number of grains of size >= d (log scale)",
             title=f"(a) number distributions, each run stopped at >= {n} grains")
    ax_m.set(xlabel="d / d0", ylabel="% finer by mass", ylim=(0, 100),
             title="(b) mass distributions; dashed: Gilvarry eq. (2) fits")
    ax_n.legend(fontsize=8)
    ax_m.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (ax_n, ax_m):
        ax.grid(True, which="both", alpha=0.3)
    save_as(fig, path, dpi=90)


def write_comparison(runs: list[RuleRuns], out: str | Path) -> dict[str, Path]:
    """Write the figure, the table and the per-seed numbers; return their paths.

    The files are ``out/figures/compare_rules.png``, ``out/compare_rules.md``
    and ``out/compare_rules.json``, each written atomically.
    """
    out = Path(out)
    paths = {"figure": out / FIGURE, "table": out / TABLE, "json": out / "compare_rules.json"}
    _figure(runs, paths["figure"])
    atomic_write(paths["table"], table(runs).encode())
    data = [{"rule": r.rule, "params": r.params, "seeds": r.seeds, "sigma": r.sigma,
             "grains": r.grains.tolist(), "D": r.D.tolist(), "D_tail": r.D_tail.tolist(),
             "gilvarry_x": r.gilvarry[:, 0].tolist(), "gilvarry_rms": r.gilvarry[:, 1].tolist(),
             "full_size_left": r.full_size_left.tolist(),
             "level_counts": [c.tolist() for c in r.counts]} for r in runs]
    atomic_write(paths["json"], (json.dumps(data, indent=1, allow_nan=True) + "\n").encode())
    return paths
