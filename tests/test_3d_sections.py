"""Plane cuts of a 3D specimen: the cut polygons tile the section exactly."""

import numpy as np
import pytest

from trisplit.engine3d.grains3 import Grains3
from trisplit.engine3d.specimen3 import Specimen3
from trisplit.engine3d.split3 import split_batch
from trisplit.plots.sections import draw_exterior, draw_section, section_polygons


def _area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@pytest.mark.parametrize("axis,at", [(2, 0.37), (0, 1.61), (1, 0.5)])
def test_section_polygons_tile_the_cut(axis, at):
    g = Grains3(Specimen3(2, 2, 1))
    rng = np.random.default_rng(1)
    for _ in range(6):
        split_batch(g, np.flatnonzero(rng.random(g.n_leaves) < 0.4), 1)
    v = g.vertices_float()
    if at >= v[..., axis].max():
        at = 0.5 * v[..., axis].max()
    polys, idx = section_polygons(v, axis, at)
    box = v.reshape(-1, 3).max(axis=0)
    others = [a for a in range(3) if a != axis]
    assert sum(_area(p) for p in polys) == pytest.approx(box[others[0]] * box[others[1]], rel=1e-12)
    assert len(set(idx.tolist())) == len(idx)
    assert all(len(p) in (3, 4) for p in polys)


def test_pictures_draw():
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    g = Grains3(Specimen3(2, 1, 1))
    split_batch(g, np.arange(6), 1)
    fig = Figure()
    pc = draw_section(fig.add_subplot(1, 2, 1), g.vertices_float(0.5), g.levels(), 0.5)
    assert len(pc.get_paths()) > 0
    pc3 = draw_exterior(fig.add_subplot(1, 2, 2, projection="3d"), g.vertices_float(0.5),
                        g.levels(), 0.5)
    # faces on the walls x = max, y = 0, z = max: each wall (1 x 1 or 2 x 1 cubes) fully covered
    assert len(pc3.get_array()) >= 3 * 2
