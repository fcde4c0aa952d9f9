"""The escape's aids: the finger-crossing term (residuals, Jacobian, what it does to a
fit) and the escape of a finger pinned at its flexion limit."""

from __future__ import annotations

import numpy as np
import pytest
from term_checks import assert_term_jacobian, fits_with_and_without
from tracking_clouds import SkinnedSurface, facing_pose

from handtrack.fit.crossing import CROSSING_SLACK_DEG, FingerCrossing
from handtrack.fit.init import shifted_fingers
from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.model.names import JOINT_NAMES, PARAM_INDEX


def _abd(a, finger, deg):
    a[PARAM_INDEX[f"{finger}_mcp_abd"]] = np.radians(deg)


def test_crossing_is_zero_apart_and_grows_past_the_slack():
    model = HandModel.full(default_hand())
    term = FingerCrossing()
    a = model.zero_pose()
    _abd(a, "ring", -4.0)
    _abd(a, "little", -14.0)  # spread apart: no crossing
    r, J = term.residuals(model, a)
    assert len(term) == 2 and np.all(r == 0) and np.all(J == 0)
    _abd(a, "little", -4.0 + CROSSING_SLACK_DEG - 0.1)  # within the slack
    assert np.all(term.residuals(model, a)[0] == 0)
    _abd(a, "ring", -20.0)
    _abd(a, "little", 11.0)  # the LSF "I" failure: 31 degrees crossed
    r, _ = term.residuals(model, a)
    np.testing.assert_allclose(r, [0.0, (31.0 - CROSSING_SLACK_DEG) / 5.0], rtol=1e-9)
    _abd(a, "index", -10.0)
    _abd(a, "middle", 10.0)  # index and middle crossed (LSF "R"): free
    assert term.residuals(model, a)[0][0] == 0
    _abd(a, "middle", -30.0)  # the ring finger 10 degrees over the middle finger
    np.testing.assert_allclose(term.residuals(model, a)[0][0],
                               (10.0 - CROSSING_SLACK_DEG) / 5.0, rtol=1e-9)


def test_crossing_jacobian_matches_finite_differences():
    model = HandModel.full(default_hand())
    term = FingerCrossing()
    rng = np.random.default_rng(3)
    a = model.zero_pose() + rng.normal(0, 0.3, 26)
    _abd(a, "middle", -5.0)
    _abd(a, "ring", 8.0)
    _abd(a, "little", 20.0)  # both pairs crossed
    r, _ = term.residuals(model, a)
    assert np.all(r > 0)
    assert_term_jacobian(term, model, a, eps=1e-7, atol=1e-6)


def test_the_term_keeps_a_ring_finger_off_the_little_fingers_points():
    """LSF "I": the little finger alone. From the escape's start with every finger
    shifted one over (the ring finger gets the little finger's extended angles) and the
    ring finger turned 25 degrees over the little one, the fit without the term keeps it
    on the little finger's points (measured 26 degrees crossed); with it the crossing
    stays near the slack (9), and the data fit of that wrong pose is worse (the escape
    then keeps the true one). (From the shifted start alone the fit now uncrosses by
    itself, -12 degrees as in the truth; with E2's points drawn at random it crossed 25.)"""
    hand = default_hand()
    model = HandModel.full(hand)
    true = facing_pose(model)
    for f in ("index", "middle", "ring"):
        true[PARAM_INDEX[f"{f}_mcp_flex"]] = np.radians(80)
        true[PARAM_INDEX[f"{f}_pip_flex"]] = np.radians(100)
        true[PARAM_INDEX[f"{f}_dip_flex"]] = np.radians(60)
    _abd(true, "little", -12.0)
    cloud = SkinnedSurface(model).cloud(true, n=4000, seed=1)
    start = shifted_fingers(true, +1)
    start[PARAM_INDEX["ring_mcp_abd"]] = start[PARAM_INDEX["little_mcp_abd"]] - np.radians(25)
    out = {}
    for w, res in fits_with_and_without(FingerCrossing(), 1.0, hand, cloud, start).items():
        a = res.params_full
        out[w] = (np.degrees(a[PARAM_INDEX["little_mcp_abd"]] - a[PARAM_INDEX["ring_mcp_abd"]]),
                  res.e1)
    assert out[0.0][0] > 20.0
    assert out[1.0][0] < CROSSING_SLACK_DEG + 7.0
    assert out[1.0][1] > out[0.0][1]


@pytest.mark.parametrize("pinned", [None, 0.97])
def test_a_finger_curled_against_its_limit_is_escaped(pinned):
    """An open hand tracked from a pose with the little finger curled fully (its PIP at
    the 135 degree limit): the fit stays there (the finger hides in the palm from E2;
    measured: little tip 74 mm off, confidence 0.95 against 0.99 before, above the
    escape threshold). With ``escape_pinned`` the pinned PIP and the confidence's drop
    relaunch the fit from shifted fingers: the little finger extends again (1.7 mm)."""
    hand = default_hand()
    model = HandModel.full(hand)
    true = facing_pose(model)
    _abd(true, "little", -10.0)
    cloud = SkinnedSurface(model).cloud(true, n=6000, seed=2)
    curled = true.copy()
    curled[PARAM_INDEX["little_mcp_flex"]] = np.radians(45)
    curled[PARAM_INDEX["little_pip_flex"]] = model.upper[PARAM_INDEX["little_pip_flex"]]
    curled[PARAM_INDEX["little_dip_flex"]] = np.radians(60)
    tracker = Tracker(hand, TrackerSettings(escape_pinned=pinned), viewpoint=(0, 0, 0))
    tracker.start_from(true)
    for _ in range(3):  # the recent confidences, of the open hand
        tracker.step(cloud)
    tracker.start_from(curled)
    out = tracker.step(cloud)
    tip = JOINT_NAMES.index("little_tip")
    err = np.linalg.norm(out.joints[tip] - model.joints(true)[tip])
    if pinned is None:
        assert out.status == "tracked" and err > 40.0
    else:
        assert out.status == "escaped" and err < 5.0
