"""Dynamic gestures as segments: on the model performing scripted gestures (clean),
and the pieces (one-way moves, letter paths)."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.posture.dynamic import letter_path_world, resample_path, swings
from handtrack.posture.evaluate import segment_scores
from handtrack.posture.library import load_vocabulary
from handtrack.posture.recognize import ViewFrame, recognize_sequence
from handtrack.synth.labelled import make_script


@pytest.fixture(scope="module")
def model():
    return HandModel.full(default_hand())


def _run(model, script, vocabulary, seed, view=None, R=None):
    s = make_script(script, seed=seed, hold=(10, 14), variation_deg=0.0)
    J = np.array([model.joints(p) for p in s.poses])
    if R is not None:
        J = J @ R.T
    _, segs = recognize_sequence(np.arange(len(J)), J, load_vocabulary(vocabulary),
                                 view=view)
    return s, segs, len(J)


def test_gesture_segments_found_within_5_frames(model):
    s, segs, n = _run(model, "gestures:grab,pinch,wave,swipes", "gestures", 4)
    assert {g for _, _, g in s.segments} == {"grab", "release", "pinch_start", "pinch_end",
                                             "wave", "swipe_left", "swipe_right"}
    r = segment_scores(s.segments, [(g.start, g.end, g.name) for g in segs], n)
    assert r["found"] == r["truth"] and r["false"] == 0, (s.segments, segs)


def test_left_and_right_are_the_cameras(model):
    # a camera looking the other way (turned 180 degrees about the vertical) sees the
    # hand from behind: the same swipe goes to the other side of its image
    R = np.diag([-1.0, 1.0, -1.0])
    s, segs, _ = _run(model, "gestures:swipes", "gestures", 2, view=ViewFrame.from_rotation(R))
    names = [g.name for g in segs if g.name.startswith("swipe")]
    assert names == ["swipe_right", "swipe_left"]


def test_letters_with_movement(model):
    s, segs, n = _run(model, "lsf:AZIJO", "lsf", 3)
    assert [g for _, _, g in s.segments] == ["lsf_z", "lsf_j"]
    r = segment_scores(s.segments, [(g.start, g.end, g.name) for g in segs], n)
    assert r["found"] == 2 and r["false"] == 0, (s.segments, segs)


def test_swings_split_a_signal_into_one_way_moves():
    t = np.arange(100, dtype=float)
    x = np.zeros(100)
    x[20:35] = 0.5 - 0.5 * np.cos(np.pi * (t[20:35] - 20) / 15)  # 0 -> 1 over frames 20-35
    x[35:] = 1.0
    x[60:70] = 1.0 - 0.3 * (0.5 - 0.5 * np.cos(np.pi * (t[60:70] - 60) / 10))
    x[70:] = 0.7
    out = swings(x, amplitude=0.25)
    assert len(out) == 2
    (s0, e0, d0), (s1, e1, d1) = out
    assert abs(s0 - 20) <= 2 and abs(e0 - 35) <= 2 and d0 == pytest.approx(1.0, abs=0.02)
    assert abs(s1 - 60) <= 2 and abs(e1 - 70) <= 2 and d1 == pytest.approx(-0.3, abs=0.02)
    assert swings(x, amplitude=0.5) == [out[0]]


def test_letter_path_is_mirrored_for_the_camera():
    voc = load_vocabulary("lsf")
    P = letter_path_world(voc.postures["lsf_z"].motion, np.zeros(3), 100.0, "right")
    # the Z's first stroke goes to the signer's right: the image's left (-x)
    assert P[1, 0] == pytest.approx(-80.0) and P[1, 1] == pytest.approx(0.0)
    Q = resample_path(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 5)
    np.testing.assert_allclose(Q, [[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1]])


def test_a_letter_is_found_when_the_tracker_loses_a_finger_as_it_starts(model):
    # measured on the merged tracker (lsf seed 11, a tuning seed): as J's movement
    # starts, the fit swaps the little finger for the ring finger and shifts the hand
    # 15 mm for a few frames (the little tip 60 mm off, J's handshape not recognised);
    # the segment must still start where the hand starts moving, not after the glitch
    s = make_script("lsf:UJU", seed=2, hold=(10, 14), variation_deg=0.0)
    (t0, t1, g), = s.segments
    assert g == "lsf_j"
    poses = s.poses.copy()
    for f in range(t0 + 2, t0 + 7):  # 5 frames: longer than the handshape gaps bridged
        p = poses[f]
        p[18:22], p[22:26] = p[22:26].copy(), p[18:22].copy()  # ring <-> little
        p[0] += 15.0
    J = np.array([model.joints(p) for p in poses])
    _, segs = recognize_sequence(np.arange(len(J)), J, load_vocabulary("lsf"))
    found = [x for x in segs if x.name == "lsf_j"]
    assert len(found) == 1, segs
    assert abs(found[0].start - t0) <= 5 and abs(found[0].end - t1) <= 5, (t0, t1, found)


@pytest.mark.parametrize("pinch_frames, expected", [(1, []), (12, ["pinch_start", "pinch_end"])])
def test_a_posture_passed_through_is_not_a_transition(model, pinch_frames, expected):
    """Between ok and point the thumb passes over the index tip as in pinch (tracked
    sequences, bench_posture seeds 81-82: pinch for 5-6 frames, then a false
    pinch_start / pinch_end pair). A transition needs both postures held min_hold (8)
    frames: the pinch passed through (one frame at its pose: 7 frames labelled pinch,
    measured) gives nothing, the same pinch held 12 frames (18 labelled) both."""
    voc = load_vocabulary("gestures")
    poses = []

    def go(a, b, n=6):
        for t in np.linspace(0, 1, n + 2)[1:-1]:
            w = 0.5 - 0.5 * np.cos(np.pi * t)
            poses.append((1 - w) * voc.pose(a) + w * voc.pose(b))

    poses += [voc.pose("ok")] * 15
    go("ok", "pinch")
    poses += [voc.pose("pinch")] * pinch_frames
    go("pinch", "point")
    poses += [voc.pose("point")] * 15
    J = np.array([model.joints(p) for p in poses])
    labels, segs = recognize_sequence(np.arange(len(J)), J, voc)
    assert [g.name for g in segs if g.name.startswith("pinch")] == expected
    assert "pinch" in [lb.posture for lb in labels]  # it was recognised all the same
