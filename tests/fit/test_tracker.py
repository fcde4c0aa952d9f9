"""The frame-to-frame tracker: accuracy on sequences with ground truth, initialisation in
clutter, escape from the shifted-finger local minimum, confidence."""

from __future__ import annotations

import numpy as np
import pytest
from tracking_clouds import SkinnedSurface, facing_pose, smooth_motion

from handtrack.fit.forearm_cut import behind_wrist
from handtrack.fit.init import segment_hand, shifted_fingers
from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX


@pytest.fixture(scope="module")
def hand():
    return default_hand()


@pytest.fixture(scope="module")
def model(hand):
    """The tracker's own model: clouds "sampled from the model itself"."""
    return HandModel.full(hand, palm_ellipsoids=TrackerSettings().palm_ellipsoids)


@pytest.fixture(scope="module")
def surface(model):
    return SkinnedSurface(model)


def joint_error(model, out, truth):
    return float(np.linalg.norm(out.joints - model.joints(truth), axis=1).mean())


def test_tracks_100_frames_of_smooth_motion_within_3mm(hand, model, surface):
    poses = smooth_motion(model, 100, seed=3)
    tracker = Tracker(hand, TrackerSettings())
    errors = []
    for f, a in enumerate(poses):
        out = tracker.step(surface.cloud(a, n=10000, noise_mm=1.0, seed=f))
        assert out.fitted
        errors.append(joint_error(model, out, a))
    assert np.mean(errors) <= 3.0, f"mean joint error {np.mean(errors):.2f} mm"
    assert np.max(errors) < 10.0


def _clutter(model, surface, a, rng):
    """A first cloud with more than the hand: a wall, a forearm, stray points."""
    hand_pts = surface.cloud(a, n=8000, seed=1)
    J = model.joints(a)
    ax = J[0] - J[9]
    ax /= np.linalg.norm(ax)
    u = np.cross(ax, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(ax, u)
    t = rng.uniform(5, 260, 4000)
    th = rng.uniform(0, 2 * np.pi, 4000)
    fore = J[0] + t[:, None] * ax + 30 * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * v)
    fore = fore[fore[:, 2] < J[0, 2]]  # the camera sees its front half
    wall = np.c_[rng.uniform(-400, 400, 20000), rng.uniform(-300, 300, 20000),
                 rng.normal(800.0, 2.0, 20000)]
    stray = rng.uniform([-300, -300, 200], [300, 300, 800], (300, 3))
    return hand_pts, fore, np.vstack([hand_pts, fore, wall, stray])


def test_initialisation_finds_the_hand_in_clutter_and_cuts_the_forearm(hand, model, surface):
    rng = np.random.default_rng(0)
    a = facing_pose(model)
    a[PARAM_INDEX["index_mcp_flex"]] = 0.3
    a[PARAM_INDEX["index_pip_flex"]] = 0.4
    hand_pts, fore, cloud = _clutter(model, surface, a, rng)
    seg = segment_hand(cloud, None, (0, 0, 0), hand_length=192.0)
    n_h, n_f = len(hand_pts), len(fore)
    assert seg.mask[:n_h].mean() > 0.97  # the hand is kept
    assert seg.mask[n_h + n_f:].mean() < 0.01  # wall and strays are not
    assert seg.forearm_cut
    far_forearm = np.linalg.norm(fore - model.joints(a)[0], axis=1) > 40
    assert seg.mask[n_h:n_h + n_f][far_forearm].mean() < 0.05
    tracker = Tracker(hand, TrackerSettings())
    first = tracker.step(cloud)
    second = tracker.step(cloud)
    assert first.status == "init"
    assert joint_error(model, first, a) < 3.0
    assert joint_error(model, second, a) < 3.0  # the forearm does not drag the next frames


def test_forearm_points_are_cut_at_the_wrist(model):
    a = facing_pose(model)
    J = model.joints(a)
    toward_fingers = (J[9] - J[0]) / np.linalg.norm(J[9] - J[0])
    pts = J[0] + np.outer([-50.0, -6.0, 4.0, 12.0, 60.0], toward_fingers)
    np.testing.assert_array_equal(behind_wrist(pts, a, 10.0), [True, True, True, False, False])
    np.testing.assert_array_equal(behind_wrist(pts, a, -5.0), [True, True, False, False, False])


def test_shifted_fingers_moves_every_finger_one_over(model):
    a = facing_pose(model)
    a[PARAM_INDEX["index_pip_flex"]] = 1.0
    a[PARAM_INDEX["ring_pip_flex"]] = 0.5
    b = shifted_fingers(a, -1)  # each finger takes the angles of its neighbour toward the index
    assert b[PARAM_INDEX["middle_pip_flex"]] == 1.0
    assert b[PARAM_INDEX["little_pip_flex"]] == 0.5
    c = shifted_fingers(a, +1)
    assert c[PARAM_INDEX["middle_pip_flex"]] == 0.5
    np.testing.assert_array_equal(c[:10], a[:10])  # global pose and thumb untouched


