"""An option a format, or the run's dimension, does not take is refused by name, never ignored.

Every format of the table in both dimensions, through :func:`trisplit.export`
and the command line (one line, exit 2).
"""

import pytest

import trisplit as ts
from export_helpers import make_run
from trisplit.cli.main import main
from trisplit.io.export import formats

# a value other than the default for every option
GIVEN = {"at": "last", "roi": "0,0,0.5,0.5", "color": "coordination", "flat": True, "width": 800,
         "conforming": True}
FLAGS = {"at": ["--at", "last"], "roi": ["--roi", "0,0,0.5,0.5"], "color": ["--color", "coordination"],
         "flat": ["--flat"], "width": ["--width", "800"], "conforming": ["--conforming"]}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    run3 = tmp_path_factory.mktemp("r3") / "run"
    assert main(["run", "--out", str(run3), "--quiet", "--set", "specimen.dim=3",
                 "--set", "specimen.nx=2", "--set", "specimen.ny=2", "--set", "specimen.nz=2",
                 "--set", "loading.max_grains=2000"]) == 0
    return {2: make_run(tmp_path_factory.mktemp("r2")), 3: run3}


def _refused(dim):
    """(format, option) pairs a run of ``dim`` must refuse."""
    return [(name, o) for name, f in formats().items() if dim in f.dims
            for o in GIVEN if o not in f.takes(dim)]


@pytest.mark.parametrize("dim", [2, 3])
def test_every_option_a_format_does_not_take_is_refused_by_name(runs, dim, tmp_path):
    pairs = _refused(dim)
    assert pairs and (dim == 2 or {o for _, o in pairs} == set(GIVEN) - {"at"})
    for name, option in pairs:
        with pytest.raises(ts.ExportError) as info:
            ts.io.export.export(runs[dim], name, out=tmp_path / f"x{formats()[name].extensions[0]}",
                                **{option: GIVEN[option]})
        exc = info.value
        assert exc.argument == option
        assert f"with format {name!r} in {dim}D (it takes " in str(exc)
        assert str(exc).startswith(option) and "\n" not in str(exc)
    assert not list(tmp_path.iterdir())  # refused before anything was written


def test_the_api_refuses_what_3d_ignored(runs, tmp_path):
    with pytest.raises(ts.ExportError, match=r"^roi='0,0,1,1': expected no roi with format 'png' "
                                              r"in 3D \(it takes at\), got '0,0,1,1'$"):
        ts.export(runs[3], tmp_path / "x.png", roi="0,0,1,1", color="coordination")
    with pytest.raises(ts.ExportError, match="^color='coordination': expected the default 'size'"):
        ts.export(runs[3], tmp_path / "x.png", color="coordination")
    with pytest.raises(ts.ExportError, match="^conforming: expected no conforming with format "
                                              "'vtu' in 3D"):
        ts.export(runs[3], tmp_path / "x.pvd", conforming=True)
    # the defaults, and what a format takes, pass
    (png,) = ts.export(runs[3], tmp_path / "x.png", color="size", width=1600, at="last")
    assert png.stat().st_size > 1000


def test_a_format_the_dimension_lacks_is_refused_by_name(runs, tmp_path):
    for name in ("svg", "dxf", "image-svg", "msh", "gif"):
        with pytest.raises(ts.ExportError, match=f"^fmt='{name}': expected one of .* for a 3D run"):
            ts.export(runs[3], format=name)
    with pytest.raises(ts.ExportError, match="^fmt='.svg'"):  # picked by the extension
        ts.export(runs[3], tmp_path / "x.svg")


@pytest.mark.parametrize("dim, fmt, option", [
    (2, "vtu", "color"), (2, "png", "flat"), (2, "stl", "color"), (2, "svg", "width"),
    (3, "vtu", "roi"), (3, "stl", "flat"), (3, "png", "width")])
def test_the_cli_prints_one_line_naming_the_flag_and_exits_2(runs, dim, fmt, option, capsys):
    assert main(["export", str(runs[dim]), "--format", fmt, *FLAGS[option]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"trisplit: error: --{option}")
    assert f"with format {fmt!r} in {dim}D" in err


def test_the_cli_names_the_first_of_several(runs, capsys):
    argv = ["export", str(runs[3]), "--format", "png", "--roi", "0,0,1,1", "--conforming",
            "--color", "birth", "--width", "900", "--flat"]
    assert main(argv) == 2
    assert capsys.readouterr().err == ("trisplit: error: --roi '0,0,1,1': expected no roi with "
                                       "format 'png' in 3D (it takes at), got '0,0,1,1'\n")


def write_count(frame, out, options):
    out.write_text(f"{frame.label} {frame.n}\n")
    return [out]


def test_a_format_of_ones_own_by_a_module_function_string_with_its_options(runs, tmp_path):
    from trisplit.io.export import register_format
    from trisplit.io.export._registry import _FORMATS

    register_format("count", [".count"], f"{__name__}:write_count", options=("at", "roi"))
    try:
        assert formats()["count"].dims == (2,) and formats()["count"].target == f"{__name__}:write_count"
        with pytest.raises(ts.ExportError, match="^color='birth': expected the default 'size' color "
                                                  "with format 'count' in 2D"):
            ts.export(runs[2], tmp_path / "n.count", color="birth")
        with pytest.raises(ts.ExportError, match="^fmt='count': expected one of"):
            ts.export(runs[3], format="count")
        (path,) = ts.export(runs[2], tmp_path / "n.count", roi="0,0,1,1")
        assert path.read_text().startswith("last ")
        with pytest.raises(ts.ExportError, match=r"^options: expected some of \['at'"):
            register_format("bad", [".bad"], write_count, options=("colour",))
    finally:
        _FORMATS.pop("count")
