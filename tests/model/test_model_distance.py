"""The distance to the model: d3 (report 3.3) and the metaball (3.2), with derivatives."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.ellipsoid import ellipsoid_distance
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX

RNG = np.random.default_rng(3)
HALF = np.array([20.0, 8.0, 5.0])


def unit(n, rng):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


# -- d3 --------------------------------------------------------------------
def test_d3_is_zero_on_the_surface_and_minus_r_at_the_centre():
    p = unit(500, RNG) * HALF  # points of the surface: |p / h| = 1
    p /= np.linalg.norm(p / HALF, axis=1, keepdims=True)
    d, _ = ellipsoid_distance(p, HALF)
    assert np.abs(d).max() < 1e-12
    d, _ = ellipsoid_distance(np.zeros((1, 3)), HALF)
    assert d[0] == -HALF.min()
    d, _ = ellipsoid_distance([[1e-7, 0, 0], [0, 0, 1e-7]], HALF)
    np.testing.assert_allclose(d, -HALF.min(), atol=1e-6)
    # inside: (q - 1) r, so halfway to the surface along any axis is -r/2
    d, _ = ellipsoid_distance([[10.0, 0, 0], [0, 4.0, 0], [0, 0, 2.5]], HALF)
    np.testing.assert_allclose(d, -HALF.min() / 2, atol=1e-12)


def test_d3_is_the_true_distance_along_the_axes_outside():
    for axis in range(3):
        for t in (0.5, 3.0, 40.0):
            for sign in (1, -1):
                p = np.zeros((1, 3))
                p[0, axis] = sign * (HALF[axis] + t)
                d, g = ellipsoid_distance(p, HALF)
                assert d[0] == pytest.approx(t, rel=1e-12)
                # and grows at unit rate away from the surface
                np.testing.assert_allclose(g[0], np.eye(3)[axis] * sign, atol=1e-12)


def test_d3_is_continuous_across_the_surface():
    u = unit(300, RNG) * HALF
    u /= np.linalg.norm(u / HALF, axis=1, keepdims=True)
    for eps in (1e-6, 1e-9):
        d_in, _ = ellipsoid_distance(u * (1 - eps), HALF)
        d_out, _ = ellipsoid_distance(u * (1 + eps), HALF)
        assert np.all(d_in < 0) and np.all(d_out > 0)
        assert np.abs(d_out - d_in).max() < 50 * eps * HALF.max()


def test_d3_gradient_matches_finite_differences():
    p = unit(400, RNG) * HALF * RNG.uniform(0.2, 3.0, (400, 1))
    d, g = ellipsoid_distance(p, HALF)
    p = p[np.abs(d) > 1e-3]
    d, g = ellipsoid_distance(p, HALF)
    eps = 1e-6
    fd = np.empty_like(g)
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        fd[:, k] = (ellipsoid_distance(p + e, HALF)[0] - ellipsoid_distance(p - e, HALF)[0]) \
            / (2 * eps)
    rel = np.linalg.norm(g - fd, axis=1) / np.linalg.norm(g, axis=1)
    assert rel.max() < 1e-6


# -- metaball: finite differences ------------------------------------------
def random_pose(model, rng):
    a = model.zero_pose(translation=rng.uniform(-50, 50, 3) + [0, 0, 400],
                        rotvec=rng.normal(size=3) * 0.8)
    lo = np.where(np.isfinite(model.lower[6:]), model.lower[6:], -0.5)
    hi = np.where(np.isfinite(model.upper[6:]), model.upper[6:], 0.5)
    a[6:] = lo + (hi - lo) * rng.uniform(0.1, 0.9, lo.shape)
    return a


def points_near(model, a, n, rng):
    """Points around the ellipsoids: inside, near and outside the surface."""
    C, Ax, H = model.ellipsoids(a)
    e = rng.integers(0, len(C), n)
    u = unit(n, rng)
    return C[e] + np.einsum("nij,nj->ni", Ax[e], u * H[e] * rng.uniform(0.3, 2.0, (n, 1)))


def per_ellipsoid_d3(model, X, a):
    C, Ax, H = model.ellipsoids(a)
    return np.stack([ellipsoid_distance((X - C[e]) @ Ax[e], H[e])[0] for e in range(len(C))])


def fd_jacobian_check(model, a, X, eps=1e-6):
    """Relative errors of the analytic dd/dX and dd/da against central differences.

    Excludes the points whose closest ellipsoid changes between +eps and
    -eps and those within 1e-3 mm of an ellipsoid's surface (the crease of
    d3). ``eps = 1e-6`` (mm or rad) moves a point by < 1e-3 mm.
    """
    d, g, J = model.distance_and_jacobian(X, a)
    best = model.closest_ellipsoid(X, a)
    keep = np.abs(per_ellipsoid_d3(model, X, a)).min(axis=0) > 1e-3
    P = model.n_params
    fdJ = np.empty_like(J)
    for k in range(P):
        e = np.zeros(P)
        e[k] = eps
        fdJ[:, k] = (model.distance(X, a + e) - model.distance(X, a - e)) / (2 * eps)
        keep &= model.closest_ellipsoid(X, a + e) == best
        keep &= model.closest_ellipsoid(X, a - e) == best
    fdg = np.empty_like(g)
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        fdg[:, k] = (model.distance(X + e, a) - model.distance(X - e, a)) / (2 * eps)
        keep &= model.closest_ellipsoid(X + e, a) == best
        keep &= model.closest_ellipsoid(X - e, a) == best
    relJ = np.linalg.norm(J - fdJ, axis=1)[keep] / np.linalg.norm(J, axis=1)[keep]
    relg = np.linalg.norm(g - fdg, axis=1)[keep] / np.linalg.norm(g, axis=1)[keep]
    return relg, relJ, keep


@pytest.mark.parametrize("kind,side", [("full", "right"), ("full", "left"),
                                       ("glove", "right"), ("glove", "left"),
                                       ("single", "right")])
def test_metaball_derivatives_match_finite_differences(kind, side):
    model = getattr(HandModel, kind)(default_hand(side))
    for _ in range(3):
        a = random_pose(model, RNG)
        X = points_near(model, a, 300, RNG)
        relg, relJ, keep = fd_jacobian_check(model, a, X)
        assert keep.sum() > 200  # most points are away from switches
        assert relg.max() < 1e-5
        assert relJ.max() < 1e-5


def test_every_parameter_of_the_full_model_is_exercised():
    """Each column of the Jacobian is non-zero for points on its bones (no dead parameter)."""
    model = HandModel.full(default_hand())
    a = random_pose(model, RNG)
    X = points_near(model, a, 2000, RNG)
    _, _, J = model.distance_and_jacobian(X, a)
    assert np.all(np.abs(J).max(axis=0) > 1e-2)


def test_distance_and_distance_and_jacobian_agree():
    model = HandModel.full(default_hand())
    a = random_pose(model, RNG)
    X = points_near(model, a, 500, RNG)
    d, _, _ = model.distance_and_jacobian(X, a)
    np.testing.assert_array_equal(model.distance(X, a), d)
    st = model.pose(a)  # a PoseState is accepted in place of the parameters
    np.testing.assert_array_equal(model.distance(X, st), d)


def test_metaball_is_signed_and_close_to_d3_near_one_ellipsoid():
    """Away from the joints the surface is the ellipsoid's: d ~ d3 of the closest one."""
    model = HandModel.full(default_hand())
    a = model.zero_pose()
    C, Ax, H = model.ellipsoids(a)
    e = model.arch.bone_names.index("middle_mid")
    # across the middle of the middle phalanx, along its y axis
    ts = np.array([-0.5, 0.5, 2.0, 5.0])
    X = C[e] + np.outer(H[e, 1] + ts, Ax[e][:, 1])
    d = model.distance(X, a)
    assert np.all(np.sign(d) == np.sign(ts))
    np.testing.assert_allclose(d, ts, atol=0.05)


