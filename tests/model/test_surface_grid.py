"""model/surface.py's grid distance: evaluated near the surface only (coarse to fine),
the same marching-cubes surface as from every grid point."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from skimage.measure import marching_cubes

from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.model.surface import grid_distance, surface_bounds


def _mesh(vol, spacing):
    v, f, _, _ = marching_cubes(vol, 0.0, spacing=(spacing,) * 3, gradient_direction="descent",
                                allow_degenerate=False)
    return v, f


def _grid(model, st, spacing):
    lo, hi = surface_bounds(model, st, margin=2.0 * spacing)
    return lo, np.ceil((hi - lo) / spacing).astype(int) + 1


@pytest.mark.parametrize("scale", [1.0, 1.2, 0.8])
def test_same_surface_as_every_point_over_random_poses(scale):
    model = HandModel.full(default_hand().scaled(scale), palm_ellipsoids=3)
    rng = np.random.default_rng(int(scale * 10))
    spacing = 3.5
    for _ in range(12):
        p = np.zeros(model.n_params)
        p[3:6] = rng.normal(0, 1, 3)
        p[6:] = rng.uniform(-0.3, 1.3, model.n_params - 6)   # fists, spreads, crossings
        st = model.pose(p)
        lo, n = _grid(model, st, spacing)
        full = grid_distance(model, st, lo, n, spacing, coarse=False)
        fast = grid_distance(model, st, lo, n, spacing)
        inside = full < 0
        assert np.array_equal(fast < 0, inside)
        # near the surface the values themselves, far from it the sign only
        a, b = _mesh(full, spacing), _mesh(fast, spacing)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        if scale < 1.0:   # its thinnest ellipsoid is too thin for the coarse grid: all points
            np.testing.assert_array_equal(full, fast)
        else:
            assert (np.abs(fast) == 1e3).mean() > 0.4


def test_a_thin_part_the_coarse_grid_misses_makes_every_point_evaluated():
    """A sphere with a thin rod (radius 1.2 mm, between the coarse points) sticking out
    of it: the coarse pass sees only the sphere, the fine band's border sees the rod
    cross it, and the whole grid is evaluated: the rod's surface is there."""
    c = np.array([20.0, 20.0, 20.0])

    def distance(pts, st):
        sphere = np.linalg.norm(pts - c, axis=1) - 9.0
        q = pts - (c + [0.0, 4.8, 4.8])        # near fine points 7, 7, off the coarse ones
        rod = np.where((q[:, 0] > 0) & (q[:, 0] < 40.0), np.hypot(q[:, 1], q[:, 2]) - 1.2, 1e2)
        return np.minimum(sphere, rod)

    model = SimpleNamespace(pose=lambda p: p, distance=distance,
                            arch=SimpleNamespace(ell_half=np.full((1, 3), 9.0)))
    lo, n = np.zeros(3), np.array([25, 17, 17])
    full = grid_distance(model, None, lo, n, 3.5, coarse=False)
    fast = grid_distance(model, None, lo, n, 3.5)
    np.testing.assert_array_equal(full, fast)
    assert (full[:, 7, 7] < 0).sum() > 8   # the rod is in the volume, far out of the sphere
