"""Hand-size calibration: the scalings' geometry and the estimate against a known hand.

The clouds are sampled here, independently of the fitting code: marching
cubes of the TRUE model's distance on a 2 mm grid, the triangles a camera at
the origin (looking along +z, hand about 400 mm away) sees, area-sampled, with
1 mm Gaussian noise.
"""

from __future__ import annotations

import numpy as np
import pytest
from skimage.measure import marching_cubes

from handtrack.fit.size import (
    DIGITS,
    estimate_hand_size,
    proportioned_hand,
    scale_fingers,
    scale_hand,
    sized_hand,
)
from handtrack.io.hand_file import default_hand
from handtrack.model.hand import JOINT_INDEX, SEGMENT_CHILD
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX

# -- a cloud a camera at the origin sees -------------------------------------------


def visible_cloud(model, a, n=3000, noise_mm=1.0, spacing_mm=2.0, seed=0):
    """``n`` noisy points of the model's surface seen from the origin, shape (n, 3)."""
    rng = np.random.default_rng(seed)
    st = model.pose(a)
    C, _, half = model.ellipsoids(st)
    lo = (C - half.max(axis=1)[:, None]).min(axis=0) - 3 * spacing_mm
    hi = (C + half.max(axis=1)[:, None]).max(axis=0) + 3 * spacing_mm
    shape = np.ceil((hi - lo) / spacing_mm).astype(int) + 1
    axes = [lo[k] + spacing_mm * np.arange(shape[k]) for k in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    vol = model.distance(G, st).reshape(tuple(shape))
    V, F, _, _ = marching_cubes(vol, level=0.0, spacing=(spacing_mm,) * 3)
    V = V + lo
    v0, v1, v2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    c = (v0 + v1 + v2) / 3.0
    # outward normal from the distance's gradient (independent of face winding)
    eps = 0.5
    grad = np.stack([model.distance(c + eps * e, st) - model.distance(c - eps * e, st)
                     for e in np.eye(3)], axis=1)
    facing = np.einsum("ij,ij->i", grad, c) < 0.0  # the normal points back at the camera
    # depth buffer of angular pixels of 1/250 rad, the nearest surface wins
    pix = 1.0 / 250.0
    ux = np.floor(c[:, 0] / c[:, 2] / pix).astype(np.int64)
    uy = np.floor(c[:, 1] / c[:, 2] / pix).astype(np.int64)
    ux -= ux.min()
    uy -= uy.min()
    key = uy * (ux.max() + 1) + ux
    depth = np.linalg.norm(c, axis=1)
    zbuf = np.full(key.max() + 1, np.inf)
    np.minimum.at(zbuf, key[facing], depth[facing])
    seen = facing & (depth <= zbuf[key] + 3.0)
    area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1) * seen
    tri = rng.choice(len(F), size=n, p=area / area.sum())
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1.0
    u[flip], w[flip] = 1.0 - u[flip], 1.0 - w[flip]
    X = v0[tri] + u[:, None] * (v1[tri] - v0[tri]) + w[:, None] * (v2[tri] - v0[tri])
    return X + rng.normal(0.0, noise_mm, X.shape)


def known_poses(model):
    """Three poses of the hand about 400 mm in front of the camera, palm toward it."""
    out = []
    specs = [
        ((0, 0, 400), (0.1, -0.2, 0.3), {"index_mcp_flex": 0.2, "middle_pip_flex": 0.3,
                                         "little_mcp_abd": -0.2, "thumb_cmc_abd": 0.3}),
        ((20, -10, 420), (-0.3, 0.2, -0.4), {f"{f}_{j}_flex": v for f in
                                             ("index", "middle", "ring", "little")
                                             for j, v in (("mcp", 0.5), ("pip", 0.6),
                                                          ("dip", 0.3))}),
        ((-15, 10, 390), (0.2, 0.3, 1.2), {"thumb_cmc_flex": 0.5, "thumb_mcp_flex": 0.4,
                                           "index_pip_flex": 0.9, "ring_mcp_flex": 0.4,
                                           "ring_pip_flex": 0.5, "middle_mcp_abd": 0.1,
                                           "index_mcp_abd": 0.2}),
    ]
    for t, r, angles in specs:
        a = model.zero_pose(translation=t, rotvec=r)
        for n, v in angles.items():
            a[PARAM_INDEX[n]] = v
        out.append(a)
    return out


