"""One-frame fit: accuracy against ground truth from far starts, variants, settings."""

import numpy as np
import pytest
from fit_cloud_sampler import FIT_POSES, far_start, sample_visible_cloud, valid_pose
from scipy.spatial.transform import Rotation

from handtrack.fit.frame import (
    FitSettings,
    FrameResult,
    fit_frame,
    model_surface_samples,
    wrap_rotvec,
)
from handtrack.fit.lm import STATUS_MESSAGES
from handtrack.io.hand_file import default_hand
from handtrack.model.variants import make_variant


@pytest.fixture(scope="module")
def variant():
    return make_variant("26", default_hand())


@pytest.fixture(scope="module")
def scenes(variant):
    m = variant.model
    out = {}
    for i, (name, (t, rv, flex)) in enumerate(FIT_POSES.items()):
        a = valid_pose(variant, t, rv, flex)
        cloud = sample_visible_cloud(m, a, n=10000, noise_mm=1.0, seed=10 + i)
        out[name] = (a, cloud, model_surface_samples(m, a))
    return out


def joint_error(variant, a, b):
    return np.linalg.norm(variant.model.joints(a) - variant.model.joints(b), axis=1)


@pytest.mark.parametrize("name", list(FIT_POSES))
def test_recovers_the_joints_from_a_far_start(variant, scenes, name):
    a, cloud, samples = scenes[name]
    rng = np.random.default_rng(100 + list(FIT_POSES).index(name))
    start = far_start(variant.model, a, rng)
    assert joint_error(variant, start, a).mean() > 15.0  # really far
    res = fit_frame(variant, cloud, start, FitSettings(max_iter=60, ftol=1e-5, rigid_iter=5),
                    model_samples=samples, viewpoint=(0, 0, 0))
    err = joint_error(variant, res.params_full, a)
    assert err.mean() < 2.0, (name, err.mean(), err.max())
    assert isinstance(res, FrameResult) and res.status in STATUS_MESSAGES
    assert res.iterations > 0 and res.n_eval > res.iterations // 2 and res.time_ms > 0
    # the energy is the noise's: e1 ~ 1 mm^2
    assert 0.7 < res.e1 < 1.6 and res.e2 < 3.0
    assert res.energy == pytest.approx(0.8 * res.e1 + 0.2 * res.e2, rel=1e-9)
    np.testing.assert_allclose(res.params_full, variant.to_full(res.params_free), atol=1e-12)
    assert variant.satisfied(res.params_free, tol=1e-9)


def test_edt_distance_map_also_recovers(variant, scenes):
    a, cloud, samples = scenes["open"]
    start = far_start(variant.model, a, np.random.default_rng(7))
    res = fit_frame(variant, cloud, start, FitSettings(max_iter=60, ftol=1e-5, rigid_iter=5,
                                                          e2_mode="edt"),
                    model_samples=samples)
    assert joint_error(variant, res.params_full, a).mean() < 2.0


def test_reduced_variant_fits_in_its_own_parameters(scenes):
    v = make_variant("18", default_hand())
    a_full, cloud, samples = scenes["open"]
    a = v.to_full(v.project(v.from_full(a_full)))  # the nearest 18-DOF pose
    start = a.copy()
    start[:3] += [6.0, -4.0, 5.0]
    start[6:] = v.to_full(v.project(v.from_full(start)))[6:] * 0.6
    start = v.to_full(v.project(v.from_full(start)))
    res = fit_frame(v, cloud, start, FitSettings(max_iter=40), model_samples=samples)
    assert res.params_free.shape == (18,)
    np.testing.assert_allclose(res.params_full, v.to_full(res.params_free), atol=1e-12)
    # the 18-DOF pose closest to the truth is found (up to what the coupling cannot express)
    assert joint_error(v, res.params_full, a_full).mean() < 4.0
    assert joint_error(v, res.params_full, a_full).mean() < 0.5 * joint_error(
        v, start, a_full).mean()


def test_zero_iterations_returns_the_projected_start(variant, scenes):
    a, cloud, samples = scenes["open"]
    start = a.copy()
    start[10] = 5.0  # far past index_mcp_flex's upper limit
    res = fit_frame(variant, cloud, start, FitSettings(max_iter=0, rigid_iter=0),
                    model_samples=samples)
    assert res.iterations == 0
    assert res.params_full[10] == pytest.approx(variant.model.upper[10])


def test_rotation_vector_is_rewrapped():
    rng = np.random.default_rng(3)
    for _ in range(20):
        r = rng.normal(size=3)
        r *= rng.uniform(np.pi, 3 * np.pi) / np.linalg.norm(r)
        w = wrap_rotvec(r)
        assert np.linalg.norm(w) <= np.pi + 1e-12
        np.testing.assert_allclose(Rotation.from_rotvec(w).as_matrix(),
                                   Rotation.from_rotvec(r).as_matrix(), atol=1e-12)
    small = np.array([0.1, -0.2, 0.3])
    np.testing.assert_array_equal(wrap_rotvec(small), small)


def test_fit_near_the_half_turn_keeps_the_rotation_vector_short(variant):
    m = variant.model
    a = valid_pose(variant, (0, 0, 400), (0.0, 0.0, np.pi - 0.02), [10] * 20)
    cloud = sample_visible_cloud(m, a, n=3000, noise_mm=0.5, seed=4)
    start = a.copy()
    start[3:6] = wrap_rotvec(np.array([0.0, 0.0, np.pi - 0.15]))
    res = fit_frame(variant, cloud, start, FitSettings(max_iter=30))
    assert np.linalg.norm(res.params_full[3:6]) <= np.pi + 1e-9
    assert joint_error(variant, res.params_full, a).mean() < 2.0


