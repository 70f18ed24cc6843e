import pytest

from trisplit.engine.grains import Grains
from trisplit.engine.specimen import Specimen
from trisplit.errors import SceneError
from trisplit.io.validate.geometry import check_state


@pytest.mark.parametrize("pattern", ["alike", "alternating"])
@pytest.mark.parametrize("boundary", ["walls", "periodic"])
@pytest.mark.parametrize("shape", [(5, 5), (3, 3), (4, 7)])
def test_initial_array_is_exact_and_every_grain_has_c3(pattern, boundary, shape):
    g = Grains(Specimen(*shape, pattern, boundary))
    assert g.n_leaves == 2 * shape[0] * shape[1]
    assert g.coordination().tolist() == [3] * g.n_leaves
    report = check_state(g)
    assert report.ok, report.failures


def test_default_is_the_papers_fifty_grains():
    assert Specimen().n_grains == 50


def test_alternating_pattern_is_a_checkerboard():
    d = Specimen(3, 2, "alternating").diagonals().reshape(2, 3)
    assert d.tolist() == [[1, -1, 1], [-1, 1, -1]]


@pytest.mark.parametrize("kwargs, match", [
    ({"nx": 0}, "specimen.nx"),
    ({"ny": 2.5}, "specimen.ny"),
    ({"pattern": "zigzag"}, "specimen.pattern"),
    ({"boundary": "open"}, "specimen.boundary"),
    ({"nx": 2, "boundary": "periodic"}, "periodic"),
])
def test_bad_specimens_are_named(kwargs, match):
    with pytest.raises(SceneError, match=match):
        Specimen(**kwargs)
