"""Scenes: what a run simulates and keeps, read from TOML and validated.

A scene has a top-level ``seed`` and five tables (``[breakage]`` is
optional: without it a scene runs the paper's rule, eq. 13). Stresses are normalised by
``sigma0``; ``sigma0`` is in MPa, ``d0`` in mm and ``gamma`` in J/m^2.

.. code-block:: toml

    seed = 1
    [specimen]
    nx = 5             # squares across
    ny = 5             # squares up
    pattern = "alike"  # or "alternating"
    boundary = "walls" # or "periodic"
    [material]
    m = 5.0            # Weibull modulus, eq. (5)
    a = 5.0            # coordination exponent a = alpha m, eqs. (13)-(14)
    sigma0 = 50.0      # MPa, strength of a d0 grain (section 4, quartz)
    d0 = 0.5           # mm
    gamma = 50.0       # J/m^2, surface free energy
    M = 1.0            # critical-state friction constant, eq. (15)
    K0 = 0.6           # lateral/axial stress ratio, eq. (18)
    e0 = 0.7           # initial voids ratio
    [loading]
    start_survival = 0.98  # eq. (21)
    dlnsigma = 0.01        # eq. (22); sigma *= 1 + dlnsigma, eq. (23)
    stop_fraction = 0.02   # the 2 % rule; 0 = until no grain breaks
    sigma_max = 4.0
    # max_grains, max_increments: optional stops
    # max_level or min_size (in d0): optional comminution limit, grains at
    # the limit no longer split (min_size -> the level of the smallest d_k >= it)

    [breakage]
    rule = "paper"         # or "weibull", "epstein", "palmer-sanderson", "sammis"
    # p: split probability of "epstein", "palmer-sanderson", "sammis"
    #    (absent: the rule's default, trisplit.engine.rules.DEFAULT_P); ignored by others
    [output]
    snapshot_every = 35    # increments between size-distribution snapshots
    geometry = true        # keep grain geometry at each snapshot
    state = true           # write the final per-grain columns (grains.npz)
    checkpoint_every = 0   # increments between checkpoints (0 = only by time)
    checkpoint_seconds = 60.0  # seconds between checkpoints (0 = only by count)
    # max_memory_gb: optional cap on the grain state (default: MemAvailable)
    figures = false        # draw Fig. 1, the Fig. 5/6 panels and Fig. 7 into figures/

Every value is checked when the scene is built; a bad one raises
:class:`~trisplit.errors.SceneError` naming the key, what was expected and
what was given.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from trisplit.engine.lattice import max_level, scale_exponent
from trisplit.engine.numerics import floor_count
from trisplit.engine.rules import DEFAULT_P, RULES, SELECTING_RULES, STRESS_FREE_RULES
from trisplit.engine.specimen import BOUNDARIES, PATTERNS
from trisplit.errors import SceneError

__all__ = ["Scene", "SpecimenKeys", "MaterialKeys", "LoadingKeys", "BreakageKeys", "OutputKeys",
           "load_scene", "default_scene_path", "parse_set", "min_size_level"]

_INF = float("inf")


def _num(lo=-_INF, hi=_INF, lo_open=False, hi_open=False, integer=False, optional=False):
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "integer": integer, "optional": optional}


def _describe(rule) -> str:
    kind = "an integer" if rule["integer"] else "a number"
    parts = []
    if rule["lo"] > -_INF:
        parts.append(f"{'>' if rule['lo_open'] else '>='} {rule['lo']:g}")
    if rule["hi"] < _INF:
        parts.append(f"{'<' if rule['hi_open'] else '<='} {rule['hi']:g}")
    text = kind + (" " + " and ".join(parts) if parts else "")
    return text + (" (or absent)" if rule["optional"] else "")


@dataclass(frozen=True)
class SpecimenKeys:
    nx: int = 5
    ny: int = 5
    pattern: str = "alike"
    boundary: str = "walls"


@dataclass(frozen=True)
class MaterialKeys:
    m: float = 5.0
    a: float = 5.0
    sigma0: float = 50.0
    d0: float = 0.5
    gamma: float = 50.0
    M: float = 1.0
    K0: float = 0.6
    e0: float = 0.7

    @property
    def mu(self) -> float:
        """``mu = (2/9) M (1 + 2 K0)``, eq. (18)-(20)."""
        return 2.0 / 9.0 * self.M * (1.0 + 2.0 * self.K0)


@dataclass(frozen=True)
class LoadingKeys:
    start_survival: float = 0.98
    dlnsigma: float = 0.01
    stop_fraction: float = 0.02
    sigma_max: float = 4.0
    max_grains: int | None = None
    max_increments: int | None = None
    max_level: int | None = None
    min_size: float | None = None
    scheme: str = "paper"

    @property
    def comminution_level(self) -> int | None:
        """The level at which grains stop splitting, from ``max_level`` and
        ``min_size`` (the stricter of the two); ``None`` if neither is set.

        ``min_size`` (in units of ``d0``) maps to the level of the smallest
        size ``d_k = 2**(-k/2)`` that is still ``>= min_size``.

        Examples
        --------
        >>> LoadingKeys(min_size=0.1).comminution_level   # d_6 = 0.125, d_7 = 0.088
        6
        """
        levels = [] if self.max_level is None else [self.max_level]
        if self.min_size is not None:
            levels.append(min_size_level(self.min_size))
        return min(levels) if levels else None


@dataclass(frozen=True)
class BreakageKeys:
    """Which comminution model splits the grains (:mod:`trisplit.engine.rules`)."""

    rule: str = "paper"
    p: float | None = None


@dataclass(frozen=True)
class OutputKeys:
    snapshot_every: int = 35
    geometry: bool = True
    state: bool = True
    checkpoint_every: int = 0
    checkpoint_seconds: float = 60.0
    max_memory_gb: float | None = None
    figures: bool = False


_RULES: dict[str, dict[str, Any]] = {
    "specimen": {
        "nx": _num(1, integer=True), "ny": _num(1, integer=True),
        "pattern": list(PATTERNS), "boundary": list(BOUNDARIES),
    },
    "material": {
        "m": _num(0, lo_open=True), "a": _num(0), "sigma0": _num(0, lo_open=True),
        "d0": _num(0, lo_open=True), "gamma": _num(0), "M": _num(0), "K0": _num(0),
        "e0": _num(0),
    },
    "loading": {
        "start_survival": _num(0, 1, lo_open=True, hi_open=True),
        "dlnsigma": _num(0, 1, lo_open=True), "stop_fraction": _num(0, 1, hi_open=True),
        "sigma_max": _num(0, lo_open=True),
        "max_grains": _num(1, 2**30, integer=True, optional=True),
        "max_increments": _num(1, integer=True, optional=True),
        "max_level": _num(1, 127, integer=True, optional=True),
        "min_size": _num(0, 1, lo_open=True, optional=True),
        "scheme": ["paper", "quenched"],
    },
    "breakage": {"rule": list(RULES), "p": _num(0, 1, lo_open=True, optional=True)},
    "output": {"snapshot_every": _num(1, integer=True), "geometry": bool, "state": bool,
               "checkpoint_every": _num(0, integer=True), "checkpoint_seconds": _num(0),
               "max_memory_gb": _num(0, lo_open=True, optional=True), "figures": bool},
}
_TABLES = {"specimen": SpecimenKeys, "material": MaterialKeys,
           "loading": LoadingKeys, "breakage": BreakageKeys, "output": OutputKeys}


def min_size_level(min_size: float) -> int:
    """Deepest level ``k`` whose size ``d_k = 2**(-k/2)`` (in ``d0``) is ``>= min_size``.

    Examples
    --------
    >>> min_size_level(1.0), min_size_level(0.5), min_size_level(0.4)
    (0, 2, 2)
    """
    k = floor_count(-2.0 * math.log2(min_size))
    while k > 0 and 2.0 ** (-k / 2) < min_size:  # guard the float floor
        k -= 1
    return max(k, 0)


def _suggest(name: str, options) -> str:
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check(where: str, value, rule):
    if isinstance(rule, list):
        if not isinstance(value, str) or value not in rule:
            raise SceneError(f"{where}: expected one of {rule}, got {value!r}")
        return value
    if rule is bool:
        if not isinstance(value, bool):
            raise SceneError(f"{where}: expected true or false, got {value!r}")
        return value
    if value is None:
        if rule["optional"]:
            return None
        raise SceneError(f"{where}: expected {_describe(rule)}, got nothing")
    ok_type = isinstance(value, int) if rule["integer"] else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type:
        raise SceneError(f"{where}: expected {_describe(rule)}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise SceneError(f"{where}: expected {_describe(rule)}, got {value!r}")
    lo, hi = rule["lo"], rule["hi"]
    if value < lo or value > hi or (rule["lo_open"] and value == lo) or (rule["hi_open"] and value == hi):
        raise SceneError(f"{where}: expected {_describe(rule)}, got {value!r}")
    return value if rule["integer"] else float(value)


@dataclass(frozen=True)
class Scene:
    """A validated scene. Build with :meth:`from_dict` or :func:`load_scene`.

    Examples
    --------
    >>> s = Scene.from_dict({"seed": 3, "material": {"a": 4}})
    >>> s.material.a, s.material.m, s.seed
    (4.0, 5.0, 3)
    """

    seed: int = 1
    specimen: SpecimenKeys = field(default_factory=SpecimenKeys)
    material: MaterialKeys = field(default_factory=MaterialKeys)
    loading: LoadingKeys = field(default_factory=LoadingKeys)
    breakage: BreakageKeys = field(default_factory=BreakageKeys)
    output: OutputKeys = field(default_factory=OutputKeys)
    name: str = "scene"

    @classmethod
    def from_dict(cls, data: dict, name: str = "scene") -> Scene:
        if not isinstance(data, dict):
            raise SceneError(f"scene: expected a table of sections, got {type(data).__name__}")
        known = {"seed", *_TABLES}
        for key in data:
            if key not in known:
                raise SceneError(f"{key}: unknown scene key{_suggest(key, known)}; "
                                 f"expected one of {sorted(known)}")
        seed = data.get("seed", 1)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SceneError(f"seed: expected an integer >= 0, got {seed!r}")
        parts = {}
        for table, klass in _TABLES.items():
            given = data.get(table, {})
            if not isinstance(given, dict):
                raise SceneError(f"{table}: expected a table [{table}], got {given!r}")
            rules = _RULES[table]
            values = {}
            for key, value in given.items():
                if key not in rules:
                    raise SceneError(f"{table}.{key}: unknown key{_suggest(key, rules)}; "
                                     f"expected one of {sorted(rules)}")
                values[key] = _check(f"{table}.{key}", value, rules[key])
            parts[table] = klass(**values)
        rule = parts["breakage"].rule
        if parts["breakage"].p is None and rule in DEFAULT_P:
            parts["breakage"] = BreakageKeys(rule, DEFAULT_P[rule])
        scene = cls(seed=seed, name=name, **parts)
        scene._check_consistency()
        return scene

    def _check_consistency(self) -> None:
        sp = self.specimen
        if sp.boundary == "periodic" and (sp.nx < 3 or sp.ny < 3):
            raise SceneError(f"specimen.boundary: periodic needs nx >= 3 and ny >= 3, "
                             f"got {sp.nx} x {sp.ny}")
        rule, lo = self.breakage.rule, self.loading
        if rule in SELECTING_RULES and lo.scheme != "paper":
            raise SceneError(f"loading.scheme: rule {rule!r} chooses its grains itself, so "
                             f"expected 'paper', got {lo.scheme!r}")
        if rule in STRESS_FREE_RULES and lo.max_grains is None and lo.max_increments is None:
            raise SceneError(f"loading.max_grains, loading.max_increments: rule {rule!r} grows "
                             f"without bound, expected at least one of them, got neither")
        deepest = max_level(scale_exponent(sp.nx, sp.ny))
        if self.loading.max_level is not None and self.loading.max_level > deepest:
            raise SceneError(f"loading.max_level: expected an integer <= {deepest} (the exact "
                             f"lattice depth of a {sp.nx} x {sp.ny} specimen), "
                             f"got {self.loading.max_level}")
        if self.material.mu >= 1.0:
            raise SceneError(f"material.M, material.K0: the work equation (20) needs "
                             f"mu = 2/9 M (1 + 2 K0) < 1, got mu = {self.material.mu:.4g}")

    def to_dict(self) -> dict:
        """Plain dict (TOML-writable: absent optional keys are left out)."""
        out: dict[str, Any] = {"seed": self.seed}
        for table in _TABLES:
            values = dataclasses.asdict(getattr(self, table))
            out[table] = {k: v for k, v in values.items() if v is not None}
        return out

    def replace(self, **sections) -> Scene:
        """A new scene with some keys changed: ``replace(loading={"sigma_max": 2})``."""
        data = self.to_dict()
        for table, values in sections.items():
            if table == "seed":
                data["seed"] = values
            else:
                data.setdefault(table, {}).update(values)
        return Scene.from_dict(data, self.name)


def default_scene_path() -> Path:
    """The paper's Fig. 5 scene shipped with the package."""
    return Path(str(resources.files("trisplit.model") / "scenes" / "paper_fig5.toml"))


