"""Scripted labelled sequences: the labels say what the poses are."""

import numpy as np
import pytest

from handtrack.errors import InputError
from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.posture.features import posture_features
from handtrack.posture.library import load_vocabulary
from handtrack.synth.labelled import make_script, touching_fingers


@pytest.fixture(scope="module")
def model():
    return HandModel.full(default_hand())


@pytest.mark.parametrize("script, vocabulary", [("gestures", "gestures"),
                                                ("lsf:ALLO", "lsf")])
def test_held_frames_are_in_their_posture(model, script, vocabulary):
    voc = load_vocabulary(vocabulary)
    s = make_script(script, seed=2, hold=(8, 10), variation_deg=0.0)
    assert len(s.labels) == len(s.poses)
    held = [i for i, lab in enumerate(s.labels) if lab != "-"]
    assert held and any(lab == "-" for lab in s.labels)
    for i in held[::3]:
        lab = s.labels[i]
        x = posture_features(model.joints(s.poses[i]))
        t = posture_features(model.joints(voc.pose(lab)))
        # the held pose is the posture's (the drift, a wave or a swipe move the whole
        # hand only; a wave turns it by up to 22 degrees, the drift by up to 10)
        np.testing.assert_allclose(x[:-1], t[:-1], atol=1e-3)
        assert x[-1] == pytest.approx(t[-1], abs=25.0 if vocabulary == "gestures" else 10.0)


def test_gestures_script_has_every_posture_and_gesture():
    s = make_script("gestures", seed=5, hold=(8, 10))
    assert set(s.labels) - {"-"} == set(load_vocabulary("gestures").names)
    names = [g for _, _, g in s.segments]
    assert sorted(names) == sorted(["grab", "release", "pinch_start", "pinch_end", "wave",
                                    "swipe_left", "swipe_right"])
    for a, b, _ in s.segments:
        assert 0 <= a < b < len(s.poses)


def test_doubled_letter_moves_sideways_between(model):
    s = make_script("lsf:LL", seed=0, hold=(8, 9))
    runs = [i for i in range(1, len(s.labels)) if s.labels[i] == "lsf_l"
            and s.labels[i - 1] != "lsf_l"]
    assert len(runs) == 2
    x0, x1 = s.poses[runs[0], 0], s.poses[runs[1], 0]
    assert x1 - x0 == pytest.approx(-35.0, abs=3.0)  # toward the signer's right


def test_only_fingers_touching_a_neighbour_vary_their_abduction_less():
    voc = load_vocabulary("lsf")
    touch = {n: "".join("x" if t else "." for t in touching_fingers(voc.postures[n].angles))
             for n in ("lsf_u", "lsf_r", "lsf_v", "lsf_w", "lsf_d", "lsf_a")}
    # together (U), crossed (R), a fist (A): touching; spread (V's index and middle, W),
    # an extended finger beside folded ones (D's index): not
    assert touch == {"lsf_u": "xxxx", "lsf_r": "xxxx", "lsf_v": "..xx", "lsf_w": "....",
                     "lsf_d": ".xxx", "lsf_a": "xxxx"}
    s = make_script("lsf:" + "UV" * 30, seed=3, hold=(3, 4), variation_deg=5.0,
                    abduction_deg=2.0)
    dev = {"lsf_u": [], "lsf_v": []}
    for f in range(1, len(s.labels)):
        lab = s.labels[f]
        if lab in dev and s.labels[f - 1] != lab:  # the first frame of each hold
            d = np.degrees(s.poses[f, 6:] - voc.postures[lab].angles[6:])
            dev[lab].append(d[[11 - 6, 15 - 6]])  # index and middle abduction
    su, sv = (float(np.sqrt(np.mean(np.square(dev[n])))) for n in ("lsf_u", "lsf_v"))
    assert len(dev["lsf_u"]) == 30 and 1.4 < su < 2.6 and 3.8 < sv < 6.2, (su, sv)


def test_bad_scripts():
    with pytest.raises(InputError, match="unknown script"):
        make_script("tango")
    with pytest.raises(InputError, match="letters a-z"):
        make_script("lsf:ab1")
    with pytest.raises(InputError, match="unknown gestures script item"):
        make_script("gestures:point,jump")


def test_letters_pointing_down_are_raised_into_the_view(model):
    """M, N, P, Q point down: held, they are signed higher, so every fingertip stays in
    the depth sensor's image (at the usual height N's index tip was 10-20 pixels below
    it); a letter pointing up keeps the usual height."""
    from handtrack.fit.energy import in_view
    from handtrack.synth.motion import DEFAULT_WRIST
    from handtrack.synth.synthesize import Synthesizer, sensor_depth_camera

    cam = sensor_depth_camera(Synthesizer("open_close", 1, 0, images=False,
                                          clouds=True).sensor)
    s = make_script("lsf:MNPQA", seed=3, hold=(8, 9), variation_deg=0.0)
    tips = [4, 8, 12, 16, 20]
    for name in ("lsf_m", "lsf_n", "lsf_p", "lsf_q", "lsf_a"):
        held = [i for i, lab in enumerate(s.labels) if lab == name]
        J = np.array([model.joints(s.poses[i]) for i in held])
        assert in_view(cam, J[:, tips].reshape(-1, 3), margin_px=-4.0).all(), name
        if name == "lsf_a":
            assert abs(s.poses[held[0], 1] - DEFAULT_WRIST[1]) < 8.0
        else:
            assert s.poses[held[0], 1] < DEFAULT_WRIST[1] - 40.0, name
            # the same hold at the usual height leaves the image
            low = J.copy()
            low[..., 1] += DEFAULT_WRIST[1] - s.poses[held[0], 1]
            if name == "lsf_n":
                assert not in_view(cam, low[:, tips].reshape(-1, 3)).all()
