"""Energy terms E1/E2, their Jacobians, the distance fields, visibility and the report's Fig. 17."""

import numpy as np
import pytest
from fit_cloud_sampler import model_mesh, sample_visible_cloud, visible_faces
from scipy.spatial import cKDTree

from handtrack.fit.distance_map import DistanceMap, NearestCloudPoint, make_field
from handtrack.fit.energy import (
    CloudToModel,
    ModelToCloud,
    Objective,
    huber,
    visible_samples,
)
from handtrack.fit.frame import FitSettings, build_objective, model_surface_samples
from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX


@pytest.fixture(scope="module")
def model():
    return HandModel.full(default_hand())


def bent_pose(model):
    a = model.zero_pose(translation=(-80.0, -5.0, 400.0), rotvec=(0.2, -0.3, 0.1))
    a[6:] = np.radians([20, 15, 25, 20] + [30, 5, 40, 20, 20, 0, 30, 20, 35, -5, 45, 25,
                                           40, -8, 50, 30])
    return a


def fist_pose(model):
    a = model.zero_pose(translation=(-70.0, 10.0, 380.0), rotvec=(-0.3, 0.2, -0.4))
    a[6:] = np.radians([40, 20, 40, 40] + [70, 0, 80, 50] * 4)
    return a


def fd_jacobian(f, a, h=1e-6):
    cols = []
    for k in range(a.size):
        e = np.zeros_like(a)
        e[k] = h
        cols.append((f(a + e) - f(a - e)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.fixture(scope="module")
def samples(model):
    return model_surface_samples(model, bent_pose(model), spacing_mm=3.5, n_max=400)


def test_surface_samples_lie_on_the_surface_and_move_with_the_bones(model, samples):
    a = bent_pose(model)
    local, bones, normals = samples
    assert local.shape == (400, 3) and bones.shape == (400,) and normals.shape == (400, 3)
    X = model.attached_points(local, bones, a)
    d = np.abs(model.distance(X, a))
    assert np.quantile(d, 0.99) < 0.05 and d.max() < 0.5
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    # at another pose the points follow their bones and stay on (near) the surface,
    # and the normals still point outward
    b = fist_pose(model)
    Xb = model.attached_points(local, bones, b)
    db = np.abs(model.distance(Xb, b))
    assert np.median(db) < 0.3 and np.quantile(db, 0.9) < 1.5
    st = model.pose(b)
    nb = np.einsum("mij,mj->mi", st.Rb[bones], normals)
    grows = model.distance(Xb + nb, b) - model.distance(Xb - nb, b)
    assert np.mean(grows > 0) > 0.95


def test_cloud_to_model_jacobian_matches_finite_differences(model, samples):
    a = bent_pose(model)
    rng = np.random.default_rng(0)
    X = model.attached_points(samples.local, samples.bones, a) + rng.normal(0, 3, (400, 3))
    for robust in (None, 2.0):
        term = CloudToModel(X, robust_mm=robust)
        r, J = term.residuals(model, model.pose(a))
        assert r.shape == (400,) and J.shape == (400, model.n_params)
        Jn = fd_jacobian(lambda p, t=term: t.residuals(model, model.pose(p), False)[0], a)
        assert np.median(np.abs(J - Jn)) < 1e-6
        assert np.quantile(np.abs(J - Jn), 0.99) < 1e-3 * np.abs(J).max()


@pytest.mark.parametrize("mode", ["edt", "nearest"])
def test_model_to_cloud_jacobian_matches_finite_differences(model, samples, mode):
    a = bent_pose(model)
    rng = np.random.default_rng(1)
    cloud = model.attached_points(samples.local, samples.bones, a) + rng.normal(0, 4, (400, 3))
    field = make_field(cloud, mode, voxel_mm=2.5)
    term = ModelToCloud(samples, field)
    b = a + rng.normal(0, 0.03, a.size)  # off the cloud so the distances are not 0
    r, J = term.residuals(model, model.pose(b))
    assert J.shape == (len(term), model.n_params)
    Jn = fd_jacobian(lambda p: term.residuals(model, model.pose(p), False)[0], b, h=1e-7)
    # trilinear cells and nearest-point switches make rare rows non-smooth
    ok = np.all(np.abs(J - Jn) < 1e-4 * (1 + np.abs(J)), axis=1)
    assert ok.mean() > 0.97


def test_huber_is_least_squares_of_rho_with_the_right_gradient():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(50, 3))
    b = rng.normal(0, 6, 50)
    c = 2.0

    def rho(r):
        a = np.abs(r)
        return np.where(a <= c, r * r, 2 * c * a - c * c)

    x = rng.normal(size=3)
    r = A @ x - b
    r2, J2 = huber(r, A.copy(), c)
    np.testing.assert_allclose(r2 ** 2, rho(r), rtol=1e-12)
    assert np.any(np.abs(r) > c) and np.any(np.abs(r) < c)
    # gradient of 0.5 * sum rho by finite differences
    g = J2.T @ r2
    gn = fd_jacobian(lambda p: np.array([0.5 * rho(A @ p - b).sum()]), x)[0]
    np.testing.assert_allclose(g, gn, rtol=1e-6, atol=1e-6)


def test_distance_map_close_to_the_exact_nearest_distance():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(3000, 3))
    cloud = 40.0 * v / np.linalg.norm(v, axis=1, keepdims=True) + [0, 0, 400]  # a sphere shell
    voxel = 2.5
    dm = DistanceMap.from_points(cloud, voxel_mm=voxel, margin_mm=15.0)
    Q = rng.uniform(-50, 50, (2000, 3)) + [0, 0, 400]
    d, _ = dm(Q)
    exact, _ = cKDTree(cloud).query(Q)
    err = d - exact
    assert np.max(np.abs(err)) < 1.8 * voxel
    assert np.mean(np.abs(err)) < 0.6 * voxel
    # and the nearest-point field is exact
    dk, gk = NearestCloudPoint(cloud)(Q)
    np.testing.assert_allclose(dk, exact, atol=1e-9)
    # the distance-only paths give the same distances
    np.testing.assert_array_equal(NearestCloudPoint(cloud).distance(Q), dk)
    np.testing.assert_array_equal(dm.distance(Q), d)
    np.testing.assert_allclose(np.linalg.norm(gk, axis=1), 1.0, atol=1e-9)


