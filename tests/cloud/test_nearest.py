"""The grid of cells gives the exact nearest cloud point (against scipy's k-d tree)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from handtrack.cloud.nearest import NearestGrid


def clouds():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(4000, 3))
    yield "shell", 60.0 * v / np.linalg.norm(v, axis=1, keepdims=True) + [0, 0, 400]
    yield "uniform", rng.uniform(-50, 50, (3000, 3))
    yield "plane", np.c_[rng.uniform(0, 100, (2000, 2)), np.zeros(2000)]
    yield "line", np.c_[rng.uniform(0, 100, (300, 1)), np.zeros((300, 2))]
    yield "one point", np.array([[1.0, 2.0, 3.0]])
    yield "duplicates", np.repeat(rng.uniform(0, 10, (5, 3)), 20, axis=0)
    # a dense blob and a few far strays: most cells empty
    yield "clustered", np.r_[rng.normal(0, 2, (2000, 3)), rng.uniform(-500, 500, (10, 3))]


@pytest.mark.parametrize("name,P", list(clouds()), ids=[n for n, _ in clouds()])
def test_distances_equal_the_k_d_tree(name, P):
    rng = np.random.default_rng(1)
    lo, hi = P.min(axis=0), P.max(axis=0)
    span = np.maximum(hi - lo, 1.0)
    near = P[rng.integers(0, len(P), 500)] + rng.normal(0, 1.0, (500, 3))
    box = rng.uniform(lo - 0.2 * span, hi + 0.2 * span, (500, 3))
    far = rng.uniform(lo - 3 * span, hi + 3 * span, (300, 3))  # well outside the grid
    X = np.r_[near, box, far]
    grid = NearestGrid(P)
    d, i = grid.query(X)
    dt, _ = cKDTree(P).query(X)
    np.testing.assert_allclose(d, dt, rtol=0, atol=1e-9)
    # the index names a point at that distance
    np.testing.assert_allclose(np.linalg.norm(P[i] - X, axis=1), d, atol=1e-9)


def test_cell_size_and_grid_stay_bounded():
    rng = np.random.default_rng(2)
    P = np.c_[rng.uniform(0, 1000, (5000, 2)), np.zeros(5000)]  # flat: the box has no volume
    g = NearestGrid(P, cells_per_point=2.0)
    assert np.prod(g.dims) <= 2.0 * len(P)
    g2 = NearestGrid(P, cell_mm=50.0)
    assert g2.cell_mm == 50.0
    np.testing.assert_array_equal(g2.dims, np.floor(np.ptp(P, axis=0) / 50.0) + 1)
    X = rng.uniform(-100, 1100, (400, 3))
    np.testing.assert_allclose(g2.query(X)[0], cKDTree(P).query(X)[0], atol=1e-9)


def test_max_distance_gives_up_like_an_upper_bound():
    rng = np.random.default_rng(3)
    P = rng.uniform(0, 100, (2000, 3))
    X = rng.uniform(-60, 160, (1000, 3))
    d, i = NearestGrid(P).query(X, max_distance=6.0)
    dt, _ = cKDTree(P).query(X)
    inside = dt <= 6.0
    assert inside.any() and (~inside).any()
    np.testing.assert_allclose(d[inside], dt[inside], atol=1e-9)
    assert np.all(np.isinf(d[~inside])) and np.all(i[~inside] == -1)


def test_bad_clouds_and_queries():
    with pytest.raises(ValueError, match="empty"):
        NearestGrid(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        NearestGrid(np.array([[0.0, 0.0, np.nan], [1.0, 1.0, 1.0]]))
    with pytest.raises(ValueError, match="cell_mm"):
        NearestGrid(np.zeros((3, 3)), cell_mm=0.0)
    with pytest.raises(ValueError, match="cells"):
        NearestGrid(np.array([[0.0, 0.0, 0.0], [1000.0, 1000.0, 1000.0]]), cell_mm=0.1)
    d, i = NearestGrid(np.eye(3)).query(np.array([[np.nan, 0, 0], [1.0, 0.0, 0.0]]))
    assert np.isinf(d[0]) and i[0] == -1 and d[1] == 0.0 and i[1] == 0


def test_direction_is_the_unit_vector_from_the_nearest_point():
    rng = np.random.default_rng(4)
    P = rng.uniform(0, 50, (800, 3))
    X = np.r_[rng.uniform(-10, 60, (300, 3)), P[:5]]  # the last five lie on cloud points
    d, g = NearestGrid(P).distance_and_direction(X)
    dt, it = cKDTree(P).query(X)
    np.testing.assert_allclose(d, dt, atol=1e-12)
    np.testing.assert_allclose(g[:300], (X[:300] - P[it[:300]]) / dt[:300, None], atol=1e-12)
    np.testing.assert_array_equal(g[300:], 0.0)