def perturbed(poses, seed=1):
    """The poses a little off: 5 mm, ~3 degrees globally, ~3 degrees per joint."""
    rng = np.random.default_rng(seed)
    return [a + np.r_[rng.normal(0, 5.0, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 20)]
            for a in poses]


def joint_error(hand, poses, true_model, true_poses):
    """Mean joint distance (mm) over the frames' 21 joints."""
    m = HandModel.full(hand)
    return float(np.mean([np.linalg.norm(m.joints(a) - true_model.joints(b), axis=1).mean()
                          for a, b in zip(poses, true_poses, strict=True)]))


def make_frames(true_hand):
    tm = HandModel.full(true_hand)
    poses = known_poses(tm)
    clouds = [visible_cloud(tm, a, seed=i) for i, a in enumerate(poses)]
    return tm, poses, clouds


# -- the scalings -------------------------------------------------------------------


def test_scale_hand_scales_every_length_about_the_wrist():
    h = default_hand()
    h.rest_joints = h.rest_joints + np.array([3.0, -2.0, 1.0])  # a wrist off the origin
    s = scale_hand(h, 1.15)
    w = h.joint("wrist")
    np.testing.assert_allclose(s.joint("wrist"), w)
    np.testing.assert_allclose(s.rest_joints - w, 1.15 * (h.rest_joints - w))
    for k, v in h.segment_radius.items():
        assert s.segment_radius[k] == pytest.approx(1.15 * v)
    assert s.palm_thickness == pytest.approx(1.15 * h.palm_thickness)
    # the model built on it is the scaled model: its rest ellipsoids are 1.15x
    C0, _, H0 = HandModel.full(h).ellipsoids(HandModel.full(h).zero_pose())
    C1, _, H1 = HandModel.full(s).ellipsoids(HandModel.full(s).zero_pose())
    np.testing.assert_allclose(C1 - w, 1.15 * (C0 - w), atol=1e-9)
    np.testing.assert_allclose(H1, 1.15 * H0, atol=1e-9)
    with pytest.raises(ValueError, match="scale"):
        scale_hand(h, 0.0)


def test_scale_fingers_lengthens_each_digit_along_itself_only():
    h = default_hand()
    k = {"thumb": 0.9, "index": 1.1, "little": 0.85}
    s = scale_fingers(h, k)
    roots = {"thumb": "cmc", "index": "mcp", "middle": "mcp", "ring": "mcp", "little": "mcp"}
    for d in DIGITS:
        kd = k.get(d, 1.0)
        seg = f"{d}_{roots[d]}"
        np.testing.assert_allclose(s.joint(seg), h.joint(seg))  # the root stays
        for _ in range(3):
            child = SEGMENT_CHILD[seg]
            v0 = h.joint(child) - h.joint(seg)
            v1 = s.joint(child) - s.joint(seg)
            np.testing.assert_allclose(v1, kd * v0, atol=1e-9)  # same direction, k x length
            seg = child if child in SEGMENT_CHILD else seg
    np.testing.assert_allclose(s.joint("wrist"), h.joint("wrist"))
    assert s.segment_radius == h.segment_radius
    assert s.palm_thickness == h.palm_thickness
    # the two scalings commute, and sized_hand is both
    a = scale_hand(scale_fingers(h, k), 1.2).rest_joints
    b = scale_fingers(scale_hand(h, 1.2), k).rest_joints
    np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_allclose(sized_hand(h, 1.2, k).rest_joints, a, atol=1e-9)
    # thumb tip distance from its CMC scales by 0.9
    i, j = JOINT_INDEX["thumb_cmc"], JOINT_INDEX["thumb_tip"]
    assert np.linalg.norm(s.rest_joints[j] - s.rest_joints[i]) == pytest.approx(
        0.9 * np.linalg.norm(h.rest_joints[j] - h.rest_joints[i]))
    with pytest.raises(ValueError, match="unknown digit"):
        scale_fingers(h, {"pinky": 1.1})


