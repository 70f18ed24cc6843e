"""The docstring examples of every module run and hold; the docs site covers the package."""

import doctest
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import trisplit

# python -m trisplit runs the CLI on import, so __main__ is left out
MODULES = sorted(m.name for m in pkgutil.walk_packages(trisplit.__path__, "trisplit.")
                 if not m.name.endswith("__main__"))
DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_every_module_is_found():
    # subpackages and their modules, not only the top level
    assert {"trisplit.analysis.measures", "trisplit.engine.lattice", "trisplit.cli.main"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0


def test_every_module_declares_its_api():
    for name in MODULES:
        module = importlib.import_module(name)
        if not name.endswith("__main__"):
            assert hasattr(module, "__all__"), name


def test_api_reference_lists_every_subpackage():
    listed = set(re.findall(r"^\s+(trisplit\.\w+)\s*$", (DOCS / "reference.md").read_text(), re.M))
    top = {m.name for m in pkgutil.iter_modules(trisplit.__path__, "trisplit.")
           if not m.name.endswith("__main__")}
    assert listed == top


def test_every_page_is_in_the_index():
    index = (DOCS / "index.md").read_text()
    entries = set(re.findall(r"^([\w/*]+)$", index, re.M))
    for page in DOCS.glob("*.md"):
        if page.stem != "index":
            assert page.stem in entries or any(
                e.endswith("*") and page.stem.startswith(e[:-1]) for e in entries), page.name
