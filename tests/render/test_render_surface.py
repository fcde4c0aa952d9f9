"""Marching-cubes surface of the model: on the zero level, closed, scaling as the hand."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX
from handtrack.render.surface import boundary_edges, mesh_area, model_surface, surface_bounds


def _pose(model):
    a = model.zero_pose(translation=(10.0, -20.0, 400.0), rotvec=(0.3, -0.2, 0.5))
    a[PARAM_INDEX["middle_pip_flex"]] = 0.7
    a[PARAM_INDEX["thumb_cmc_abd"]] = 0.3
    return a


@pytest.fixture(scope="module")
def model():
    return HandModel.full(default_hand())


@pytest.mark.parametrize("spacing", [2.0, 4.0])
def test_vertices_lie_on_the_zero_level(model, spacing):
    a = _pose(model)
    v, f, n = model_surface(model, a, spacing=spacing)
    assert len(v) > 500 and f.shape[1] == 3
    d = model.distance(v, a)
    assert np.abs(d).max() < spacing / 2
    # every grid-sampled point of the box that is inside the hand is enclosed: the
    # vertices stay inside the ellipsoids' box
    lo, hi = surface_bounds(model, a, margin=0.0)
    assert np.all(v >= lo) and np.all(v <= hi)


def test_surface_is_closed_and_wound_outward(model):
    a = _pose(model)
    v, f, n = model_surface(model, a, spacing=3.0)
    assert boundary_edges(f) == 0
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    # normals point outward: the distance grows along them
    d_out = model.distance(v + 0.5 * n, a)
    d_in = model.distance(v - 0.5 * n, a)
    assert np.mean(d_out > d_in) > 0.99
    # faces are wound counter-clockwise seen from outside
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    agree = np.einsum("ij,ij->i", fn, n[f].mean(axis=1)) > 0
    assert agree.mean() > 0.99
    # and the enclosed volume (divergence theorem) is positive and hand-sized
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    assert 1.5e5 < vol < 6e5  # mm^3: an adult hand is ~ 4e5


def test_area_scales_as_the_hand(model):
    hand = default_hand()
    big = HandModel.full(hand.scaled(1.25))
    a = model.zero_pose(translation=(0.0, 0.0, 400.0))
    a2 = big.zero_pose(translation=(0.0, 0.0, 400.0))
    A1 = mesh_area(*model_surface(model, a, spacing=2.0)[:2])
    A2 = mesh_area(*model_surface(big, a2, spacing=2.5)[:2])  # same grid relative to size
    assert A2 / A1 == pytest.approx(1.25 ** 2, rel=0.03)
    # and it follows the pose rigidly: a moved hand has the same area
    a3 = model.zero_pose(translation=(-50.0, 30.0, 600.0), rotvec=(0.0, 1.0, 0.0))
    assert mesh_area(*model_surface(model, a3, spacing=2.0)[:2]) == pytest.approx(A1, rel=0.02)


def test_mesh_helpers_on_a_cube():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                  [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float) * 2.0
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    f = np.array([t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])
    assert mesh_area(v, f) == pytest.approx(24.0)
    assert boundary_edges(f) == 0
    assert boundary_edges(f[:-1]) == 3


def test_bad_spacing(model):
    with pytest.raises(ValueError):
        model_surface(model, model.zero_pose(), spacing=0.0)
