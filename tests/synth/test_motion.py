"""Motions: deterministic, smooth, within the limits, starting open and facing the cameras."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.hand import JOINT_INDEX
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import PARAM_INDEX
from handtrack.synth.motion import MOTIONS, ease_keys, facing_rotation, make_motion
from handtrack.synth.views import RIG_TARGET, make_rig

FLEX = [i for n, i in PARAM_INDEX.items() if n.endswith("_flex")]


@pytest.fixture(scope="module")
def model():
    return HandModel.full(default_hand())


def _palm_normal(model, pose):
    """World direction the palm faces: the hand frame's -z (mirrored frame included)."""
    st = model.pose(pose)
    return st.Rb[0] @ np.array([0.0, 0.0, -1.0])


@pytest.mark.parametrize("name", MOTIONS)
def test_motion_starts_open_facing_the_cameras(model, name):
    poses = make_motion(name, 40, seed=3, model=model)
    assert poses.shape == (40, 26)
    a0 = poses[0]
    assert np.all(np.abs(a0[FLEX]) <= np.radians(15.0))  # an open hand
    X = model.joints(a0)
    tip_reach = np.linalg.norm(X[JOINT_INDEX["middle_tip"]] - X[0])
    rest_reach = np.linalg.norm(default_hand().joint("middle_tip"))
    assert tip_reach > 0.95 * rest_reach
    cams = make_rig(3, (640, 480))
    centre = np.mean([c.center for c in cams], axis=0)
    palm = X[[0, 5, 9, 13, 17]].mean(axis=0)
    to_cams = (centre - palm) / np.linalg.norm(centre - palm)
    assert _palm_normal(model, a0) @ to_cams > np.cos(np.radians(20.0))
    assert 400.0 <= np.linalg.norm(palm - centre) <= 500.0
    # the hand is in front of every camera, near the rig's target
    assert np.linalg.norm(palm - np.array(RIG_TARGET)) < 80.0


@pytest.mark.parametrize("name", MOTIONS)
def test_motion_within_limits_smooth_and_deterministic(model, name):
    poses = make_motion(name, 60, seed=5, model=model)
    lo, hi = model.lower[6:], model.upper[6:]
    assert np.all(poses[:, 6:] >= lo - 1e-9) and np.all(poses[:, 6:] <= hi + 1e-9)
    X = np.array([model.joints(p) for p in poses])
    step = np.linalg.norm(np.diff(X, axis=0), axis=2).max()
    assert step < 40.0  # mm per frame at 30 fps: fast but trackable
    # smooth: the largest acceleration is small against the largest speed (a
    # jump of J mm would make both at least J; eased moves of >= 12 frames give
    # a ratio of about pi / 12)
    acc = np.linalg.norm(np.diff(X, 2, axis=0), axis=2).max()
    assert acc < 0.5 * step
    again = make_motion(name, 60, seed=5, model=model)
    np.testing.assert_array_equal(poses, again)
    # the motion moves the hand
    assert np.linalg.norm(X - X[0], axis=2).max() > 30.0


def test_mixed_depends_on_seed(model):
    a = make_motion("mixed", 30, seed=1, model=model)
    b = make_motion("mixed", 30, seed=2, model=model)
    np.testing.assert_array_equal(a[0, 6:], b[0, 6:])  # both start open
    assert np.abs(a[20] - b[20]).max() > 0.1


def test_pinch_brings_thumb_and_index_tips_together(model):
    poses = make_motion("pinch", 40, seed=0, model=model)
    X = np.array([model.joints(p) for p in poses])
    gap = np.linalg.norm(X[:, JOINT_INDEX["thumb_tip"]] - X[:, JOINT_INDEX["index_tip"]],
                         axis=1)
    assert gap[0] > 60.0
    assert gap.min() < 10.0
    assert np.argmin(gap) in range(12, 28)  # in the middle of the sequence
    # the other fingertips stay away from the thumb
    other = np.linalg.norm(X[:, JOINT_INDEX["little_tip"]] - X[:, JOINT_INDEX["thumb_tip"]],
                           axis=1)
    assert other.min() > 25.0


def test_count_raises_fingers_one_by_one(model):
    poses = make_motion("count", 100, seed=0, model=model)
    flexed = {f: poses[:, PARAM_INDEX[f"{f}_pip_flex"]] > np.radians(60.0)
              for f in ("index", "middle", "ring", "little")}
    # all four are bent at some time (the fist), then rise in order: index first
    fist = np.flatnonzero(np.all([flexed[f] for f in flexed], axis=0))
    assert len(fist)
    t_rise = {f: fist[-1] + np.argmax(~flexed[f][fist[-1]:]) for f in flexed}
    assert t_rise["index"] < t_rise["middle"] < t_rise["ring"] < t_rise["little"]
    assert np.all(np.abs(poses[-1, FLEX]) <= np.radians(15.0))  # open at the end


def test_wave_rotates_about_the_view_axis(model):
    poses = make_motion("wave", 60, seed=0, model=model)
    R0 = facing_rotation("right")
    angles = []
    for p in poses:
        R = model.pose(p).Rb[0]
        d = R @ R0.T  # the rotation added to the facing pose
        angles.append(np.degrees(np.arctan2(d[1, 0], d[0, 0])))
    assert max(angles) > 15.0 and min(angles) < -15.0


def test_left_hand_faces_the_cameras_too():
    model = HandModel.full(default_hand("left"))
    a0 = make_motion("open_close", 10, seed=0, model=model)[0]
    X = model.joints(a0)
    n = _palm_normal(model, a0)
    assert n @ np.array([0.0, 0.0, -1.0]) > 0.95
    # fingers up (world -y), thumb on the image's left for a left hand (world -x)
    assert (X[JOINT_INDEX["middle_tip"]] - X[0])[1] < -150.0
    assert (X[JOINT_INDEX["thumb_tip"]] - X[JOINT_INDEX["little_tip"]])[0] < -50.0


def test_ease_keys_hits_keys_with_zero_velocity():
    keys = np.array([[0.0, 1.0], [2.0, -1.0], [5.0, 0.0]])
    times = np.array([0.0, 10.0, 20.0])
    out = ease_keys(keys, times, 31)
    np.testing.assert_allclose(out[[0, 10, 20]], keys)
    np.testing.assert_allclose(out[25:], keys[-1][None, :].repeat(6, axis=0))
    # halfway between keys: the mean of the two
    np.testing.assert_allclose(out[5], keys[:2].mean(axis=0), atol=1e-12)
    fine = ease_keys(keys, times * 100, 2001)
    v = np.diff(fine, axis=0)
    assert np.abs(v[999]).max() < 1e-4 and np.abs(v[1000]).max() < 1e-4  # at key 1


def test_bad_arguments(model):
    with pytest.raises(ValueError, match="unknown motion"):
        make_motion("juggle", 10, model=model)
    with pytest.raises(ValueError, match="frames"):
        make_motion("wave", 0, model=model)
    with pytest.raises(ValueError, match="26"):
        make_motion("wave", 10, model=HandModel.glove(default_hand()))
