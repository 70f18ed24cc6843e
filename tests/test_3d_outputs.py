"""3D runs end to end: scene keys, records, the 3D work equation, files, VTU, validate."""

import json

import numpy as np
import pytest

from trisplit.engine3d.lattice3 import new_face_area
from trisplit.errors import SceneError
from trisplit.io.validate.tetrahedra import check_state3
from trisplit.model.run import simulate
from trisplit.model.scene import Scene, load_scene

SMALL = {"specimen": {"dim": 3, "nx": 2, "ny": 2, "nz": 2}, "loading": {"sigma_max": 1.5}}


def _surface(verts):
    v = verts.astype(np.float64)
    total = 0.0
    for f in ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)):
        p = v[:, f]
        total += 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    return total


def test_scene_keys_and_2d_dicts_unchanged():
    s2 = Scene.from_dict({})
    assert s2.specimen.dim == 2 and "dim" not in s2.to_dict()["specimen"]
    s3 = Scene.from_dict(SMALL)
    assert s3.to_dict()["specimen"]["dim"] == 3 and s3.to_dict()["specimen"]["nz"] == 2
    assert Scene.from_dict(s3.to_dict()) == s3
    with pytest.raises(SceneError, match="specimen.dim"):
        Scene.from_dict({"specimen": {"dim": 4}})
    # every built-in rule runs in 3D; a rule registered for 2D grains is refused by name,
    # one registered for both runs with w = 3
    from trisplit.engine.rules import RULE_DIMS, RULE_SOURCES, RULES, make_rule, register_rule

    register_rule("only-2d", RULES["paper"], "a 2D-only test rule")
    register_rule("both", RULES["paper"], "a test rule for either dimension", dims=(2, 3))
    try:
        with pytest.raises(SceneError, match="breakage.rule: expected one of .* when dim = 3"):
            Scene.from_dict({"specimen": {"dim": 3}, "breakage": {"rule": "only-2d"}})
        both = Scene.from_dict({"specimen": {"dim": 3}, "breakage": {"rule": "both"}})
        assert make_rule(both).w == 3
    finally:
        for name in ("only-2d", "both"):
            RULES.pop(name)
            RULE_SOURCES.pop(name)
            RULE_DIMS.pop(name)
    with pytest.raises(SceneError, match="loading.max_level"):
        Scene.from_dict({"specimen": {"dim": 3}, "loading": {"max_level": 127}})


def test_new_surface_is_the_exact_surface_made():
    run = simulate(Scene.from_dict(SMALL))
    st = run.state
    side = float(1 << st.S)
    made = _surface(st.vertices()) / side ** 2 - _surface(st.specimen.roots()) / side ** 2
    assert run.series["new_surface"].sum() == pytest.approx(made, rel=1e-9)
    assert run.series["splits"].sum() == (st.n_leaves - st.specimen.n_grains)
    # level counts of the state = its live grains
    assert np.bincount(st.levels(), minlength=st.level_counts.size).tolist() == st.level_counts.tolist()


def test_work_equation_3d_by_hand():
    run = simulate(Scene.from_dict(SMALL))
    s, mat = run.series, run.scene.material
    ls = s["level_splits"]
    dS = (ls * 2 * new_face_area(np.arange(ls.shape[1]))).sum(axis=1) * (mat.d0 * 1e-3) ** 2
    de = -mat.gamma * dS / ((1 - mat.mu) * s["sigma"] * mat.sigma0 * 1e6 * 8 * (mat.d0 * 1e-3) ** 3)
    assert np.allclose(s["voids_ratio"], mat.e0 + np.cumsum(de), rtol=0, atol=1e-15)
    assert (np.diff(s["voids_ratio"]) <= 0).all()


def test_3d_measures_conventions():
    from trisplit.analysis.grading import uniformity
    from trisplit.analysis.theory import compression_exponent, linear_D_3d
    from trisplit.engine.geometry import TETRAHEDRA, TRIANGLES

    n = np.round(10 * 2 ** (2.5 / 3 * np.arange(12)))
    counts = np.append(np.diff(n, prepend=0), 1)
    assert TETRAHEDRA.fractal_dimension(counts).D == pytest.approx(2.5, abs=0.01)
    assert TETRAHEDRA.fractal_dimension(counts).D == 1.5 * TRIANGLES.fractal_dimension(counts).D
    assert linear_D_3d(5) == pytest.approx(2.6)
    assert compression_exponent(2.6, 5, w=3) == pytest.approx(0.0)
    # U in 3D sizes: d60/d10 read on log2 d = -k/3 instead of -k/2
    c = np.array([3, 5, 9, 20, 7])
    assert TETRAHEDRA.uniformity(c) == pytest.approx(uniformity(c) ** (2 / 3))
    assert TETRAHEDRA.sizes(4).tolist() == pytest.approx([1, 2 ** (-1 / 3), 2 ** (-2 / 3), 0.5])


