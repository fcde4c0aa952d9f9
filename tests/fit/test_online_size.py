"""Online sizing: a sequence without hand.yaml of a hand that is not the default's size.

The hand is the synthesiser's (sphere-traced capsules, not the tracker's
ellipsoids), 0.85 times the default hand; its depth clouds have noise, holes,
a sleeve and a wall. The same clouds are tracked given the true hand.yaml,
given none (sized online, the default) and given none with the sizing off.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from handtrack.fit.evaluate import evaluate
from handtrack.fit.online_size import OnlineSizer, OnlineSizeSettings
from handtrack.fit.size import proportioned_hand, scale_palm
from handtrack.fit.tracker import TrackerSettings
from handtrack.io.hand_file import default_hand, read_hand, write_hand
from handtrack.model.hand import JOINT_INDEX, SEGMENT_CHILD, SEGMENT_NAMES
from handtrack.pipeline import track_sequence
from handtrack.synth.synthesize import synthesize


def bone_lengths(hand):
    J = hand.rest_joints
    roots = ["thumb_cmc", "index_mcp", "middle_mcp", "ring_mcp", "little_mcp"]
    out = [np.linalg.norm(J[JOINT_INDEX[r]] - J[0]) for r in roots]
    out += [np.linalg.norm(J[JOINT_INDEX[SEGMENT_CHILD[s]]] - J[JOINT_INDEX[s]])
            for s in SEGMENT_NAMES]
    return np.array(out)


def test_scale_palm_moves_the_digit_roots_and_keeps_each_digit():
    h = default_hand()
    p = scale_palm(h, width=1.2, length=0.9)
    J0, J1 = h.rest_joints, p.rest_joints
    ym = J0[JOINT_INDEX["middle_mcp"], 1]
    for root, digit in (("thumb_cmc", "thumb"), ("index_mcp", "index"), ("little_mcp", "little")):
        i = JOINT_INDEX[root]
        assert J1[i, 0] == pytest.approx(0.9 * J0[i, 0])
        assert J1[i, 1] - ym == pytest.approx(1.2 * (J0[i, 1] - ym))
        # the digit's other joints moved with its root: its shape is unchanged
        chain = [j for j in JOINT_INDEX if j.startswith(digit)]
        np.testing.assert_allclose(J1[[JOINT_INDEX[c] for c in chain]] - J1[i],
                                   J0[[JOINT_INDEX[c] for c in chain]] - J0[i], atol=1e-12)
    np.testing.assert_allclose(J1[0], J0[0])
    # the middle finger lies on the palm's axis: it only moves along it
    m = JOINT_INDEX["middle_tip"]
    assert J1[m, 1] == pytest.approx(J0[m, 1])
    # proportioned_hand is the palm, then the digits, then the overall scale
    q = proportioned_hand(h, 1.1, {"index": 1.05}, 1.2, 0.9)
    assert np.linalg.norm(q.joint("index_tip") - q.joint("index_mcp")) == pytest.approx(
        1.1 * 1.05 * np.linalg.norm(h.joint("index_tip") - h.joint("index_mcp")))
    with pytest.raises(ValueError, match="palm"):
        scale_palm(h, 0.0, 1.0)


def test_sizer_waits_for_confident_frames():
    sizer = OnlineSizer(default_hand(), settings=OnlineSizeSettings(first_frames=2))
    a = np.zeros(26)
    pts = np.random.default_rng(0).normal(0, 30, (500, 3))
    assert sizer.offer(pts, a, 0.3) is None  # not confident: not kept
    assert sizer._frames == [] and sizer.estimate is None and not sizer.done


@pytest.fixture(scope="module")
def small_hand_sequence(tmp_path_factory):
    root = tmp_path_factory.mktemp("online")
    true_hand = proportioned_hand(default_hand(), scale=0.85)
    write_hand(true_hand, root / "true_hand.yaml")
    seq = synthesize(root / "seq", "open_close", 9, seed=1, images=False, clouds=True,
                     hand=root / "true_hand.yaml", progress=False)
    (seq / "hand.yaml").unlink()  # no hand.yaml: the tracker sizes the hand itself
    return root, seq


def test_no_hand_yaml_tracks_within_1_5mm_of_the_true_hand(small_hand_sequence):
    root, seq = small_hand_sequence
    err = {}
    for name, hand, online in (("true", root / "true_hand.yaml", None), ("sized", None, None),
                               ("off", None, False)):
        track_sequence(seq, root / name, hand_path=hand, source="clouds", progress=False,
                       settings=TrackerSettings(online_size=online))
        err[name] = evaluate(root / name / "joints.csv", seq / "ground_truth.csv")["mean_mm"]
    summary = json.loads((root / "sized" / "summary.json").read_text())
    # measured: true 2.6, sized 3.1, default hand unsized 7.3 mm
    assert err["sized"] <= err["true"] + 1.5, err
    assert err["off"] > err["true"] + 3.0, err
    assert summary["hand_scale"] == pytest.approx(0.85, rel=0.06)
    rel = bone_lengths(read_hand(root / "sized" / "hand.yaml")) / bone_lengths(
        read_hand(root / "true_hand.yaml"))
    assert np.abs(rel - 1.0).max() < 0.06, rel  # measured 4-5 %
    # an explicit hand.yaml is used as it is
    np.testing.assert_allclose(read_hand(root / "true" / "hand.yaml").rest_joints,
                               read_hand(root / "true_hand.yaml").rest_joints)


def test_a_wider_palm_is_sized_in_its_proportions(tmp_path):
    # 1.05x the default hand with a palm 1.15x as wide (the synthesiser's capsules): the
    # overall scale alone took a 1.15x hand (digits 9 % too long, 2.5 mm worse than the
    # true hand.yaml); the refinements' joint search sizes the palm's width apart
    true_hand = proportioned_hand(default_hand(), scale=1.05, palm_width=1.15)
    write_hand(true_hand, tmp_path / "true_hand.yaml")
    seq = synthesize(tmp_path / "seq", "open_close", 14, seed=2, images=False, clouds=True,
                     hand=tmp_path / "true_hand.yaml", progress=False)
    (seq / "hand.yaml").unlink()
    err = {}
    for name, hand in (("true", tmp_path / "true_hand.yaml"), ("sized", None)):
        track_sequence(seq, tmp_path / name, hand_path=hand, source="clouds", progress=False)
        err[name] = evaluate(tmp_path / name / "joints.csv", seq / "ground_truth.csv")["mean_mm"]
    summary = json.loads((tmp_path / "sized" / "summary.json").read_text())
    sized = read_hand(tmp_path / "sized" / "hand.yaml")
    rel = bone_lengths(sized) / bone_lengths(true_hand)
    assert np.abs(rel - 1.0).max() < 0.05, rel
    # the palm's width (index to little MCP) as wide as the true one
    width = [np.linalg.norm(h.joint("index_mcp") - h.joint("little_mcp"))
             for h in (sized, true_hand)]
    assert width[0] == pytest.approx(width[1], rel=0.05)
    # measured: bones -0.1 to +2.3 %, scale 1.049, palm width 1.209 (truth 1.05, 1.15), the
    # index-little MCP width 4.8 % wide; the mean joint error 3.7 mm against 3.2 with the
    # true hand.yaml (refinements from 4 frames: bones 1.1-1.3 %, width 1.156, 4.2 against
    # 3.0; from 8: the width 5.4 % wide): most of these 14 frames are tracked before the
    # last refinement (at the 12th confident frame)
    assert summary["hand_scale"] * summary["palm_scales"]["width"] == pytest.approx(
        1.05 * 1.15, rel=0.05)
    assert err["sized"] <= err["true"] + 2.0, err


def test_a_stereo_rigs_sizing_judges_visibility_from_its_pairs(monkeypatch):
    """The sizing's fits see a stereo cloud as the tracker does: from both cameras of each
    pair (from the first camera alone, bench_sizing's 1.2x hand on stereo clouds was sized
    1.26-1.29 and tracked 7.7 mm; from the pairs 1.18-1.22 and 6.2 mm, its true hand 3.6)."""
    import handtrack.fit.online_size as online_size
    from handtrack.fit.tracker import Tracker

    pairs = np.array([[[0.0, 0.0, 0.0], [120.0, 0.0, 0.0]]])
    tr = Tracker(default_hand(), TrackerSettings(online_size=True), viewpoint=pairs[0, 0],
                 viewpoints=pairs)
    np.testing.assert_array_equal(tr.sizer.viewpoints, pairs)
    assert Tracker(default_hand(), TrackerSettings(online_size=True)).sizer.viewpoints is None
    seen = {}

    def spy(clouds, hand, poses, **kw):
        seen.update(kw)
        raise RuntimeError("stop")

    monkeypatch.setattr(online_size, "estimate_hand_size", spy)
    pts = np.random.default_rng(0).normal(0, 30, (500, 3)) + [0, 0, 450]
    with pytest.raises(RuntimeError, match="stop"):
        tr.sizer.offer(pts, np.zeros(26), 0.95)
    np.testing.assert_array_equal(seen["viewpoints"], pairs)