def test_selection_keeps_adjacent_fingers_apart():
    """Between two close straight fingers the point is outside; the plain sum would fuse them."""
    hand = default_hand()
    model = HandModel.full(hand)
    a = model.zero_pose()
    a[PARAM_INDEX["middle_mcp_abd"]] = np.radians(-5)  # toward the ring finger
    a[PARAM_INDEX["ring_mcp_abd"]] = np.radians(5)  # toward the middle finger
    C, _, _ = model.ellipsoids(a)
    names = model.arch.bone_names
    X = 0.5 * (C[names.index("middle_mid")] + C[names.index("ring_mid")])[None]
    d_sel = model.distance(X, a)[0]
    d3 = per_ellipsoid_d3(model, X, a)[:, 0]
    s = model.arch.blend
    d_plain = -s * np.log(np.exp(-d3 / s).sum())
    assert d3.min() > 0  # the point is outside every ellipsoid
    assert d_sel > 0.3  # mm: the selection keeps it outside
    assert d_plain < -0.5  # the sum over all 16 would put it inside: fused fingers
    # the selection is the closest ellipsoid and its bone neighbours: one finger only
    best = model.closest_ellipsoid(X, a)[0]
    sel = {int(best), *[int(k) for k in model.arch.ell_links[best] if k >= 0]}
    fingers = {names[k].split("_")[0] for k in sel}
    assert fingers in ({"middle"}, {"ring"})