@pytest.mark.parametrize("hold", [0.0, 0.1])
def test_escape_from_a_finger_shifted_local_minimum(hand, model, surface, hold):
    """Report Fig. 18: the model's fingers sit in the wrong fingers of the cloud.

    The cloud: index, ring and little curled, middle straight. The model comes
    from the pose shifted one finger over (index, middle and little curled, the
    ring straight), a local minimum that LM alone does not leave. The hold
    (``--hold``) must not keep the model there: held, the escape failed on 3 of 12
    clouds of this kind instead of 1 (now a pose given to a fresh tracker is not
    held, and a held fit that comes out poor is redone without the hold).
    """
    truth = facing_pose(model)
    for finger, curled in (("index", 1), ("middle", 0), ("ring", 1), ("little", 1)):
        for k, v in (("mcp_flex", 1.4), ("pip_flex", 1.5), ("dip_flex", 1.0)):
            truth[PARAM_INDEX[f"{finger}_{k}"]] = v * curled
    wrong = shifted_fingers(truth, -1)
    assert np.allclose(shifted_fingers(wrong, +1), truth)
    cloud = surface.cloud(truth, n=10000, seed=5)
    result = {}
    for escape in (False, True):
        tracker = Tracker(hand, TrackerSettings(escape=escape, predict=False, hold=hold))
        tracker.start_from(wrong)  # the model sits in the wrong fingers
        out = tracker.step(cloud)
        result[escape] = (joint_error(model, out, truth), out.confidence, out.status)
    assert result[False][0] > 10.0, result  # stuck
    assert result[True][0] < 4.0, result  # escaped
    assert result[True][2] == "escaped"
    assert result[True][1] > result[False][1]


def test_confidence_is_low_when_the_model_is_elsewhere(hand, model, surface):
    a = facing_pose(model)
    cloud = surface.cloud(a, n=5000, seed=2)
    tracker = Tracker(hand, TrackerSettings())
    samples = tracker._surface(model, a)
    good = tracker.confidence(model, a, cloud, samples)

    def off(axis, mm):
        b = a.copy()
        b[axis] += mm
        return tracker.confidence(model, b, cloud, samples)

    assert good > 0.9
    # sideways a shifted hand still half overlaps its cloud; in depth it does not
    assert off(0, 40.0) < 0.4 and off(1, 40.0) < 0.4
    assert off(0, 60.0) < 0.2
    assert off(2, 40.0) < 0.05


def test_empty_cloud_gives_an_unfitted_frame(hand):
    out = Tracker(hand).step(np.zeros((0, 3)))
    assert not out.fitted
    assert np.isnan(out.joints).all()


def test_size_calibration_sizes_a_larger_hand_while_tracking():
    big = default_hand().scaled(1.1)
    truth_model = HandModel.full(big)
    surf = SkinnedSurface(truth_model, spacing_mm=2.0)
    poses = smooth_motion(truth_model, 10, seed=4)
    errors = {}
    for calibrate in (False, True):
        # these clouds are the d3 model's own surface: fitted with d3 (sampson's blended
        # surface differs a little near the joints: sized 1.08 and 1.8 mm here)
        tracker = Tracker(default_hand(), TrackerSettings(calibrate_size=calibrate,
                                                          distance="d3"))
        errs = []
        for f, a in enumerate(poses):
            out = tracker.step(surf.cloud(a, n=6000, seed=f))
            errs.append(np.linalg.norm(out.joints - truth_model.joints(a), axis=1).mean())
        errors[calibrate] = np.mean(errs[6:])
        if calibrate:
            assert tracker.size_estimate is not None
            assert abs(tracker.size_estimate.scale - 1.1) < 0.02
    assert errors[True] < 1.5 < errors[False], errors


@pytest.mark.parametrize("gap", [True, False])
def test_recovers_a_hand_that_left_the_view_or_jumped_beyond_d_max(hand, model, surface, gap):
    """Failure detection and recovery: after empty frames, or when the d_max filter suddenly
    keeps few points (the hand moved 150 mm in a frame), the hand is found afresh."""
    a = facing_pose(model)
    b = a.copy()
    b[0] += 150.0
    frames = [a, a, a] + ([None, None] if gap else []) + [b, b]
    tracker = Tracker(hand, TrackerSettings())
    out = None
    for f, p in enumerate(frames):
        out = tracker.step(np.zeros((0, 3)) if p is None else surface.cloud(p, seed=f))
        if p is None:
            assert not out.fitted
    assert joint_error(model, out, b) < 3.0


