"""Nothing heavy until it is used: the first commands a user types load no numba or plotting.

The ``sys.modules`` checks run in a fresh interpreter (this one has imported
everything already); the commands themselves are tested in-process.
"""

import json
import subprocess
import sys

import pytest

from trisplit.cli.main import main

HEAVY = ("numba", "matplotlib", "trimesh", "scipy", "meshio", "shapely")

CHILD = """if True:
    import json, sys
    from trisplit.cli.main import main
    what = sys.argv[1]
    if what == "load_scene":
        import trisplit
        trisplit.load_scene(None)
    else:
        code = main(what.split())
        assert code == 0, code
    print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {heavy})))
""".replace("{heavy}", repr(set(HEAVY)))


@pytest.mark.parametrize("what", ["--version", "run --help", "export --help", "load_scene"])
def test_first_commands_leave_the_heavy_packages_unloaded(what):
    out = subprocess.run([sys.executable, "-c", CHILD, what], capture_output=True, text=True,
                         check=True).stdout
    assert json.loads(out.splitlines()[-1]) == []


def test_the_cli_modules_import_their_machinery_inside_their_commands():
    code = """if True:
        import json, sys
        import trisplit.cli.main
        from trisplit.cli.main import SUBCOMMANDS, build_parser
        build_parser()
        print(json.dumps(sorted(m for m in sys.modules if m.startswith("trisplit."))))
    """
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(json.loads(out))
    for layer in ("engine.", "engine3d.", "io.rundir", "io.export.vtu", "io.export._load",
                  "studies.", "plots.", "analysis."):
        assert not {m for m in loaded if m.startswith(f"trisplit.{layer}")}, layer


def test_version_and_run_help_in_process(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("trisplit ")
    assert main(["run", "--help"]) == 0
    assert "--set SECTION.KEY=VALUE" in capsys.readouterr().out


def test_the_export_parser_offers_the_format_table():
    from trisplit.cli.main import build_parser
    from trisplit.io.export import COLORS, formats

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    export = sub.choices["export"]
    by_dest = {a.dest: a for a in export._actions}
    assert list(by_dest["format"].choices) == list(formats())
    assert list(by_dest["color"].choices) == list(COLORS)
