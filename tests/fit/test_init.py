"""The initialisation's compiled helpers against the NumPy formulas they replace."""

from __future__ import annotations

import numpy as np

from handtrack.cloud.nearest import point_bounds
from handtrack.fit.init import _components, _in_range, _principal_axes


def test_in_range_is_finite_and_near_the_viewpoint():
    rng = np.random.default_rng(0)
    P = rng.normal(0.0, 1.0, (500, 3)) * [3000.0, 3000.0, 9000.0]
    P[::17, 1] = np.nan
    P[::23, 2] = np.inf
    P[::29, 0] = -np.inf
    P[5] = [1e300, 1e300, 0.0]            # overflows when squared: never in range
    vp = np.array([10.0, -20.0, 30.0])
    with np.errstate(invalid="ignore", over="ignore"):
        want = np.isfinite(P).all(axis=1) & (np.linalg.norm(P - vp, axis=1) < 5000.0)
    got = _in_range(P, vp, 5000.0)
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < len(P) and not got[5]


def test_principal_axes_are_the_svd_ones_up_to_sign():
    rng = np.random.default_rng(1)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    P = (rng.normal(size=(5000, 3)) * [60.0, 25.0, 8.0]) @ R.T + [40.0, -10.0, 500.0]
    c, axes, std = _principal_axes(P)
    u, s, vt = np.linalg.svd(P - P.mean(axis=0), full_matrices=False)
    np.testing.assert_allclose(c, P.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(std, s / np.sqrt(len(P) - 1), rtol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(axes * vt.T, axis=0)), 1.0, atol=1e-9)
    assert np.allclose(axes.T @ axes, np.eye(3), atol=1e-12)
    assert np.all(np.diff(std) < 0)


def test_components_label_the_voxel_clusters():
    rng = np.random.default_rng(2)
    a = rng.normal(0.0, 5.0, (300, 3))
    b = rng.normal(0.0, 5.0, (200, 3)) + [200.0, 0.0, 0.0]  # 200 mm away: apart
    P = np.vstack([a, b])
    lo, hi, finite = point_bounds(P)
    assert finite
    np.testing.assert_array_equal(lo, P.min(axis=0))
    np.testing.assert_array_equal(hi, P.max(axis=0))
    labels, n = _components(P, 8.0)
    assert n >= 2
    assert len(set(labels[:300])) == 1 and len(set(labels[300:])) == 1
    assert labels[0] != labels[300]