@pytest.mark.parametrize("bad", [dict(K=1.5), dict(e2_mode="octree"), dict(visibility="x"),
                                 dict(max_iter=-1), dict(e1_points=0),
                                 dict(visibility_passes=0)])
def test_bad_settings_are_refused(bad):
    with pytest.raises(ValueError):
        FitSettings(**bad)


def test_empty_cloud_is_refused(variant):
    with pytest.raises(ValueError, match="empty"):
        fit_frame(variant, np.zeros((0, 3)), variant.model.zero_pose((0, 0, 400)))


def test_e1_alone_reports_no_e2(variant, scenes):
    a, cloud, _ = scenes["open"]
    start = a.copy()
    start[:3] += [3.0, -2.0, 4.0]
    res = fit_frame(variant, cloud, start, FitSettings(K=1.0))
    assert np.isnan(res.e2) and res.n_model_points == 0
    assert res.energy == pytest.approx(res.e1)
    assert joint_error(variant, res.params_full, a).mean() < 1.5


def test_strided_subset_is_spread_evenly_and_seeded():
    from handtrack.fit.frame import strided_subset

    idx = strided_subset(10000, 3000, seed=1)
    assert idx.size == 3000 and np.all(np.diff(idx) > 0) and 0 <= idx[0] and idx[-1] < 10000
    gaps = np.diff(idx)
    assert set(np.unique(gaps)) <= {3, 4}  # every 10000/3000-th point
    np.testing.assert_array_equal(strided_subset(10000, 3000, seed=1), idx)
    assert not np.array_equal(strided_subset(10000, 3000, seed=2), idx)
    np.testing.assert_array_equal(strided_subset(50, 80), np.arange(50))


def test_surface_samples_spread_evenly_and_do_not_depend_on_the_global_pose():
    from scipy.spatial import cKDTree

    from handtrack.fit.frame import _even_subset
    from handtrack.model.hand_model import HandModel
    from handtrack.model.skeleton import PARAM_INDEX

    model = HandModel.full(default_hand())
    a = np.zeros(26)
    a[PARAM_INDEX["index_pip_flex"]] = 0.6
    b = a.copy()
    b[:6] = [40.0, -30.0, 500.0, 0.4, -1.1, 0.7]       # moved and turned: the same points
    s_a, s_b = model_surface_samples(model, a), model_surface_samples(model, b)
    np.testing.assert_array_equal(s_a.local, s_b.local)
    np.testing.assert_array_equal(s_a.bones, s_b.bones)
    assert len(s_a.local) == 600
    # a flat 30 x 30 mm patch of vertices 1 mm apart: 100 of them spread evenly keep
    # their neighbours 2-3 mm away; 100 drawn at random clump (some 1 mm apart)
    g = np.arange(30.0)
    flat = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    flat = np.c_[flat, np.zeros(len(flat))]
    tri = np.array([[i, i + 1, i + 30] for i in range(len(flat) - 30) if (i + 1) % 30])
    idx = _even_subset(flat, tri, 100)
    assert len(idx) == 100 and len(np.unique(idx)) == 100
    rnd = np.random.default_rng(0).choice(len(flat), 100, replace=False)
    nn = {k: cKDTree(flat[i]).query(flat[i], k=2)[0][:, 1] for k, i in
          (("even", idx), ("random", rnd))}
    assert nn["even"].min() >= 2.0 and nn["random"].min() <= 1.0
    assert nn["even"].std() < 0.7 * nn["random"].std()   # measured 0.53 against 0.84


def test_support_is_the_data_terms_diagonal_and_drops_for_a_segment_no_point_reaches(
        variant, scenes):
    from handtrack.fit.frame import build_objective
    from handtrack.model.hand import JOINT_INDEX
    from handtrack.model.names import PARAM_INDEX

    m = variant.model
    a, cloud, samples = scenes["open"]
    fs = FitSettings(max_iter=15, visibility_passes=1)
    res = fit_frame(variant, cloud, a, fs, model_samples=samples, viewpoint=(0, 0, 0))
    # the same numbers from the terms' own Jacobians at the result, E2 counted as at the start
    obj = build_objective(m, cloud, a, fs, samples, (0, 0, 0))
    st = m.pose(res.params_full)
    want = np.zeros(m.n_params)
    for term, w in zip(obj.terms, obj.weights, strict=True):
        r, J = term.residuals(m, st, jacobian=True)
        want += (w / len(term)) * np.sum(J ** 2, axis=0)
    np.testing.assert_allclose(res.support, want, rtol=1e-6, atol=1e-12)
    # the thumb's last phalanx out of the cloud (every point within 12 mm of the segment
    # from its IP to its tip gone), at the true pose: E1's support of the IP goes (E2's
    # would stay: the model's phalanx is in view, as a hidden one is not)
    j = m.joints(a)
    ip_joint, tip = j[JOINT_INDEX["thumb_ip"]], j[JOINT_INDEX["thumb_tip"]]
    u = np.clip((cloud - ip_joint) @ (tip - ip_joint) / np.sum((tip - ip_joint) ** 2), 0, 1)
    near = np.linalg.norm(cloud - (ip_joint + u[:, None] * (tip - ip_joint)), axis=1) < 12.0
    e1 = FitSettings(max_iter=0, K=1.0)
    whole, hidden = (fit_frame(variant, c, a, e1, viewpoint=(0, 0, 0))
                     for c in (cloud, cloud[~near]))
    ratio = hidden.support / whole.support
    ip, pip = PARAM_INDEX["thumb_ip_flex"], PARAM_INDEX["index_pip_flex"]
    # measured 1e-4 (what is left: robust tails of points 12 mm off) and 0.91
    assert ratio[ip] < 2e-4 and ratio[pip] > 0.85, (ratio[ip], ratio[pip])