def test_trilinear_map_exact_for_a_linear_field_and_grows_outside():
    n, h = (6, 7, 8), 2.0
    origin = np.array([10.0, -5.0, 300.0])
    g = np.array([0.3, -0.2, 0.5])
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1)
    dist = 7.0 + (idx * h) @ g
    dm = DistanceMap(dist, origin, h)
    rng = np.random.default_rng(4)
    Q = origin + rng.uniform(0, 1, (200, 3)) * (np.array(n) - 1) * h
    d, grad = dm(Q)
    np.testing.assert_allclose(d, 7.0 + (Q - origin) @ g, atol=1e-9)
    np.testing.assert_allclose(grad, np.broadcast_to(g, grad.shape), atol=1e-9)
    # 3 mm beyond the box along -x: the value at the face plus 3, gradient -x
    P = origin + np.array([-3.0, 4.0, 6.0])
    d2, g2 = dm(P[None])
    assert d2[0] == pytest.approx(7.0 + np.array([0.0, 4.0, 6.0]) @ g + 3.0)
    np.testing.assert_allclose(g2[0], [-1.0, g[1], g[2]], atol=1e-9)


def test_objective_energy_is_the_normalised_weighted_sum(model, samples):
    a = bent_pose(model)
    rng = np.random.default_rng(5)
    X = model.attached_points(samples.local, samples.bones, a)
    cloud = X[:300] + rng.normal(0, 1, (300, 3))
    b = a.copy()
    b[PARAM_INDEX["index_pip_flex"]] += 0.3
    e1 = CloudToModel(cloud)
    e2 = ModelToCloud(samples, NearestCloudPoint(cloud))
    K = 0.6
    obj = Objective([e1, e2], [K, 1 - K])
    r, J = obj.residuals(model, b)
    d1 = model.distance(cloud, b)
    X = model.attached_points(samples.local, samples.bones, b)
    d2, _ = cKDTree(cloud).query(X)
    F = K * np.mean(d1 ** 2) + (1 - K) * np.mean(d2 ** 2)
    assert float(r @ r) == pytest.approx(F, rel=1e-10)
    en = obj.energies(model, b)
    assert en["e1"] == pytest.approx(np.mean(d1 ** 2), rel=1e-10)
    assert en["e2"] == pytest.approx(np.mean(d2 ** 2), rel=1e-10)
    assert en["total"] == pytest.approx(F, rel=1e-10)
    en2 = obj.energies_from_residuals(r)
    for k in ("e1", "e2", "total"):
        assert en2[k] == pytest.approx(en[k], rel=1e-10)
    assert J.shape == (len(cloud) + len(samples.local), model.n_params)
    with pytest.raises(ValueError):
        Objective([e1, e2], [1.0])


