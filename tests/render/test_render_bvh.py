"""BVH export: hierarchy, round trip through a BVH parser's forward kinematics, left hands."""

import numpy as np
import pytest
from click.testing import CliRunner
from render_fixtures import make_output

from handtrack.cli import main
from handtrack.errors import InputError
from handtrack.io.hand_file import default_hand
from handtrack.io.joints import read_joints
from handtrack.model.hand import JOINT_INDEX, JOINT_NAMES
from handtrack.model.hand_model import HandModel
from handtrack.render.bvh import (
    bvh_forward_kinematics,
    bvh_hand_joints,
    bvh_skeleton,
    bvh_text,
    pose_to_channels,
    read_bvh,
    write_bvh,
)

SMALL = """HIERARCHY
ROOT a
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT b
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
0 0 0 0 0 0 0 0 0
100 0 0 90 0 0 0 0 90
"""


def test_forward_kinematics_of_a_hand_written_file(tmp_path):
    p = tmp_path / "small.bvh"
    p.write_text(SMALL)
    b = read_bvh(p)
    assert b.names == ["a", "b", "b_end"] and b.parents.tolist() == [-1, 0, 1]
    assert b.frame_time == pytest.approx(0.04) and b.n_frames == 2
    names, pos = bvh_forward_kinematics(b)
    # frame 0: offsets only
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [11, 2, 3], [11, 7, 3]], atol=1e-12)
    # frame 1: root at (101, 2, 3) turned 90 deg about z: x -> y, y -> -x;
    # then b turns 90 deg about its y: its end's (0, 5, 0) is unchanged by it
    np.testing.assert_allclose(pos[1], [[101, 2, 3], [101, 12, 3], [96, 12, 3]], atol=1e-9)


def _random_poses(model, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = model.lower.copy(), model.upper.copy()
    lo[:3], hi[:3] = (-150, -150, 250), (150, 150, 600)
    lo[3:6], hi[3:6] = -2.5, 2.5
    return rng.uniform(lo, hi, size=(n, model.n_params))


def _hand(side, cup):
    from handtrack.model.hand import HandMeasurements

    h = default_hand(side)
    extra = {"palm_cup_ring": 0.1, "palm_cup_little": 0.2} if cup else {}
    return HandMeasurements(h.rest_joints, h.segment_radius, h.palm_thickness, h.side,
                            extra=extra)


@pytest.mark.parametrize("cup", [False, True])
@pytest.mark.parametrize("side", ["right", "left"])
def test_round_trip_reproduces_the_model_joints(tmp_path, side, cup):
    # a palm that cups: ring_cmc and little_cmc joints carry the metacarpals' turn
    model = HandModel.full(_hand(side, cup))
    names = bvh_skeleton(model)[0]
    assert ("little_cmc" in names and "ring_cmc" in names) == cup
    A = _random_poses(model, 12, seed=1 if side == "right" else 2)
    A[0, 3:6] = [0.0, np.pi / 2, 0.0]          # gimbal lock of ZXY at the root
    A[4] = np.nan                              # a frame not fitted: holds frame 3
    path = write_bvh(tmp_path / "hand.bvh", model, A, 1 / 30)
    b = read_bvh(path)
    J = bvh_hand_joints(b)
    assert J.shape == (12, 21, 3)
    want = np.array([model.joints(A[k if k != 4 else 3]) for k in range(12)])
    assert np.abs(J - want).max() < 0.1   # the bar; in practice ~1e-5 mm
    assert np.abs(J - want).max() < 1e-3


def test_left_hand_offsets_are_mirrored():
    right = HandModel.full(default_hand("right"))
    left = HandModel.full(default_hand("left"))
    names, parents, off_r, ends_r = bvh_skeleton(right)
    _, _, off_l, ends_l = bvh_skeleton(left)
    assert names[0] == "wrist" and names[1] == "thumb_cmc"
    rest = left.arch.joint_rest
    k = names.index("thumb_cmc")
    np.testing.assert_allclose(off_l[k], rest[JOINT_INDEX["thumb_cmc"]] * [1, 1, -1])
    np.testing.assert_allclose(off_r[k], right.arch.joint_rest[JOINT_INDEX["thumb_cmc"]])
    # the fingertips are the end sites of the last joints
    assert sorted(t for t, _ in ends_l.values()) == sorted(
        n for n in JOINT_NAMES if n.endswith("_tip"))


def test_zero_pose_of_a_right_hand_has_no_rotation():
    model = HandModel.full(default_hand())
    ch = pose_to_channels(model, model.zero_pose(translation=(5.0, 6.0, 7.0)))
    np.testing.assert_allclose(ch[:3], [5, 6, 7])
    np.testing.assert_allclose(ch[3:], 0.0, atol=1e-9)


def test_hierarchy_uses_the_shared_names():
    model = HandModel.full(default_hand())
    text = bvh_text(model, model.zero_pose()[None], 0.04)
    joints = [ln.split()[1] for ln in text.splitlines() if ln.strip().split()[0] in
              ("ROOT", "JOINT")]
    expect = [n for n in JOINT_NAMES if not n.endswith("_tip")]
    assert sorted(joints) == sorted(expect) and joints[0] == "wrist"
    assert text.count("End Site") == 5
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" in text
    assert text.count("CHANNELS 3 Zrotation Xrotation Yrotation") == 15


def test_no_fitted_frame_is_an_error():
    model = HandModel.full(default_hand())
    with pytest.raises(ValueError):
        bvh_text(model, np.full((3, 26), np.nan), 0.04)


@pytest.mark.parametrize("bad, where", [
    (SMALL.replace("100 0 0 90 0 0 0 0 90", "100 0 0 90 0 0 0 0"), "line 20"),
    (SMALL.replace("Frames: 2", "Frames: 3"), "MOTION"),
    (SMALL.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), "line 9"),
    (SMALL.replace("HIERARCHY", "HIERARCH"), "line 1"),
])
def test_bad_bvh_names_the_line(tmp_path, bad, where):
    p = tmp_path / "bad.bvh"
    p.write_text(bad)
    with pytest.raises(InputError) as e:
        read_bvh(p)
    assert where in str(e.value) and str(p) in str(e.value)


@pytest.mark.parametrize("side", ["right", "left"])
def test_cli_export_matches_joints_csv(tmp_path, side):
    d = make_output(tmp_path, frames=4, side=side, unfitted=(2,), images=False, clouds=False)
    bvh = tmp_path / "motion.bvh"
    r = CliRunner().invoke(main, ["export", str(d["out"]), "--bvh", str(bvh)])
    assert r.exit_code == 0, r.output
    b = read_bvh(bvh)
    assert b.n_frames == 4
    assert b.frame_time == pytest.approx(1 / 25.0)   # the sequence's fps via summary.json
    J = bvh_hand_joints(b)
    frames, tracked, _ = read_joints(d["out"] / "joints.csv")
    fitted = np.all(np.isfinite(tracked), axis=(1, 2))
    assert fitted.tolist() == [True, True, False, True]
    assert np.abs(J[fitted] - tracked[fitted]).max() < 0.1
    np.testing.assert_allclose(J[2], tracked[1], atol=0.1)  # held pose


def test_cli_export_bad_output_folder(tmp_path):
    r = CliRunner().invoke(main, ["export", str(tmp_path / "nope"), "--bvh",
                                  str(tmp_path / "x.bvh")])
    assert r.exit_code == 2
    assert "handtrack: error:" in r.output and "nope" in r.output