@pytest.mark.parametrize("kind,side", [("full", "right"), ("full", "left"), ("glove", "right"),
                                       ("single", "left")])
def test_fast_kernel_matches_the_reference_kernel(kind, side):
    """The blocked float32/float64 path gives the plain per-point kernel's numbers."""
    from handtrack.model import kernels

    model = getattr(HandModel, kind)(default_hand(side))
    m = model.arch
    for _ in range(2):
        a = random_pose(model, RNG)
        far = unit(200, RNG) * RNG.uniform(300, 3000, (200, 1))  # up to 3 m away
        X = np.vstack([points_near(model, a, 3000, RNG),
                       RNG.uniform(-150, 150, (500, 3)) + a[:3], far + a[:3]])
        st = model.pose(a)
        d0, g0, J0, best0 = kernels.metaball(X, st.centers, st.world_to_local, m.ell_half,
                                             m.ell_links, m.ell_params, st.twists, m.blend,
                                             True, m.n_params)
        d, g, J = model.distance_and_jacobian(X, a)
        np.testing.assert_array_equal(model.closest_ellipsoid(X, a), best0)
        np.testing.assert_allclose(d, d0, rtol=0, atol=1e-11)
        np.testing.assert_allclose(g, g0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, J0, rtol=0, atol=1e-10 * np.abs(J0).max())
        d1, g1 = model.distance_and_gradient(X, a)
        np.testing.assert_array_equal(d1, d)
        np.testing.assert_array_equal(g1, g)
    assert model.distance(np.zeros((0, 3)), a).shape == (0,)


def test_vectorised_exp_and_log_are_accurate():
    from numba import njit

    from handtrack.model.kernels import EXP_CUTOFF, exp_neg, log_small

    @njit
    def run(x, y):
        e = np.empty_like(x)
        lg = np.empty_like(y)
        for i in range(x.shape[0]):
            e[i] = exp_neg(x[i])
        for i in range(y.shape[0]):
            lg[i] = log_small(y[i])
        return e, lg

    x = np.r_[0.0, 1e-300, 0.5 * np.log(2), 1.5 * np.log(2), EXP_CUTOFF, EXP_CUTOFF + 1e-9,
              RNG.uniform(0, EXP_CUTOFF, 20000)]
    y = np.r_[1.0, np.nextafter(1.0, 2.0), 2.0, 45.0, RNG.uniform(1, 45, 20000),
              RNG.uniform(1, 1 + 1e-3, 1000)]
    e, lg = run(x, y)
    ref = np.where(x <= EXP_CUTOFF, np.exp(-x), 0.0)
    assert e[0] == 1.0 and lg[0] == 0.0  # exact where the blend relies on it
    assert e[5] == 0.0
    assert np.max(np.abs(e - ref) / np.maximum(ref, 1e-300)) < 5e-16
    assert np.max(np.abs(lg - np.log(y))) < 1e-15