@pytest.mark.parametrize("robust,field", [(None, "nearest"), (3.0, "nearest"), (3.0, "edt")])
def test_objective_normal_equations_equal_the_stacked_jacobian(model, samples, robust, field):
    """Term by term (E1's and E2's compiled sums, a prior's from its J) = J^T J, J^T r."""
    from handtrack.fit.prior import TemporalPrior

    a = bent_pose(model)
    rng = np.random.default_rng(6)
    X = model.attached_points(samples.local, samples.bones, a)
    cloud = np.r_[X[:300] + rng.normal(0, 1, (300, 3)), rng.uniform(-60, 60, (30, 3)) + X[0]]
    b = a.copy()
    b[PARAM_INDEX["index_pip_flex"]] += 0.3
    b[:3] += 4.0
    obj = Objective([CloudToModel(cloud, robust_mm=robust),
                     ModelToCloud(samples, make_field(cloud, field, voxel_mm=2.0),
                                  robust_mm=robust),
                     TemporalPrior(a)], [0.7, 0.3, 0.5])
    r, J = obj.residuals(model, b)
    r2, H, g = obj.normal_equations(model, b)
    np.testing.assert_allclose(r2, r, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(H, J.T @ J, rtol=1e-9, atol=1e-9 * np.abs(H).max())
    np.testing.assert_allclose(g, J.T @ r, rtol=1e-9, atol=1e-9 * np.abs(g).max())


@pytest.fixture(scope="module")
def fist_cloud(model):
    return sample_visible_cloud(model, fist_pose(model), n=4000, noise_mm=0.0, seed=6)


def test_visibility_keeps_the_samples_the_camera_sees(model, fist_cloud):
    """Visible samples lie on the cloud (seen by a z-buffer camera), hidden ones off it."""
    a = fist_pose(model)
    smp = model_surface_samples(model, a, spacing_mm=3.5, n_max=800)
    X = model.attached_points(smp.local, smp.bones, a)
    near = cKDTree(fist_cloud).query(X)[0] < 2.5
    masks = {m: visible_samples(model, a, smp, (0, 0, 0), m) for m in ("none", "normal",
                                                                      "occlusion")}
    assert masks["none"].all()
    assert np.all(masks["occlusion"] <= masks["normal"])
    prec = {m: near[k].mean() for m, k in masks.items()}
    # a fist hides much of what faces the camera: occlusion matters
    assert prec["none"] < 0.6 < prec["normal"] < prec["occlusion"]
    assert prec["occlusion"] > 0.9
    # recall: the occlusion test does not throw away what the camera sees
    assert masks["occlusion"][near].mean() > 0.85
    with pytest.raises(ValueError):
        visible_samples(model, a, smp, (0, 0, 0), "sideways")


def test_visibility_from_a_rig_counts_what_two_cameras_see(model):
    """With a rig's cameras a sample counts when enough of them see it.

    The cloud is what a stereo pair triangulates: the surface both cameras see
    (each camera's own depth buffer; the second camera 160 mm to the right).
    Judged from the first camera alone, a fist's samples seen only by it count
    too and a quarter of them lie off that cloud; judged from both, they do not.
    """
    a = fist_pose(model)
    smp = model_surface_samples(model, a, spacing_mm=3.5, n_max=800)
    c1 = np.array([160.0, 0.0, 0.0])
    views = np.array([[0.0, 0.0, 0.0], c1])
    # the faces each camera sees: the second one is the first looking at the hand moved by -c1
    verts, faces = model_mesh(model, a)
    both = visible_faces(verts, faces) & visible_faces(verts - c1, faces)
    cloud = verts[np.unique(faces[both])]
    X = model.attached_points(smp.local, smp.bones, a)
    near = cKDTree(cloud).query(X)[0] < 2.5
    one = [visible_samples(model, a, smp, v, "occlusion") for v in views]
    two = visible_samples(model, a, smp, views, "occlusion")
    anyv = visible_samples(model, a, smp, views, "occlusion", min_views=1)
    np.testing.assert_array_equal(two, one[0] & one[1])   # the default: two of two
    np.testing.assert_array_equal(anyv, one[0] | one[1])
    # measured: 1.00 of the samples both see lie on the cloud, 0.74 of those the first sees;
    # recall 0.77 (the first camera alone: 0.89)
    assert near[two].mean() > 0.95
    assert near[one[0]].mean() < 0.85
    assert two[near].mean() > 0.7                         # what both see is still counted
    # three cameras: a sample counts when two of them see it
    views3 = np.vstack([views, [[0.0, -120.0, 10.0]]])
    n_seen = sum(visible_samples(model, a, smp, v, "occlusion").astype(int) for v in views3)
    np.testing.assert_array_equal(visible_samples(model, a, smp, views3, "occlusion"),
                                  n_seen >= 2)
    # stereo pairs (cam0, cam1) and (cam1, cam2): what both cameras of some pair see
    pairs = np.stack([views3[[0, 1]], views3[[1, 2]]])
    seen = [visible_samples(model, a, smp, v, "occlusion") for v in views3]
    np.testing.assert_array_equal(visible_samples(model, a, smp, pairs, "occlusion"),
                                  (seen[0] & seen[1]) | (seen[1] & seen[2]))
    with pytest.raises(ValueError, match="min_views"):
        visible_samples(model, a, smp, views, "occlusion", min_views=3)


def test_fig17_e2_catches_a_finger_in_empty_space(model):
    """Report Fig. 17: a model finger where the cloud has none: E1 stays low, E2 does not.

    The back of the hand faces the camera and the little finger is curled behind the
    palm, so the cloud shows the palm and four fingers (and a sliver of the little
    finger's knuckle). A model with the little finger straight sticks it into empty
    space: the cloud points are still on the model (E1 barely above its value at the
    true pose) but E2 is an order of magnitude higher.
    """
    truth = model.zero_pose(translation=(90.0, -10.0, 400.0), rotvec=(0.0, 0.97 * np.pi, 0.0))
    bent = dict(little_mcp_flex=90, little_pip_flex=120, little_dip_flex=90)
    for k, v in bent.items():
        truth[PARAM_INDEX[k]] = np.radians(v)
    cloud = sample_visible_cloud(model, truth, n=5000, noise_mm=1.0, seed=2)
    wrong = truth.copy()
    for k in bent:
        wrong[PARAM_INDEX[k]] = 0.0
    smp = model_surface_samples(model, truth)
    s = FitSettings(K=0.8, visibility="occlusion", e1_points=None)
    en = {}
    for name, a in (("truth", truth), ("wrong", wrong)):
        en[name] = build_objective(model, cloud, a, s, smp, (0, 0, 0)).energies(model, a)
    assert en["truth"]["e1"] < 1.3  # ~ the 1 mm noise
    assert en["wrong"]["e1"] < 1.3 * en["truth"]["e1"]    # E1: LOW and LOW
    assert en["wrong"]["e2"] > 5.0 * en["truth"]["e2"]    # E2: HIGH against LOW
    assert en["wrong"]["total"] > 3.0 * en["truth"]["total"]
