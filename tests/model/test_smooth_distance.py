"""The smooth ellipsoid distances ('radial', 'sampson') beside d3: values, gradients against
finite differences, smoothness across the surface, and the metaball kernels with each."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model import kernels
from handtrack.model.ellipsoid import DISTANCES, distance_kind, ellipsoid_distance
from handtrack.model.hand_model import HandModel

RNG = np.random.default_rng(5)
HALF = np.array([20.0, 8.0, 5.0])


def surface_points(n):
    u = RNG.normal(size=(n, 3)) * HALF
    return u / np.linalg.norm(u / HALF, axis=1, keepdims=True)


def fd_gradient(p, kind, eps=1e-6):
    fd = np.empty_like(p)
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        fd[:, k] = (ellipsoid_distance(p + e, HALF, kind)[0]
                    - ellipsoid_distance(p - e, HALF, kind)[0]) / (2 * eps)
    return fd


@pytest.mark.parametrize("kind", ["radial", "sampson"])
def test_zero_on_the_surface_negative_inside_and_exact_along_the_axes(kind):
    d, _ = ellipsoid_distance(surface_points(300), HALF, kind)
    assert np.abs(d).max() < 1e-12
    inside = surface_points(300) * RNG.uniform(0.05, 0.95, (300, 1))
    outside = surface_points(300) * RNG.uniform(1.05, 4.0, (300, 1))
    assert np.all(ellipsoid_distance(inside, HALF, kind)[0] < 0)
    assert np.all(ellipsoid_distance(outside, HALF, kind)[0] > 0)
    for axis in range(3):
        for t in (-0.5 * HALF[axis], 2.0, 30.0):  # inside and outside along each axis
            p = np.zeros((1, 3))
            p[0, axis] = HALF[axis] + t
            d, g = ellipsoid_distance(p, HALF, kind)
            assert d[0] == pytest.approx(t, rel=1e-9)
            np.testing.assert_allclose(g[0], np.eye(3)[axis], atol=1e-9)


@pytest.mark.parametrize("kind", DISTANCES)
def test_gradient_matches_finite_differences(kind):
    p = surface_points(400) * RNG.uniform(0.2, 3.0, (400, 1))
    d, g = ellipsoid_distance(p, HALF, kind)
    keep = np.abs(d) > 1e-3  # d3's crease on the surface
    rel = np.linalg.norm(g[keep] - fd_gradient(p[keep], kind), axis=1) / np.linalg.norm(
        g[keep], axis=1)
    assert rel.max() < 1e-6


def test_smooth_distances_have_no_gradient_jump_across_the_surface_d3_has():
    u = surface_points(300)
    jump = {}
    for kind in DISTANCES:
        g_in = ellipsoid_distance(u * (1 - 1e-8), HALF, kind)[1]
        g_out = ellipsoid_distance(u * (1 + 1e-8), HALF, kind)[1]
        jump[kind] = np.linalg.norm(g_out - g_in, axis=1).max()
    # d3: |p| grad q outside, r grad q inside, up to a factor 20/5 apart
    assert jump["d3"] > 0.5
    assert jump["radial"] < 1e-5 and jump["sampson"] < 1e-5
    # on the surface sampson's gradient is the unit normal; d3's and radial's are longer
    g = ellipsoid_distance(u * (1 + 1e-9), HALF, "sampson")[1]
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-6)
    assert np.linalg.norm(ellipsoid_distance(u * (1 + 1e-9), HALF, "radial")[1], axis=1).max() > 1.3


def test_unknown_distance_is_refused():
    with pytest.raises(ValueError, match="unknown distance"):
        distance_kind("euclid")
    with pytest.raises(ValueError, match="unknown distance"):
        HandModel.full(default_hand()).distance_name = "euclid"


@pytest.mark.parametrize("kind", ["radial", "sampson"])
def test_metaball_kernels_agree_and_the_jacobian_matches_finite_differences(kind):
    model = HandModel.full(default_hand(), palm_ellipsoids=3)
    model.distance_name = kind
    a = model.zero_pose(translation=(0, 0, 400), rotvec=(0.2, -0.3, 0.4))
    a[10], a[11], a[14] = 0.5, 0.6, 0.4
    X = RNG.normal(0, 35, (2000, 3)) + model.joints(a)[9]
    d, g, J = model.distance_and_jacobian(X, a)
    st, m = model.pose(a), model.arch
    d0, g0, J0, _ = kernels.metaball(X, st.centers, st.world_to_local, m.ell_half, m.ell_links,
                                     m.ell_params, st.twists, m.blend, True, m.n_params,
                                     distance_kind(kind))
    np.testing.assert_allclose(d, d0, atol=1e-9)
    np.testing.assert_allclose(J, J0, atol=1e-8)
    eps = 1e-6
    for k in (0, 4, 10, 11, 20):
        da = np.zeros(26)
        da[k] = eps
        fd = (model.distance(X, a + da) - model.distance(X, a - da)) / (2 * eps)
        np.testing.assert_allclose(J[:, k], fd, atol=2e-5)
    # the normal equations' path gives the same rows
    H = np.zeros((26, 26))
    b = np.zeros(26)
    r = np.zeros(len(X))
    model._metaball(X, a, 3, False, (0.0, 1.0, H, b, r))
    np.testing.assert_allclose(H, J.T @ J, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(b, J.T @ d, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("kind", ["radial", "sampson"])
def test_parallel_kernel_gives_the_same_numbers(kind):
    model = HandModel.full(default_hand())
    model.distance_name = kind
    a = model.zero_pose(translation=(0, 0, 400), rotvec=(0.3, 0.1, -0.2))
    X = RNG.normal(0, 40, (4000, 3)) + model.joints(a)[9]
    d, g, J = model.distance_and_jacobian(X, a)
    dp, gp, Jp = model.distance_and_jacobian(X, a, parallel=True)
    np.testing.assert_array_equal(dp, d)
    np.testing.assert_array_equal(gp, g)
    np.testing.assert_array_equal(Jp, J)


@pytest.mark.parametrize("kind", DISTANCES)
def test_points_at_and_near_an_ellipsoid_centre_stay_finite(kind):
    # the fast kernel clamps its denominators (a max with a constant, so that the
    # loops vectorise); at and within a micrometre of a centre the values stay finite
    # and agree with the reference kernel
    model = HandModel.full(default_hand(), palm_ellipsoids=3)
    model.distance_name = kind
    a = model.zero_pose(translation=(0, 0, 400))
    C = model.ellipsoids(a)[0]
    X = np.vstack([C, C + 1e-9, C + np.array([1e-4, -2e-4, 3e-4])])
    d, g, J = model.distance_and_jacobian(X, a)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(g)) and np.all(np.isfinite(J))
    assert np.all(d < 0)  # inside
    st, m = model.pose(a), model.arch
    d0 = kernels.metaball(X, st.centers, st.world_to_local, m.ell_half, m.ell_links,
                          m.ell_params, st.twists, m.blend, False, m.n_params,
                          distance_kind(kind))[0]
    np.testing.assert_allclose(d, d0, atol=1e-6)
