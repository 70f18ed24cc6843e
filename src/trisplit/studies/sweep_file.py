"""Sweep files: a base scene, the scene keys to vary, and the seeds.

.. code-block:: toml

    scene = "paper_fig5"     # a built-in scene name, or a path relative to this file
    seeds = 16               # seeds 1..16; or a list [1, 2, 3];
                             # or {count = 16, entropy = 2026} (SeedSequence spawn)
    [set]                    # base overrides, as with `trisplit run --set`
    "loading.max_grains" = 20000
    [axes]                   # lists, or ranges {start, stop, step} / {start, stop, num}
    "material.a" = [2, 2.5, 3, 4, 5, 6, 8]
    "material.m" = {start = 3, stop = 9, step = 3}

Keys may be written quoted (``"material.a"``) or as TOML dotted keys
(``material.a``). Every combination of axis values and seeds is one
:class:`Run`; every run's scene is validated when the file is read, so a bad
value stops the sweep before anything is submitted.

**Seeds.** Every parameter point gets the same seed list (common random
numbers: differences between points are not blurred by different draws).
A run is the base scene with the ``set`` overrides of its row and its
``seed``; ``trisplit run BASE --seed SEED --set K=V ...`` reproduces it
exactly. Snapshot geometry is switched off in a sweep; it never changes
the figures.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trisplit.engine.numerics import floor_count
from trisplit.errors import SceneError, SweepError, did_you_mean
from trisplit.model.scene import BUILTIN_SCENES, Scene, find_scene, load_scene, read_toml

__all__ = ["SweepError", "Sweep", "Run", "load_sweep", "COLUMNS"]

# Table columns after ``run_id``, the axes and ``seed`` (see trisplit.studies.sweep).
COLUMNS = ["grains", "increments", "sigma", "stop_reason", "D", "A", "D_levels", "D_r2", "D_pop",
           "Lambda", "Lambda_lnsigma_from", "Lambda_lnsigma_to", "e", "U", "wall_time_s",
           "set", "error"]
_TOP_KEYS = ("scene", "seeds", "axes", "set", "description")
_RANGE_KEYS = {"start", "stop", "step", "num"}


@dataclass(frozen=True)
class Run:
    """One run of a sweep: axis values, seed, and the scene it resolves to."""

    index: int
    values: dict[str, Any]
    seed: int
    scene: dict
    set_args: tuple[str, ...]
    run_id: str

    @property
    def key(self) -> str:
        """The Dask key: unique per resolved scene, seed included."""
        return f"trisplit-run-{self.run_id}"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file. Build with :func:`load_sweep` or :meth:`from_dict`.

    Examples
    --------
    >>> sw = Sweep.from_dict({"seeds": [1, 2], "axes": {"material.a": [3, 4]},
    ...                       "set": {"loading.sigma_max": 1.5}})
    >>> len(sw.runs()), sw.runs()[1].set_args
    (4, ('loading.sigma_max=1.5', 'material.a=3.0'))
    """

    name: str
    scene_ref: str
    base: dict
    overrides: dict[str, Any]
    axes: dict[str, tuple]
    seeds: tuple[int, ...]
    seed_rule: str
    description: str = ""
    _runs: list = field(default_factory=list, repr=False, compare=False)

    @classmethod
    def from_dict(cls, data: dict, name: str = "sweep", root: Path | None = None) -> Sweep:
        """Validate a sweep table; ``root`` is where relative scene paths start."""
        if not isinstance(data, dict):
            raise SweepError(f"sweep: expected a table, got {type(data).__name__}")
        for key in data:
            if key not in _TOP_KEYS:
                raise SweepError(f"{key}: unknown sweep key{did_you_mean(key, _TOP_KEYS)}; "
                                 f"expected one of {list(_TOP_KEYS)}")
        scene_ref = data.get("scene", "paper_fig5")
        if not isinstance(scene_ref, str) or not scene_ref:
            raise SweepError(f"scene: expected a scene file path or built-in name, got {scene_ref!r}")
        overrides = _flatten("set", data.get("set", {}), ranges=False)
        axes = {k: _axis_values(k, v) for k, v in
                _flatten("axes", data.get("axes", {}), ranges=True).items()}
        for key in axes:
            if key == "seed":
                raise SweepError("axes.seed: expected scene keys only; give seeds with "
                                 "the top-level `seeds`")
            if key in overrides:
                raise SweepError(f"{key}: expected in either [set] or [axes], got both")
        if "seed" in overrides:
            raise SweepError("set.seed: expected scene keys only; give seeds with `seeds`")
        seeds, rule = _seeds(data.get("seeds", 1))
        path = _scene_path(scene_ref, root)
        try:
            base = load_scene(path, [f"{k}={_literal(v)}" for k, v in overrides.items()])
        except SceneError as exc:
            raise SweepError(f"base scene {scene_ref!r} with [set]: {exc}") from None
        description = data.get("description", "")
        if not isinstance(description, str):
            raise SweepError(f"description: expected a string, got {description!r}")
        sweep = cls(name, scene_ref, base.to_dict(), overrides, axes, seeds, rule, description)
        sweep._runs.extend(sweep._build_runs())
        return sweep

    def _build_runs(self) -> list[Run]:
        runs = []
        names = list(self.axes)
        combos = list(itertools.product(*(self.axes[k] for k in names)))
        for combo in combos:
            point = dict(zip(names, combo))
            for seed in self.seeds:
                data = json.loads(json.dumps(self.base))
                for key, value in point.items():
                    section, _, leaf = key.partition(".")
                    if not leaf or not isinstance(data.get(section), dict):
                        raise SweepError(f"axes.{key}: expected section.key of a scene "
                                         f"section {sorted(k for k in data if k != 'seed')}, "
                                         f"got {key!r}")
                    data[section][leaf] = value
                data["seed"] = seed
                data.setdefault("output", {}).update(geometry=False, state=False)
                try:
                    scene = Scene.from_dict(data, self.base_name)
                except SceneError as exc:
                    raise SweepError(f"axes {point}: {exc}") from None
                resolved = scene.to_dict()
                values = {k: resolved[k.partition(".")[0]][k.partition(".")[2]] for k in names}
                set_args = tuple([f"{k}={_literal(v)}" for k, v in self.overrides.items()]
                                 + [f"{k}={_literal(v)}" for k, v in values.items()])
                digest = hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()
                runs.append(Run(len(runs), values, seed, resolved, set_args, digest[:16]))
        return runs

    @property
    def base_name(self) -> str:
        """The base scene's name (its file stem)."""
        return Path(self.scene_ref).stem

    def runs(self) -> list[Run]:
        """Every run, axes in file order (the last axis fastest), then seeds."""
        return list(self._runs)

    @property
    def columns(self) -> list[str]:
        """Columns of the sweep table."""
        return ["run_id", *self.axes, "seed", *COLUMNS]

    def manifest(self) -> dict:
        """What the sweep directory's manifest records."""
        return {"sweep": self.name, "description": self.description, "scene": self.scene_ref,
                "base_scene": self.base, "set": self.overrides,
                "axes": {k: list(v) for k, v in self.axes.items()},
                "seeds": list(self.seeds), "seed_rule": self.seed_rule,
                "runs": len(self._runs), "columns": self.columns}


