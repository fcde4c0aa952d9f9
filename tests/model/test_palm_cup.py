"""The palm's cupping: the ring and little metacarpals flex at their CMC with the MCP."""

import numpy as np
import pytest
from test_model_distance import fd_jacobian_check, points_near
from test_model_kinematics import random_pose

from handtrack.io.hand_file import default_hand
from handtrack.model.hand import JOINT_INDEX, HandMeasurements
from handtrack.model.hand_model import HandModel
from handtrack.model.skeleton import CMC_FRACTION, PARAM_INDEX, palm_cup

RNG = np.random.default_rng(5)
CUP = {"palm_cup_ring": 0.1, "palm_cup_little": 0.2}


def _hand(side="right", extra=CUP):
    h = default_hand(side)
    return HandMeasurements(h.rest_joints, h.segment_radius, h.palm_thickness, h.side,
                            extra=dict(extra))


@pytest.mark.parametrize("side", ["right", "left"])
def test_cupping_joint_jacobian_and_metaball_derivatives_match_finite_differences(side):
    model = HandModel.full(_hand(side))
    eps = 1e-6
    for _ in range(3):
        a = random_pose(model, RNG)
        X, J = model.joints_and_jacobian(a)
        fd = np.empty_like(J)
        for k in range(model.n_params):
            e = np.zeros(model.n_params)
            e[k] = eps
            fd[:, :, k] = (model.joints(a + e) - model.joints(a - e)) / (2 * eps)
        assert np.abs(J - fd).max() < 1e-7 * np.abs(fd).max()
        relg, relJ, keep = fd_jacobian_check(model, a, points_near(model, a, 300, RNG))
        assert keep.sum() > 200 and relg.max() < 1e-5 and relJ.max() < 1e-5


def test_the_little_mcp_turns_about_its_cmc_by_the_coupled_angle():
    hand = _hand()
    cupped, rigid = HandModel.full(hand), HandModel.full(default_hand())
    w, mcp = (hand.joint(n) for n in ("wrist", "little_mcp"))
    pivot = w + CMC_FRACTION * (mcp - w)
    a = cupped.zero_pose()
    a[PARAM_INDEX["little_mcp_flex"]] = np.radians(80.0)
    Jc, Jr = cupped.joints(a), rigid.joints(a)
    m = JOINT_INDEX["little_mcp"]
    # the MCP keeps its distance to the CMC, turned 0.2 x 80 = 16 degrees toward the palm
    u, v = mcp - pivot, Jc[m] - pivot
    assert np.isclose(np.linalg.norm(v), np.linalg.norm(u))
    turn = np.degrees(np.arccos(u @ v / (np.linalg.norm(u) * np.linalg.norm(v))))
    assert abs(turn - 16.0) < 1e-6 and v[2] < u[2]          # toward the palm (-z)
    # the rest of the hand does not move; the little finger's bones keep their lengths
    others = [i for i in range(21) if i not in [JOINT_INDEX[f"little_{j}"]
                                                  for j in ("mcp", "pip", "dip", "tip")]]
    np.testing.assert_allclose(Jc[others], Jr[others], atol=1e-9)
    for p, c in (("mcp", "pip"), ("pip", "dip"), ("dip", "tip")):
        i, j = JOINT_INDEX[f"little_{p}"], JOINT_INDEX[f"little_{c}"]
        assert np.isclose(np.linalg.norm(Jc[j] - Jc[i]), np.linalg.norm(Jr[j] - Jr[i]))
    # extension cups the other way; at zero the hands are the same
    np.testing.assert_allclose(cupped.joints(cupped.zero_pose()), rigid.joints(a * 0))


def test_hand_file_fields_set_the_cupping_and_bad_values_are_refused():
    assert palm_cup(_hand()) == {"ring": 0.1, "little": 0.2}
    assert palm_cup(_hand(extra={"palm_cup_little": 0.3}))["little"] == 0.3
    for bad in ("x", 0.9, -0.1):
        with pytest.raises(ValueError, match="palm_cup_little"):
            HandModel.full(_hand(extra={"palm_cup_little": bad}))


def test_the_pronated_hands_cupped_little_finger_is_reached_with_its_hand_file():
    """IK on the pronated family's thumb holding the little finger down (a hand the
    model did not generate): its little MCP, turned by the family's own cupping, is
    reached by the model its hand.yaml builds, not by the rigid palm."""
    from handtrack.model.ik import fit_joints, perturbed_starts
    from handtrack.synth.family import PronatedHand, family_hand
    from handtrack.synth.motion import make_motion

    kin = PronatedHand(default_hand())
    a = make_motion("count_thumb", 110, seed=0, model=kin)[85]
    T = kin.joints(a)
    errs = {}
    for name, hand in (("cup", family_hand("pronated", default_hand())),
                       ("rigid", default_hand())):
        model = HandModel.full(hand)
        errs[name] = fit_joints(model, T, perturbed_starts(model, a, 3, seed=1)).errors
    little = [JOINT_INDEX[f"little_{j}"] for j in ("mcp", "pip", "dip", "tip")]
    # measured: little MCP 2.8 mm with the cupping palm, 8.1 rigid; the little finger's
    # worst joint 3.9 / 8.3
    assert errs["cup"][JOINT_INDEX["little_mcp"]] < 0.5 * errs["rigid"][JOINT_INDEX["little_mcp"]]
    assert errs["cup"][little].max() < 5.0 and errs["rigid"][little].max() > 7.0