def test_confidence_of_a_fist_on_a_stereo_cloud_counts_what_the_pair_sees(hand, model):
    """A stereo pair's cloud of a fist holds what both cameras see; the confidence judged
    from the pair, counting only model points no other part hides, rates the true pose
    near 1 and a hand slid 15 mm along its axis lower. Counting every model point that
    faces the cameras, the folded fingers hidden behind others count as unsupported."""
    from fit_cloud_sampler import model_mesh, visible_faces
    from scipy.spatial.transform import Rotation

    a = model.zero_pose(translation=(-70.0, 10.0, 380.0), rotvec=(-0.3, 0.2, -0.4))
    a[6:] = np.radians([40, 20, 40, 40] + [70, 0, 80, 50] * 4)
    c1 = np.array([80.0, 0.0, 0.0])
    verts, faces = model_mesh(model, a)
    both = visible_faces(verts, faces) & visible_faces(verts - c1, faces)
    cloud = verts[np.unique(faces[both])]
    pair = np.array([[[0.0, 0.0, 0.0], c1]])
    stereo = Tracker(hand, TrackerSettings(), viewpoints=pair)
    facing = Tracker(hand, TrackerSettings(confidence_visibility="normal"), viewpoints=pair)
    samples = stereo._surface(model, a)
    slid = a.copy()
    slid[:3] -= 15.0 * Rotation.from_rotvec(a[3:6]).apply([1.0, 0.0, 0.0])
    true_conf = stereo.confidence(model, a, cloud, samples)
    # measured: 1.00 at the true pose, 0.53 slid; counting every facing point 0.83 and 0.45
    assert true_conf > 0.95
    assert stereo.confidence(model, slid, cloud, samples) < true_conf - 0.2
    assert facing.confidence(model, a, cloud, samples) < true_conf - 0.1


@pytest.mark.parametrize("recheck", [TrackerSettings().recheck_above, None])
def test_a_prediction_that_overshoots_is_checked_against_the_previous_pose(hand, model,
                                                                           surface, recheck):
    """A hand that moved fast and stopped: the constant-velocity prediction lands 40 mm
    off. Its fit ends far above the recent frames' energies, so the frame is fitted again
    from the previous pose, which is kept (lower energy). Measured: 0.3 mm with the
    re-check, 26 mm without."""
    a = facing_pose(model)
    tracker = Tracker(hand, TrackerSettings(recheck_above=recheck))
    tracker.start_from(a)
    for k in range(3):
        tracker.step(surface.cloud(a, n=4000, seed=k))
    tracker._prev2 = tracker._prev.copy()
    tracker._prev2[0] += 40.0                 # as if it had moved 40 mm along -x last frame
    out = tracker.step(surface.cloud(a, n=4000, seed=9))
    err = joint_error(model, out, a)
    if recheck is None:
        assert err > 10.0
    else:
        assert err < 1.5


def test_surfaces_of_the_same_angles_are_made_once_and_lie_on_the_moved_model(hand, model):
    from scipy.spatial.transform import Rotation

    tracker = Tracker(hand, TrackerSettings())
    m = tracker.variant.model
    a = facing_pose(model)
    a[PARAM_INDEX["index_mcp_flex"]] = 0.5
    b = a.copy()                                   # the same angles, moved and turned
    b[:3] += [40.0, -25.0, 60.0]
    b[3:6] = (Rotation.from_euler("z", 50, degrees=True)
              * Rotation.from_rotvec(a[3:6])).as_rotvec()
    s_a = tracker._surface(m, a)
    s_b = tracker._surface(m, b)
    assert s_b is s_a
    # the points are fixed to their bones: on the model's surface at the other pose too
    X = m.attached_points(s_a.local, s_a.bones, b)
    assert len(X) > 300 and np.max(np.abs(m.distance(X, b))) < 0.05
    c = a.copy()
    c[PARAM_INDEX["index_mcp_flex"]] = 0.6             # other angles: another surface
    assert tracker._surface(m, c) is not s_a
    tracker._build(hand)                                 # a new hand forgets them
    assert tracker._surface(tracker.variant.model, a) is not s_a


def test_the_kept_surfaces_change_no_result(hand, model, surface, monkeypatch):
    import handtrack.fit.tracker as tracker_mod

    a = facing_pose(model)
    b = a.copy()
    b[:3] += [30.0, -20.0, 40.0]
    b[PARAM_INDEX["middle_pip_flex"]] = 0.5
    _, _, cloud = _clutter(model, surface, a, np.random.default_rng(3))
    _, _, cloud2 = _clutter(model, surface, b, np.random.default_rng(4))
    runs = []
    for memo in (tracker_mod.SURFACE_MEMO, 0):
        monkeypatch.setattr(tracker_mod, "SURFACE_MEMO", memo)
        t = Tracker(hand, TrackerSettings())
        outs = [t.step(cloud), t.step(cloud)]
        t._lost = True  # found afresh: the 6 and 9 DOF stages start at the rest angles again
        outs.append(t.step(cloud2))
        runs.append((np.array([o.joints for o in outs]), len(t._surface_memo)))
    assert runs[0][1] > 0 and runs[1][1] == 0
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert joint_error(model, outs[2], b) < 4.0
