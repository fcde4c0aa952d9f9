"""The soft DIP-PIP coupling: residuals, Jacobian, and a hidden fingertip it bends."""

from __future__ import annotations

import numpy as np
from term_checks import assert_term_jacobian, fits_with_and_without
from tracking_clouds import SkinnedSurface, facing_pose

from handtrack.fit.coupling import COUPLING_SIGMA_DEG, COUPLING_SLACK_DEG, DipPipCoupling
from handtrack.io.hand_file import default_hand
from handtrack.model.hand import FINGERS, JOINT_INDEX
from handtrack.model.hand_model import HandModel
from handtrack.model.names import PARAM_INDEX


def _set(a, finger, pip, dip):
    a[PARAM_INDEX[f"{finger}_pip_flex"]] = np.radians(pip)
    a[PARAM_INDEX[f"{finger}_dip_flex"]] = np.radians(dip)


def test_the_coupling_is_free_near_two_thirds_and_grows_beyond_the_slack():
    model = HandModel.full(default_hand())
    assert len(DipPipCoupling()) == 4                     # every finger by default
    term = DipPipCoupling(fingers=FINGERS)
    a = model.zero_pose()
    _set(a, "index", 90.0, 60.0)                                  # coupled exactly
    _set(a, "middle", 90.0, 60.0 + COUPLING_SLACK_DEG - 0.5)      # within the slack
    _set(a, "ring", 95.0, 0.0)                                    # a straight hidden tip
    _set(a, "little", 30.0, 80.0)                                 # hooked far past it
    r, J = term.residuals(model, a)
    want = [0.0, 0.0, (95 * 2 / 3 - COUPLING_SLACK_DEG) / COUPLING_SIGMA_DEG,
            (80 - 20 - COUPLING_SLACK_DEG) / COUPLING_SIGMA_DEG]
    np.testing.assert_allclose(r, want, rtol=1e-9, atol=1e-12)
    assert np.all(J[:2] == 0)
    assert_term_jacobian(term, model, a, eps=1e-7, atol=1e-6)


def test_a_hidden_fingertip_is_bent_with_its_finger():
    """A closed hand whose middle finger's distal segment gives no point (under the
    thumb, against the palm): from a start with that DIP straight, the fit without the
    term puts it anywhere (measured: 71 degrees, the tip 14 mm off; the true DIP 50;
    with E2's points drawn at random before, 90, its limit, and 16 mm); with it the
    DIP stays near its coupled value (measured 41) and the tip 8.5 mm off."""
    hand = default_hand()
    model = HandModel.full(hand)
    true = facing_pose(model)
    for f in ("index", "middle", "ring", "little"):
        true[PARAM_INDEX[f"{f}_mcp_flex"]] = np.radians(60)
        _set(true, f, 80.0, 50.0)
    X = model.joints(true)
    cloud = SkinnedSurface(model).cloud(true, n=5000, seed=2)
    d, t = X[JOINT_INDEX["middle_dip"]], X[JOINT_INDEX["middle_tip"]]
    u = np.clip((cloud - d) @ (t - d) / np.dot(t - d, t - d), 0.0, 1.0)
    near = np.linalg.norm(cloud - (d + u[:, None] * (t - d)), axis=1) < 14.0
    cloud = cloud[~near]  # the distal segment gives no point
    start = true.copy()
    start[PARAM_INDEX["middle_dip_flex"]] = 0.0
    out = {}
    for w, res in fits_with_and_without(DipPipCoupling(), 0.3, hand, cloud, start).items():
        a = res.params_full
        out[w] = (np.degrees(a[PARAM_INDEX["middle_dip_flex"]]),
                  np.linalg.norm(model.joints(a)[JOINT_INDEX["middle_tip"]]
                                 - X[JOINT_INDEX["middle_tip"]]))
    assert abs(out[0.0][0] - 50.0) > 17.0 and out[0.0][1] > 12.0
    assert abs(out[0.3][0] - 50.0) < 11.0 and out[0.3][1] < 0.7 * out[0.0][1]