def parse_set(items: list[str]) -> dict:
    """``["loading.sigma_max=2", "seed=3"]`` -> nested dict of TOML values.

    A value that is not valid TOML is taken as a string, so
    ``specimen.pattern=alternating`` needs no quotes; ``none`` clears an
    optional key.
    """
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise SceneError(f"--set {item}: expected section.key=value, got no '='")
        path, raw = item.split("=", 1)
        keys = path.strip().split(".")
        if len(keys) > 2 or not all(keys):
            raise SceneError(f"--set {item}: expected section.key=value or seed=N, got {path!r}")
        raw = raw.strip()
        if raw.lower() == "none":
            value = None
        else:
            try:
                value = tomllib.loads(f"v = {raw}")["v"]
            except tomllib.TOMLDecodeError:
                value = raw
        if len(keys) == 1:
            out[keys[0]] = value
        else:
            section = out.setdefault(keys[0], {})
            if not isinstance(section, dict):
                raise SceneError(f"--set {item}: {keys[0]} is not a section")
            section[keys[1]] = value
    return out


def _merge(base: dict, over: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    for section in list(out):
        if isinstance(out[section], dict):
            out[section] = {k: v for k, v in out[section].items() if v is not None
                            or _is_optional(section, k)}
    return out


def _is_optional(section: str, key: str) -> bool:
    rule = _RULES.get(section, {}).get(key)
    return isinstance(rule, dict) and rule["optional"]


def read_toml(path: Path, what: str, error=SceneError) -> dict:
    """Parse a TOML file; every way it can fail becomes one ``error`` naming ``what``."""
    name = f"{what} {str(path)!r}"
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{name}: expected an existing TOML file, got no such file") from None
    except IsADirectoryError:
        raise error(f"{name}: expected a TOML file, got a directory") from None
    except PermissionError:
        raise error(f"{name}: expected a readable file, got permission denied") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{name}: malformed TOML: {exc}") from None
    except UnicodeDecodeError:
        raise error(f"{name}: expected UTF-8 TOML text, got undecodable bytes") from None
    except OSError as exc:
        raise error(f"{name}: expected a readable file, got {exc.strerror}") from None


def load_scene(path: str | Path | None = None, overrides: list[str] | None = None,
               seed: int | None = None) -> Scene:
    """Read a scene file (default: the paper's Fig. 5 scene), apply
    ``--set`` overrides and an explicit seed, and validate."""
    path = Path(path) if path is not None else default_scene_path()
    data = read_toml(path, "scene file", SceneError)
    data = _merge(data, parse_set(overrides or []))
    if seed is not None:
        data["seed"] = seed
    return Scene.from_dict(data, name=path.stem)
