"""Figures: the right panels, curves and polygons; valid PNG/SVG files; run-dir errors."""

import contextlib
import io
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from trisplit.cli.main import main
from trisplit.errors import RunDirError
from trisplit.model.run import simulate
from trisplit.model.scene import load_scene
from trisplit.plots import figures as fg
from trisplit.plots import paper
from trisplit.plots.common import save

SMALL = ["--set", "loading.sigma_max=1.5"]


def _is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _is_svg(path):
    return ET.parse(path).getroot().tag.endswith("svg")


@pytest.fixture(scope="module")
def small_run():
    return simulate(load_scene(None, ["loading.sigma_max=1.5", "material.a=4"]))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    assert main(["run", "--out", str(d), "--quiet", *SMALL, "--set", "output.figures=true"]) == 0
    return d


@pytest.fixture(scope="module")
def drawn(run_dir, tmp_path_factory):
    """``trisplit figures RUN_DIR --out DIR`` once: the directory and the printed lines."""
    out = tmp_path_factory.mktemp("figures") / "a"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["figures", str(run_dir), "--out", str(out)]) == 0
    return out, printed.getvalue().splitlines()


def test_figure1_is_the_50_triangles_of_the_initial_array():
    fig = paper.figure1()
    assert len(fig.axes) == 1
    paths = fig.axes[0].collections[0].get_paths()
    assert len(paths) == 50
    v = np.concatenate([p.vertices for p in paths])
    assert v.min() == pytest.approx(0.0) and v.max() == pytest.approx(2.5)  # 5 x 0.5 mm
    # each triangle has area d0**2 / 2 = 0.125 mm^2
    tri = np.array([p.vertices[:3] for p in paths])
    u, w = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
    np.testing.assert_allclose(area, 0.125)


def test_panels_have_six_axes_one_curve_per_snapshot_on_log2_axes(small_run):
    snaps = [fg.SnapshotCounts(s.label, s.sigma, s.level_counts) for s in small_run.recorder.snapshots]
    assert [s.label for s in snaps] == ["A", "B", "C"]
    fig = paper.panels(snaps, small_run.series, 0.5, "m = 5, a = 4")
    axs = fig.axes
    assert len(axs) == 6
    for ax in axs[:4]:
        assert len([ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]) == 3
        assert ax.get_xscale() == "log" and ax.xaxis.get_transform().base == 2
        assert "mm" in ax.get_xlabel()
    assert axs[1].get_yscale() == "log" and axs[2].get_yscale() == "log"
    assert axs[0].get_yscale() == "linear" and axs[3].get_yscale() == "linear"
    assert [ax.get_title(loc="left") for ax in axs] == [f"({c})" for c in "abcdef"]
    assert len(axs[2].get_lines()) == 4  # three snapshots + the eq. (25) envelope
    for ax in axs[4:]:
        assert "σ/σ0" in ax.get_xlabel() and ax.get_xscale() == "log"
    # the e curve is the series, point for point
    e_line = axs[4].get_lines()[0]
    np.testing.assert_allclose(e_line.get_ydata(), small_run.series["voids_ratio"])
    # curve (a) of the last snapshot ends at 100 %
    assert axs[0].get_lines()[-1].get_ydata()[-1] == pytest.approx(100.0)
    # the legend lists the snapshots in stress order
    texts = [t.get_text() for t in axs[3].get_legend().get_texts()]
    assert [t[0] for t in texts] == ["A", "B", "C"]


def test_fractured_array_draws_every_grain_once_coloured_by_size(small_run):
    st = small_run.state
    fig = paper.fractured_array(st.vertices_float(0.5), st.levels(), 0.5)
    pc = fig.axes[0].collections[0]
    assert len(pc.get_paths()) == st.n_leaves
    np.testing.assert_allclose(pc.get_array(), 0.5 * np.exp2(-0.5 * st.levels()))  # size d, mm
    assert len(fig.axes) == 2  # with its colour bar


def test_run_writes_valid_png_and_svg_when_asked(run_dir):
    names = sorted(p.name for p in (run_dir / "figures").iterdir())
    assert names == ["array.png", "array.svg", "fig1.png", "fig1.svg", "panels.png", "panels.svg"]
    for p in (run_dir / "figures").iterdir():
        assert _is_png(p) if p.suffix == ".png" else _is_svg(p)