def test_carried_model_points_lie_on_the_resized_model():
    from handtrack.fit.frame import model_surface_samples
    from handtrack.fit.size import _carry_samples, _sampling_pose

    h = default_hand()
    m0 = HandModel.full(h)
    smp = model_surface_samples(m0, _sampling_pose(m0), 3.5, 600)
    scale, k = 0.88, np.array([1.1, 0.9, 1.1, 0.9, 1.12])
    m = HandModel.full(sized_hand(h, scale, k))
    a = _sampling_pose(m)
    base = np.abs(m0.distance(m0.attached_points(smp.local, smp.bones, a), a)).mean()
    c = _carry_samples(smp, h, scale, k, True)
    d_carried = np.abs(m.distance(m.attached_points(c.local, c.bones, a), a))
    d_kept = np.abs(m.distance(m.attached_points(smp.local, smp.bones, a), a))
    # carried points are as close to the new surface as the originals were to theirs
    assert d_carried.mean() < base + 0.1
    assert d_carried.max() < 1.0
    assert d_kept.mean() > 5 * d_carried.mean()


def test_a_digit_scaled_whole_keeps_its_shape_and_its_points_stay_on_it():
    from handtrack.fit.frame import model_surface_samples
    from handtrack.fit.size import _carry_samples, _sampling_pose

    h = default_hand()
    k = np.array([0.9, 1.1, 1.0, 0.95, 1.12])
    s = scale_fingers(h, k, radii=True)
    np.testing.assert_allclose(s.rest_joints, scale_fingers(h, k).rest_joints)
    for key, r in h.segment_radius.items():
        assert s.segment_radius[key] == pytest.approx(r * k[DIGITS.index(key.split("_")[0])])
    assert s.palm_thickness == h.palm_thickness
    # the E2 model points carried to the resized model lie on its surface
    m0 = HandModel.full(h)
    smp = model_surface_samples(m0, _sampling_pose(m0), 3.5, 600)
    m = HandModel.full(proportioned_hand(h, 0.92, k, 1.1, 1.0, digit_radii=True))
    a = _sampling_pose(m)
    base = np.abs(m0.distance(m0.attached_points(smp.local, smp.bones, a), a)).mean()
    c = _carry_samples(smp, h, 0.92, k, True, (1.1, 1.0), digit_radii=True)
    d_carried = np.abs(m.distance(m.attached_points(c.local, c.bones, a), a))
    # carried only in length (the radii left): off the thicker and thinner digits
    c_len = _carry_samples(smp, h, 0.92, k, True, (1.1, 1.0))
    d_len = np.abs(m.distance(m.attached_points(c_len.local, c_len.bones, a), a))
    assert d_carried.mean() < base + 0.1
    # measured max 1.2 mm: the palm's sides, whose width follows the MCPs' radii
    assert np.percentile(d_carried, 95) < 0.5 and d_carried.max() < 1.5
    assert d_len.mean() > 1.5 * d_carried.mean()


# -- the estimate ----------------------------------------------------------------------


def test_global_scale_of_a_larger_hand():
    true_hand = scale_hand(default_hand(), 1.1)
    tm, poses, clouds = make_frames(true_hand)
    start = perturbed(poses)
    est = estimate_hand_size(clouds, default_hand(), start)
    assert est.scale == pytest.approx(1.1, rel=0.02)
    assert est.finger_scales == {d: 1.0 for d in DIGITS}
    np.testing.assert_allclose(est.hand.rest_joints, 1.1 * default_hand().rest_joints,
                               rtol=0.02, atol=0.5)
    assert est.energy_after < 0.6 * est.energy_before
    e_default = joint_error(default_hand(), est.poses_before, tm, poses)
    e_sized = joint_error(est.hand, est.poses, tm, poses)
    # ~7 mm with the default hand, ~1 mm with the estimated one
    assert e_sized < 2.0
    assert e_sized < 0.35 * e_default