def test_quenched_scheme_and_weibull_rule_run_exact():
    for extra in ({"loading": {"scheme": "quenched", "sigma_max": 1.2}},
                  {"breakage": {"rule": "weibull"}, "loading": {"sigma_max": 0.9}}):
        data = {**SMALL, **extra, "specimen": SMALL["specimen"]}
        run = simulate(Scene.from_dict(data))
        assert run.state.n_leaves > run.state.specimen.n_grains
        rep = check_state3(run.state)
        assert rep.ok, rep.failures


def test_same_seed_same_files(tmp_path):
    scene = Scene.from_dict(SMALL)
    a = simulate(scene).write(tmp_path / "a")
    b = simulate(scene).write(tmp_path / "b")
    for name in ("series.csv", "levels.csv", "distributions.csv", "fits.csv", "grains.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    assert sa["grains"] == sb["grains"] and sa["dim"] == 3
    other = simulate(load_scene("paper_fig5", {**{f"specimen.{k}": v for k, v in
                                                  SMALL["specimen"].items()},
                                               "loading.sigma_max": 1.5}, seed=2))
    assert other.summary["grains"] != sa["grains"]


def test_cli_run_export_validate(tmp_path):
    from trisplit.cli.main import main

    out = tmp_path / "run"
    sets = ["--set", "specimen.dim=3", "--set", "specimen.nx=2", "--set", "specimen.ny=1",
            "--set", "specimen.nz=1", "--set", "loading.sigma_max=1.3"]
    assert main(["run", "--out", str(out), *sets]) == 0
    assert main(["export", str(out), "--format", "vtu"]) == 0
    assert main(["validate", str(out)]) == 0
    assert main(["validate", str(out / "export" / "crushing.pvd")]) == 0
    vtk = pytest.importorskip("vtk")
    r = vtk.vtkXMLUnstructuredGridReader()
    import xml.etree.ElementTree as ET

    last = [d.attrib["file"] for d in ET.parse(out / "export" / "crushing.pvd").iter("DataSet")][-1]
    r.SetFileName(str(out / "export" / last))
    r.Update()
    grid = r.GetOutput()
    summary = json.loads((out / "summary.json").read_text())
    assert grid.GetNumberOfCells() == summary["grains"]
    assert {grid.GetCellType(i) for i in range(grid.GetNumberOfCells())} == {vtk.VTK_TETRA}
    from vtkmodules.util.numpy_support import vtk_to_numpy

    q = vtk.vtkCellQuality()
    q.SetInputData(grid)
    q.SetQualityMeasureToVolume()
    q.Update()
    vol = vtk_to_numpy(q.GetOutput().GetCellData().GetArray("CellQuality"))
    d0 = 0.5
    assert (vol > 0).all() and vol.sum() == pytest.approx(2 * d0 ** 3, rel=1e-9)
    size = vtk_to_numpy(grid.GetCellData().GetArray("size_mm"))
    level = vtk_to_numpy(grid.GetCellData().GetArray("level"))
    assert np.allclose(size, d0 * 2.0 ** (-level / 3))
    assert np.allclose(vol, d0 ** 3 / 6 * 2.0 ** -level.astype(float), rtol=1e-9)
    # a 2D-only format is refused by name
    assert main(["export", str(out), "--format", "svg"]) == 2
    # figures of a 3D run: the outside view and plane cuts
    assert main(["figures", str(out)]) == 0
    pngs = sorted((out / "figures").glob("sections_*.png"))
    assert pngs and all(p.stat().st_size > 10_000 for p in pngs)


def test_validate_catches_a_corrupted_file(tmp_path):
    from trisplit.io.files import read_npz, write_npz
    from trisplit.io.validate.files import validate_run

    run = simulate(Scene.from_dict(SMALL))
    path = run.write(tmp_path / "r")
    z = dict(read_npz(path / "grains.npz"))
    z["coordination"] = z["coordination"].copy()
    z["coordination"][3] += 1
    write_npz(path / "grains.npz", z)
    reps = validate_run(path, "last")
    (rep,) = reps.values()
    assert not rep.ok and "coordination" in rep.failures


def test_resume_of_a_3d_run_without_a_checkpoint_starts_again(tmp_path):
    from trisplit.io.rundir import RunDir
    from trisplit.io.runner import resume_run, run_scene

    ref = run_scene(Scene.from_dict(SMALL), tmp_path / "ref").path
    d = RunDir(tmp_path / "r")
    d.start()
    d.write_scene(Scene.from_dict(SMALL))
    resume_run(d.path)
    assert (d.path / "summary.json").read_bytes() == (ref / "summary.json").read_bytes()
    assert (d.path / "grains.npz").read_bytes() == (ref / "grains.npz").read_bytes()
