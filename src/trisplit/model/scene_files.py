"""Where scenes come from: TOML files, the built-in scenes, ``set`` overrides.

The built-in scenes ship in ``trisplit/model/scenes/`` (:data:`BUILTIN_SCENES`);
:func:`find_scene` is the one lookup of a scene name or path, used by
:func:`trisplit.model.scene.load_scene`, ``trisplit run SCENE`` and sweep files.

Examples
--------
>>> BUILTIN_SCENES
('paper_fig5', 'paper_fig6')
>>> find_scene("paper_fig6.toml").name
'paper_fig6.toml'
>>> parse_set(["loading.sigma_max=2", "specimen.pattern=alternating", "seed=3"])
{'loading': {'sigma_max': 2}, 'specimen': {'pattern': 'alternating'}, 'seed': 3}
>>> parse_set({"material.m": 8, "output": {"figures": True}})
{'material': {'m': 8}, 'output': {'figures': True}}
"""

from __future__ import annotations

import os
import stat
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from trisplit.errors import SceneError

__all__ = ["BUILTIN_SCENES", "builtin_scenes", "default_scene_path", "find_scene", "parse_set",
           "read_toml"]


# A scene or sweep file is a few hundred bytes; larger ones are refused before reading
MAX_TOML_BYTES = 1 << 20


def _scenes_dir():
    return resources.files("trisplit.model") / "scenes"


def builtin_scenes() -> tuple[str, ...]:
    """Names of the scenes shipped with the package, sorted."""
    return tuple(sorted(p.name.removesuffix(".toml") for p in _scenes_dir().iterdir()
                        if p.name.endswith(".toml")))


BUILTIN_SCENES = builtin_scenes()


def default_scene_path() -> Path:
    """The paper's Fig. 5 scene shipped with the package."""
    return Path(str(_scenes_dir() / "paper_fig5.toml"))


def find_scene(source: str | Path | None = None, root: Path | None = None) -> Path:
    """The scene file ``source`` names.

    ``source`` is a path (relative to ``root`` if given), or a built-in scene
    name with or without ``.toml``; ``None`` is ``paper_fig5``.

    A file wins over a built-in name of the same spelling. Anything else raises
    a :class:`SceneError` listing the built-in names.
    """
    if source is None:
        return default_scene_path()
    candidate = Path(source)
    if not candidate.is_absolute() and root is not None:
        candidate = root / candidate
    name = str(source).removesuffix(".toml")
    builtin = name in BUILTIN_SCENES and "/" not in name and "\\" not in name
    if candidate.is_file() or (candidate.exists() and not builtin):
        return candidate
    if builtin:
        return Path(str(_scenes_dir() / f"{name}.toml"))
    raise SceneError(f"scene {str(source)!r}: expected a scene file or a built-in scene "
                     f"{list(BUILTIN_SCENES)}, got no such file")


def read_toml(path: Path, what: str, error=SceneError) -> dict:
    """Parse a TOML file; every way it can fail becomes one ``error`` naming ``what``."""
    name = f"{what} {str(path)!r}"
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{name}: expected a TOML file, got a device, FIFO or socket")
        if st.st_size > MAX_TOML_BYTES:
            raise error(f"{name}: expected a TOML file of at most {MAX_TOML_BYTES} bytes, "
                        f"got {st.st_size}")
        with open(path, "rb") as fh:
            data = fh.read(MAX_TOML_BYTES + 1)
        if len(data) > MAX_TOML_BYTES:
            raise error(f"{name}: expected a TOML file of at most {MAX_TOML_BYTES} bytes, "
                        f"got more")
        return tomllib.loads(data.decode("utf-8"))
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
    except RecursionError:
        raise error(f"{name}: malformed TOML: nested too deeply") from None
    except OSError as exc:
        raise error(f"{name}: expected a readable file, got {exc.strerror}") from None


def parse_set(items: dict | list[str] | tuple[str, ...]) -> dict:
    r"""Overrides as a nested dict of scene values.

    ``items`` is a list of ``"section.key=value"`` (or ``"seed=N"``) strings, or
    a dict ``{"section.key": value}`` (nested ``{"section": {"key": value}}``
    works too). In a string, a value that is not valid TOML is taken as a
    string, so ``specimen.pattern=alternating`` needs no quotes; ``none``
    (or ``None`` in a dict) clears an optional key, and is refused for a key
    that is not optional (it does not reset a key to its default: leave the
    key out for that). One item is one key: a line break or other control
    character in an item is refused, so ``$'material.m=5\nseed=3'`` cannot
    hide a second key.
    """
    out: dict[str, Any] = {}
    if isinstance(items, dict):
        for name, value in items.items():
            if isinstance(value, dict) and "." not in str(name):
                for leaf, v in value.items():
                    _put(out, f"{name}.{leaf}", f"{name}.{leaf}", v)
            else:
                _put(out, str(name), str(name), value)
        return out
    if isinstance(items, str):
        raise SceneError(f"set {items!r}: expected a list of section.key=value strings or a "
                         f"dict, got a single string")
    for item in items:
        if not isinstance(item, str) or "=" not in item:
            raise SceneError(f"set {item!r}: expected section.key=value, got no '='")
        if any(not c.isprintable() for c in item):
            raise SceneError(f"set {item!r}: expected one section.key=value per item, got a "
                             f"line break or control character")
        path, raw = item.split("=", 1)
        raw = raw.strip()
        if raw.lower() == "none":
            value = None
        else:
            try:
                parsed = tomllib.loads(f"v = {raw}")
                value = parsed["v"] if list(parsed) == ["v"] else raw
            except (tomllib.TOMLDecodeError, RecursionError):
                value = raw
        _put(out, item, path, value)
    return out


def _put(out: dict, item: str, path: str, value) -> None:
    keys = path.strip().split(".")
    if len(keys) > 2 or not all(keys):
        raise SceneError(f"set {item!r}: expected section.key=value or seed=N, got {path!r}")
    if len(keys) == 1:
        out[keys[0]] = value
        return
    section = out.setdefault(keys[0], {})
    if not isinstance(section, dict):
        raise SceneError(f"set {item!r}: expected a key of a section, got {keys[0]!r} "
                         f"set as a value too")
    section[keys[1]] = value