def test_parallel_kernel_gives_the_same_numbers():
    model = HandModel.full(default_hand())
    a = random_pose(model, RNG)
    X = points_near(model, a, 5000, RNG)
    d, g, J = model.distance_and_jacobian(X, a)
    dp, gp, Jp = model.distance_and_jacobian(X, a, parallel=True)
    np.testing.assert_array_equal(dp, d)
    np.testing.assert_array_equal(gp, g)
    np.testing.assert_array_equal(Jp, J)
    np.testing.assert_array_equal(model.distance(X, a, parallel=True), d)


@pytest.mark.parametrize("side", ["right", "left"])
def test_three_ellipsoid_palm_derivatives_and_kinematics(side):
    """The palm as three ellipsoids (report 3.2's "more ellipsoids"): same joints, exact
    derivatives, and a palm as thick at its sides as in its middle."""
    hand = default_hand(side)
    one, three = HandModel.full(hand), HandModel.full(hand, palm_ellipsoids=3)
    assert (one.n_ellipsoids, three.n_ellipsoids) == (16, 18)
    a = random_pose(three, RNG)
    np.testing.assert_array_equal(three.joints(a), one.joints(a))
    X = points_near(three, a, 300, RNG)
    relg, relJ, keep = fd_jacobian_check(three, a, X)
    assert keep.sum() > 200
    assert relg.max() < 1e-5 and relJ.max() < 1e-5
    # thickness through the palm near its radial edge (toward the index MCP): along the palm's
    # normal, the surface is farther out with three ellipsoids than with one
    z = np.linspace(-30.0, 30.0, 601)
    rest = hand.joint("index_mcp") * np.array([0.6, 0.85, 1.0])
    line = rest + np.outer(z, [0.0, 0.0, 1.0])
    a0 = one.zero_pose()
    inside1 = np.ptp(z[one.distance(line, a0) < 0])
    inside3 = np.ptp(z[three.distance(line, a0) < 0])
    assert inside3 > inside1 + 4.0, (inside1, inside3)


@pytest.mark.parametrize("palm,robust,scale", [(1, None, 1.0), (3, None, 0.7), (3, 4.0, 0.3),
                                               (1, 4.0, 2.0)])
def test_normal_equations_equal_the_jacobian_route(palm, robust, scale):
    """``distance_normal_equations`` = J^T J and J^T r of the (Huber) rows, J never formed."""
    from handtrack.fit.energy import huber

    model = HandModel.full(default_hand(), palm_ellipsoids=palm)
    a = random_pose(model, RNG)
    X = points_near(model, a, 3000, RNG)
    d, _, J = model.distance_and_jacobian(X, a)
    d3, H, b, r3 = model.distance_normal_equations(X, a, robust_mm=robust, scale=scale)
    np.testing.assert_array_equal(d3, d)
    r, Jr = huber(d, J.copy(), robust) if robust is not None else (d, J)
    if robust is not None:
        assert np.any(np.abs(d) > robust)  # the outlier rows are exercised
    r, Jr = scale * r, scale * Jr
    np.testing.assert_allclose(r3, r, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(H, Jr.T @ Jr, rtol=1e-10, atol=1e-10 * np.abs(H).max())
    np.testing.assert_allclose(b, Jr.T @ r, rtol=1e-10, atol=1e-10 * np.abs(b).max())
    np.testing.assert_array_equal(H, H.T)


def test_normal_equations_refuse_threads():
    model = HandModel.full(default_hand())
    with pytest.raises(ValueError, match="one core"):
        model._metaball(np.zeros((4, 3)), model.zero_pose(), 3, True,
                        (0.0, 1.0, np.zeros((26, 26)), np.zeros(26), np.zeros(4)))