def _flatten(where: str, table, ranges: bool) -> dict[str, Any]:
    """``{"material": {"a": 4}}`` or ``{"material.a": 4}`` -> ``{"material.a": 4}``."""
    if not isinstance(table, dict):
        raise SweepError(f"{where}: expected a table [{where}], got {table!r}")
    out: dict[str, Any] = {}
    for key, value in table.items():
        is_range = ranges and isinstance(value, dict) and set(value) <= _RANGE_KEYS
        if isinstance(value, dict) and not is_range and "." not in key:
            for leaf, v in value.items():
                out[f"{key}.{leaf}"] = v
        else:
            out[key] = value
    return out


def _axis_values(key: str, spec) -> tuple:
    where = f"axes.{key}"
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"{where}: expected a non-empty list of values, got []")
        if len(set(map(repr, spec))) != len(spec):
            raise SweepError(f"{where}: expected distinct values, got {spec!r}")
        return tuple(spec)
    if isinstance(spec, dict):
        given = set(spec)
        if not ({"start", "stop"} <= given and len(given & {"step", "num"}) == 1):
            raise SweepError(f"{where}: expected a range {{start, stop, step}} or "
                             f"{{start, stop, num}}, got keys {sorted(given)}")
        for k, v in spec.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SweepError(f"{where}.{k}: expected a finite number, got {v!r}")
        start, stop = spec["start"], spec["stop"]
        if "num" in spec:
            num = spec["num"]
            if not isinstance(num, int) or num < 1:
                raise SweepError(f"{where}.num: expected an integer >= 1, got {num!r}")
            values = np.linspace(start, stop, num) if num > 1 else np.array([start])
            return tuple(float(f"{v:.12g}") for v in values)
        step = spec["step"]
        if step == 0 or (stop - start) * step < 0:
            raise SweepError(f"{where}.step: expected a non-zero step towards stop, got {step!r}")
        n = floor_count((stop - start) / step) + 1
        if n > 100_000:
            raise SweepError(f"{where}: expected at most 100000 values, got {n}")
        if all(isinstance(spec[k], int) for k in ("start", "stop", "step")):
            return tuple(start + i * step for i in range(n))
        return tuple(float(f"{start + i * step:.12g}") for i in range(n))
    raise SweepError(f"{where}: expected a list or a range table, got {spec!r}")


def _seeds(spec) -> tuple[tuple[int, ...], str]:
    if isinstance(spec, bool):
        pass
    elif isinstance(spec, int) and spec >= 1:
        return tuple(range(1, spec + 1)), f"seeds 1..{spec}"
    elif isinstance(spec, list) and spec and all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in spec):
        if len(set(spec)) != len(spec):
            raise SweepError(f"seeds: expected distinct seeds, got {spec!r}")
        return tuple(spec), "seeds as listed"
    elif isinstance(spec, dict) and set(spec) == {"count", "entropy"}:
        count, entropy = spec["count"], spec["entropy"]
        if isinstance(count, int) and count >= 1 and isinstance(entropy, int) and entropy >= 0:
            children = np.random.SeedSequence(entropy).spawn(count)
            seeds = tuple(int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in children)
            return seeds, f"SeedSequence({entropy}).spawn({count}), first 63 bits of each"
    raise SweepError(f"seeds: expected a count >= 1, a list of distinct integers >= 0 or "
                     f"{{count, entropy}}, got {spec!r}")


def _scene_path(ref: str, root: Path | None) -> Path:
    try:
        return find_scene(ref, root)
    except SceneError:
        raise SweepError(f"scene: expected a scene file (relative to the sweep file) or a "
                         f"built-in scene {list(BUILTIN_SCENES)}, got {ref!r}") from None


def _literal(value) -> str:
    """A value as ``--set`` reads it back (:func:`trisplit.model.scene.parse_set`)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    text = str(value)
    try:
        tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return json.dumps(text)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every run's scene is checked before any runs."""
    path = Path(path)
    data = read_toml(path, "sweep file", SweepError)
    return Sweep.from_dict(data, name=path.stem, root=path.parent)