def test_scale_and_finger_lengths_of_a_smaller_hand():
    truth_k = {"thumb": 1.0, "index": 1.08, "middle": 0.95, "ring": 1.0, "little": 0.92}
    true_hand = sized_hand(default_hand(), 0.9, truth_k)
    tm, poses, clouds = make_frames(true_hand)
    start = perturbed(poses, seed=2)
    est = estimate_hand_size(clouds, default_hand(), start, fingers=True)
    assert est.scale == pytest.approx(0.9, rel=0.02)
    for d in DIGITS:
        # each digit's total length (global x digit scale) within 3%
        assert est.scale * est.finger_scales[d] == pytest.approx(0.9 * truth_k[d], rel=0.03), d
    e_default = joint_error(default_hand(), est.poses_before, tm, poses)
    e_sized = joint_error(est.hand, est.poses, tm, poses)
    assert e_sized < 1.5
    assert e_sized < 0.25 * e_default
    assert est.energy_after < 0.6 * est.energy_before


def test_proportions_of_a_hand_with_a_wider_palm():
    # 1.05x the default hand with a palm 1.15x as wide: the global scale alone takes a
    # larger hand, the joint search of scale and palm width finds both
    true_hand = proportioned_hand(default_hand(), 1.05, palm_width=1.15)
    tm, poses, clouds = make_frames(true_hand)
    start = perturbed(poses, seed=3)
    est = estimate_hand_size(clouds, default_hand(), start, proportions=True,
                             scale_bounds=(0.85, 1.25), palm_bounds=(0.85, 1.3))
    glob = estimate_hand_size(clouds, default_hand(), start, scale_bounds=(0.85, 1.25))
    k = est.finger_scales["index"]
    assert all(v == 1.0 for v in est.finger_scales.values())  # the digits follow the scale
    assert est.palm_length == 1.0
    # measured: scale 1.050, palm width 1.152 (truth 1.05, 1.15)
    assert est.scale * k == pytest.approx(1.05, rel=0.02)
    assert est.scale * est.palm_width == pytest.approx(1.05 * 1.15, rel=0.02)
    assert est.scale == pytest.approx(1.05, rel=0.02)
    bones = [("index_mcp", "index_tip"), ("middle_mcp", "middle_tip"), ("thumb_cmc", "thumb_tip")]

    def length(h, a, b):
        return float(np.linalg.norm(h.joint(b) - h.joint(a)))

    for a, b in bones:
        assert length(est.hand, a, b) == pytest.approx(length(true_hand, a, b), rel=0.02)
    # the global scale alone takes a larger hand (1.089): digits too long; joint errors
    # measured 0.54 mm (joint search) and 2.23 mm (scale alone)
    assert glob.scale > 1.07
    assert (joint_error(est.hand, est.poses, tm, poses)
            < 0.4 * joint_error(glob.hand, glob.poses, tm, poses))


def test_bad_inputs_raise_clear_errors():
    h = default_hand()
    a = HandModel.full(h).zero_pose(translation=(0, 0, 400))
    cloud = np.random.default_rng(0).normal(0, 30, (100, 3)) + [100, 0, 400]
    with pytest.raises(ValueError, match="one pose per cloud"):
        estimate_hand_size([cloud, cloud], h, [a])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        estimate_hand_size([cloud[:, :2]], h, [a])
    with pytest.raises(ValueError, match="at least one cloud"):
        estimate_hand_size([], h, [])
    with pytest.raises(ValueError, match="has 20 parameters, the model has 26"):
        estimate_hand_size([cloud], h, [a[:20]])
    with pytest.raises(ValueError, match="full-hand variant"):
        estimate_hand_size([cloud], h, [a[:9]], variant="9", fingers=True)
    with pytest.raises(ValueError, match="proportions replaces"):
        estimate_hand_size([cloud], h, [a], proportions=True, fingers=True)
