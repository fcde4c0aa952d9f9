"""Distance to the previous hand's surface: against brute force."""

import numpy as np
import pytest

from handtrack.cloud.distance_filter import within_distance


def brute_force(points, surface, d_max):
    d = np.concatenate([np.linalg.norm(chunk[:, None] - surface[None], axis=2).min(axis=1)
                        for chunk in np.array_split(points, 20)])
    return d <= d_max


@pytest.mark.parametrize("d_max", [5.0, 40.0, 100.0])
def test_matches_brute_force(d_max):
    rng = np.random.default_rng(0)
    # the surface: samples on an ellipsoid (a palm) at 500 mm; a cloud around it
    u = rng.normal(size=(800, 3))
    surface = u / np.linalg.norm(u, axis=1, keepdims=True) * [45, 50, 15] + [0, 0, 500]
    points = rng.uniform([-250, -250, 250], [250, 250, 750], (4000, 3))
    near = surface[rng.integers(0, 800, 1000)] + rng.normal(0, 20, (1000, 3))
    points = np.concatenate([points, near])
    got = within_distance(points, surface, d_max)
    ref = brute_force(points, surface, d_max)
    np.testing.assert_array_equal(got, ref)
    assert 0 < got.sum() < len(points)


def test_sparse_samples_over_a_large_extent():
    """A tiny d_max over metres of samples: the k-d tree path, same answer."""
    rng = np.random.default_rng(1)
    surface = rng.uniform(-5000, 5000, (300, 3))
    points = np.concatenate([surface + rng.normal(0, 0.4, (300, 3)),
                             rng.uniform(-5000, 5000, (500, 3))])
    got = within_distance(points, surface, 0.5)
    np.testing.assert_array_equal(got, brute_force(points, surface, 0.5))
    assert 50 < got.sum() < 300


def test_boundary_is_inclusive_and_empty_inputs():
    surface = np.array([[0.0, 0.0, 0.0]])
    points = np.array([[10.0, 0, 0], [10.001, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(within_distance(points, surface, 10.0), [True, False, True])
    assert within_distance(points, np.zeros((0, 3)), 10.0).tolist() == [False] * 3
    assert within_distance(np.zeros((0, 3)), surface, 10.0).shape == (0,)
    with pytest.raises(ValueError, match="d_max"):
        within_distance(points, surface, -1.0)
