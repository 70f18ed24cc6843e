"""Periodic 3D specimens: faces across the box touch, checked exactly after every increment."""

import numpy as np
import pytest

from helpers import slow_but
from trisplit.engine3d.contacts3 import contact_pairs, touch
from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.io.validate.tetrahedra import check_state3, check_tetrahedra
from trisplit.model.run import simulate
from trisplit.model.scene import Scene
from trisplit.model.simulation import Simulation


def _scene(n, seed=1, **loading):
    return Scene.from_dict({"seed": seed, "specimen": {"dim": 3, "nx": n[0], "ny": n[1],
                                                        "nz": n[2], "boundary": "periodic"},
                            "loading": {"sigma_max": 3.0, "max_grains": 450, **loading}})


def test_a_periodic_cube_has_no_walls_and_touches_across():
    g = Grains3(Specimen3(1, 1, 1, "periodic"))
    # every face touches a grain: 4 faces, 4 distinct grains (one plane per contact)
    assert g.coordination().tolist() == [4] * 6 and (g.cnt[:6, 1] == 0).all()
    w = Grains3(Specimen3(1, 1, 1))
    assert w.cnt[:6, 1].tolist() == [2] * 6  # the same cube with walls: two faces on walls
    # (x, y, z) meets (y, z, x) only across x = 0 / x = 1
    assert not touch(g.V, 0, 3) and touch(g.V, 0, 3, g.specimen.box, True)
    assert check_state3(g).ok
    # the walls' check on a periodic state fails: the recompute is not vacuous
    # (in a single cube C is 4 either way: 2 grains + 2 walls, or 4 grains; the pairs differ)
    kept = contact_pairs(g)
    assert len(kept) == 12 and len(contact_pairs(w)) == 6
    rep = check_tetrahedra(g.vertices(), g.levels(), g.S, g.specimen.box, g.coordination(), kept)
    assert not rep.ok and "contacts" in rep.failures


@pytest.mark.parametrize("n", slow_but([(1, 1, 1), (1, 2, 2), (2, 1, 3), (2, 2, 2)], (1, 2, 2)))
def test_periodic_contacts_agree_with_the_recompute_after_every_increment(n):
    sim = Simulation(_scene(n, seed=sum(n)))
    checked = 0
    while not sim.stopped:
        if sim.step() is None:
            break
        rep = check_state3(sim.state)
        assert rep.ok, (sim.increment, rep.failures)
        checked += 1
    assert checked > 50 and sim.state.n_leaves > 250
    assert sim.state.coordination().min() >= 4 and (sim.state.cnt[sim.state.leaf_ids(), 1] == 0).all()


def test_periodic_runs_repeat_and_differ_from_walls(tmp_path):
    a = simulate(_scene((2, 2, 2), seed=4)).write(tmp_path / "a")
    b = simulate(_scene((2, 2, 2), seed=4)).write(tmp_path / "b")
    for name in ("summary.json", "series.csv", "grains.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    walls = simulate(Scene.from_dict({"seed": 4, "specimen": {"dim": 3, "nx": 2, "ny": 2,
                                                               "nz": 2},
                                      "loading": {"sigma_max": 3.0, "max_grains": 700}}))
    per = simulate(_scene((2, 2, 2), seed=4))
    # no walls: initial grains have C = 4 either way, but the deeper ones touch fewer bodies
    assert per.state.cnt[per.state.leaf_ids(), 1].sum() == 0
    assert walls.state.cnt[walls.state.leaf_ids(), 1].sum() > 0
    assert per.summary["increments"] != walls.summary["increments"] or \
        per.summary["grains"] != walls.summary["grains"]


def test_periodic_files_validate_and_export(tmp_path):
    from trisplit.cli.main import main

    out = tmp_path / "r"
    assert main(["run", "--out", str(out), "--quiet", "--set", "specimen.dim=3",
                 "--set", "specimen.boundary=periodic", "--set", "specimen.nx=2",
                 "--set", "specimen.ny=1", "--set", "specimen.nz=1",
                 "--set", "loading.sigma_max=1.6", "--set", "output.geometry=true"]) == 0
    assert main(["validate", str(out)]) == 0
    assert main(["export", str(out), "--format", "vtu"]) == 0
    import meshio

    from trisplit.io.validate.tetrahedra import validate_vtu3
    vtus = sorted((out / "export").rglob("*.vtu"))
    assert vtus
    rep = validate_vtu3(meshio.read(vtus[-1]))
    assert rep.ok, rep.failures
    assert np.asarray(meshio.read(vtus[-1]).field_data["periodic"]).reshape(-1)[0] == 1