def test_default_run_draws_no_figures(tmp_path):
    assert main(["run", "--out", str(tmp_path), "--quiet", *SMALL]) == 0
    assert not (tmp_path / "figures").exists()


def test_figures_command_on_a_run_dir(run_dir, drawn):
    out, _ = drawn
    assert _is_png(out / "panels.png") and _is_svg(out / "array.svg")
    # same records, same SVG bytes
    assert (out / "panels.svg").read_bytes() == (run_dir / "figures" / "panels.svg").read_bytes()


def test_figures_without_geometry_skip_the_array(tmp_path):
    d = tmp_path / "run"
    assert main(["run", "--out", str(d), "--quiet", *SMALL, "--set", "output.geometry=false",
                 "--set", "output.state=false"]) == 0
    written = fg.write_run_figures(d, tmp_path / "f", formats=("png",))
    assert sorted(p.name for p in written) == ["fig1.png", "panels.png"]
    assert list(fg.skipped_figures(d)) == ["array"]
    assert "output.geometry" in fg.skipped_figures(d)["array"]


def test_figures_command_says_what_it_skipped_and_why(run_dir, drawn, tmp_path, capsys):
    assert fg.skipped_figures(run_dir) == {}
    out, printed = drawn
    assert printed == [f"6 figure files (fig1, panels, array) -> {out}"]
    d = tmp_path / "run"
    assert main(["run", "--out", str(d), "--quiet", *SMALL, "--set", "output.geometry=false",
                 "--set", "output.state=false"]) == 0
    assert main(["figures", str(d), "--out", str(tmp_path / "b")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"4 figure files (fig1, panels) -> {tmp_path / 'b'}"
    assert lines[1].startswith("skipped array (Fig. 7, the fractured array): the run kept no "
                               "grain geometry") and "--set output.geometry=true" in lines[1]


def test_panel_b_reads_in_percent_and_labels_stand_apart(small_run):
    snaps = [fg.SnapshotCounts(s.label, s.sigma, s.level_counts) for s in small_run.recorder.snapshots]
    fig = paper.panels(snaps, small_run.series, 0.5)
    fig.canvas.draw()
    ax_b, ax_d = fig.axes[1], fig.axes[3]
    assert ax_b.get_yscale() == "log" and ax_b.yaxis.get_transform().base == 10
    ticks = [t.get_text() for t in ax_b.get_yticklabels() if t.get_text()]
    assert ticks and all(t.endswith(" %") for t in ticks) and "10 %" in ticks
    for ax in (fig.axes[2], ax_b, ax_d):  # the A, B, C labels' boxes do not overlap
        boxes = [t.get_window_extent() for t in ax.texts]
        assert [t.get_text() for t in ax.texts] == ["A", "B", "C"]
        assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_bad_run_dir_is_a_run_dir_error(tmp_path, capsys):
    with pytest.raises(RunDirError, match="expected a finished trisplit run directory, got no such"):
        fg.read_run(tmp_path / "nope")
    with pytest.raises(RunDirError, match="with summary.json, got none"):
        fg.read_run(tmp_path)
    assert main(["figures", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run directory" in err


def test_figures_key_must_be_a_bool(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path), "--set", "output.figures=1"]) == 2
    assert "output.figures: expected true or false, got 1" in capsys.readouterr().err


def test_save_is_atomic_when_rendering_fails(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    old = tmp_path / "fig1.png"
    old.write_bytes(b"the old figure")
    fig = paper.figure1()

    def broken(self, fname, **kw):
        fname.write(b"half a PNG")  # the renderer gets as far as writing some bytes
        raise RuntimeError("renderer failed")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="renderer failed"):
        save(fig, tmp_path / "fig1", formats=("png",))
    assert old.read_bytes() == b"the old figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig1.png"]  # no temporary left


def test_save_replaces_the_file_and_leaves_no_temporary(tmp_path):
    (tmp_path / "fig1.svg").write_bytes(b"old")
    paths = save(paper.figure1(), tmp_path / "fig1")
    assert [p.name for p in paths] == ["fig1.png", "fig1.svg"]
    assert _is_png(paths[0]) and _is_svg(paths[1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig1.png", "fig1.svg"]


@pytest.mark.parametrize("name", ["trisplit.plots.common", "trisplit.plots.paper", "trisplit.plots.figures"])
def test_docstring_examples(name):
    import doctest
    import importlib

    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and (result.attempted > 0 or name.endswith("figures"))
