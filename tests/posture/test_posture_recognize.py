"""Recognition of the model in each named pose, with size and viewpoint changes;
the unknown label; the temporal filter."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.posture.library import load_vocabulary
from handtrack.posture.recognize import (
    UNKNOWN,
    GestureRecognizer,
    PostureClassifier,
    TemporalFilter,
    ViewFrame,
)


@pytest.fixture(scope="module")
def models():
    return {s: HandModel.full(default_hand().scaled(s)) for s in (1.0, 0.8, 1.25)}


@pytest.mark.parametrize("vocabulary", ["gestures", "lsf"])
def test_each_posture_is_recognised_clean_any_size_and_view(models, vocabulary):
    voc = load_vocabulary(vocabulary)
    rng = np.random.default_rng(7)
    for scale, model in models.items():
        R = Rotation.random(random_state=rng).as_matrix() if scale != 1.0 else np.eye(3)
        view = ViewFrame.from_rotation(R.T)  # the camera turned with the hand
        clf = PostureClassifier(voc, view=view)
        for name in voc.static_names:
            X = model.joints(voc.pose(name)) @ R.T + rng.uniform(-200, 200, 3)
            label, score = clf.classify(X)
            assert label == name, (scale, name, label)
            assert score > 0.99


def test_between_two_postures_is_unknown(models):
    voc = load_vocabulary("gestures")
    m = models[1.0]
    a = 0.5 * (voc.pose("open") + voc.pose("fist"))
    assert PostureClassifier(voc).classify(m.joints(a))[0] == UNKNOWN
    assert PostureClassifier(voc).classify(np.full((21, 3), np.nan)) == (UNKNOWN, 0.0)


def test_temporal_filter_minimum_duration():
    f = TemporalFilter(min_frames=3)
    raw = ["a"] * 4 + ["b"] + ["a"] * 3 + ["b"] * 5 + [UNKNOWN] * 2 + ["b"]
    out = [f.update(r) for r in raw]
    assert out[:3] == [UNKNOWN, UNKNOWN, "a"]          # a after 3 frames
    assert out[4] == "a" and out[5:8] == ["a"] * 3     # a single b does not flip it
    assert out[8:13] == ["a", "a", "b", "b", "b"]      # b after 3 frames in a row
    assert out[13:] == ["b", "b", "b"]                 # 2 unknown frames do not


def test_temporal_filter_hysteresis_does_not_add_delay():
    # measured on lsf tuning seed 11: the first frame of O's hold still showed C (C
    # kept by the hysteresis while O was already the best, then 3 more frames for O)
    f = TemporalFilter(min_frames=3)
    for _ in range(4):
        f.update("a")
    # b is the best but a is kept by the hysteresis for 2 frames, then b wins outright
    out = [f.update("a", "b"), f.update("a", "b"), f.update("b", "b")]
    assert out == ["a", "a", "b"]
    # a frame where the label shown is the best again restarts the count
    out = [f.update("a", "a"), f.update("a", "a"), f.update("b", "b"), f.update("a", "a"),
           f.update("a", "a")]
    assert out == ["b", "b", "b", "b", "b"]
    assert f.update("a") == "a"                         # the third win in a row
    # an unknown frame in between restarts it too (a transition passing by a shape)
    out = [f.update("b"), f.update("b"), f.update(UNKNOWN), f.update("b")]
    assert out == ["a", "a", "a", "a"]


def test_recogniser_hysteresis_keeps_label_near_a_boundary(models):
    voc = load_vocabulary("gestures")
    m = models[1.0]
    rec = GestureRecognizer(voc)
    opn, fist = voc.pose("open"), voc.pose("fist")
    # hold open, then sit where the classifier alone hesitates
    for _ in range(5):
        rec.update(m.joints(opn))
    clf = rec.classifier
    for w in np.linspace(0.0, 0.5, 40):
        X = m.joints(opn * (1 - w) + fist * w)
        if clf.classify(X)[0] == UNKNOWN:
            break
    labs = [rec.update(X).posture for _ in range(6)]
    assert clf.classify(X)[0] == UNKNOWN and labs == ["open"] * 6


@pytest.mark.parametrize("vocabulary", ["gestures", "lsf"])
def test_left_hand_postures_are_recognised(vocabulary):
    voc = load_vocabulary(vocabulary)
    left = HandModel.full(default_hand("left"))
    clf = PostureClassifier(voc, side="left")
    for name in voc.static_names:
        assert clf.classify(left.joints(voc.pose(name, side="left")))[0] == name, name


def test_temporal_filter_near_misses_do_not_break_a_new_labels_row():
    """LSF seeds 41 (N) and 81 (W): the tracked hold's features crossed a tolerance every
    other frame, so the new letter, the nearest posture on every frame, was unknown on
    every second one, never won 3 frames in a row, and the previous label stayed shown
    for 6 frames of the hold. A near miss (unknown, the candidate still nearest) now
    neither counts nor breaks the row; an unknown frame with another nearest does."""
    f = TemporalFilter(min_frames=3)
    for _ in range(4):
        f.update("a")
    out = [f.update("b"), f.update(UNKNOWN, nearest="b"), f.update("b"),
           f.update(UNKNOWN, nearest="b"), f.update("b")]
    assert out == ["a", "a", "a", "a", "b"]      # the third win, two near misses between
    out = [f.update("c"), f.update("c"), f.update(UNKNOWN, nearest="a"), f.update("c")]
    assert out == ["b", "b", "b", "b"]           # another posture nearest: the row restarts
    # the label shown is not kept by near misses of its own: unknown comes in 3 frames
    g = TemporalFilter(min_frames=3)
    for _ in range(3):
        g.update("a")
    assert [g.update(UNKNOWN, nearest="a") for _ in range(3)] == ["a", "a", UNKNOWN]
