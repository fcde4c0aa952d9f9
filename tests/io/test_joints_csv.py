"""ground_truth.csv / joints.csv: round trip, layout, and one test per kind of bad file."""

from __future__ import annotations

import numpy as np
import pytest

from handtrack.errors import InputError
from handtrack.io.joints import format_mm, read_joints, write_joints
from handtrack.model.hand import JOINT_NAMES


def table(rng, frames):
    j = rng.normal(loc=[0, -40, 400], scale=80.0, size=(len(frames), 21, 3))
    return np.asarray(frames), j


def test_round_trip_nan_frame_and_confidence(tmp_path):
    rng = np.random.default_rng(0)
    frames, joints = table(rng, [0, 2, 5, 6])
    joints[1] = np.nan                 # a frame the tracker could not fit
    joints[3, 4, 1] = np.nan           # one joint: any NaN empties its row
    conf = rng.uniform(0, 1, size=(4, 21))
    conf[1] = np.nan
    p = write_joints(tmp_path / "out" / "joints.csv", frames, joints,
                     extra={"confidence": conf})
    f2, j2, extra = read_joints(p)
    np.testing.assert_array_equal(f2, frames)
    assert f2.dtype.kind == "i"
    expect = joints.copy()
    expect[3, 4] = np.nan
    np.testing.assert_array_equal(np.isnan(j2), np.isnan(expect))
    ok = ~np.isnan(expect)
    assert np.abs(j2[ok] - expect[ok]).max() <= 1e-6
    assert list(extra) == ["confidence"]
    np.testing.assert_array_equal(extra["confidence"], conf)  # extras are exact


def test_layout_of_the_spec(tmp_path):
    frames = np.array([3])
    joints = np.zeros((1, 21, 3))
    joints[0, 0] = [12.5, -40.1, 402.3]
    joints[0, 1] = np.nan
    p = write_joints(tmp_path / "j.csv", frames, joints, extra={"confidence": np.ones((1, 21))})
    lines = p.read_text().splitlines()
    assert lines[0] == "frame,joint,x,y,z,confidence"
    assert lines[1] == "3,wrist,12.5,-40.1,402.3,1.0"
    assert lines[2] == "3,thumb_cmc,,,,1.0"
    assert [ln.split(",")[1] for ln in lines[1:]] == list(JOINT_NAMES)
    assert len(lines) == 22


def test_reads_a_hand_written_ground_truth_in_any_row_order(tmp_path):
    rows = [f"0,{n},{i},{-i},{400 + i}" for i, n in enumerate(JOINT_NAMES)]
    rows = rows[::-1] + [f"1,{n},,," for n in JOINT_NAMES]
    p = tmp_path / "ground_truth.csv"
    p.write_text("frame,joint,x,y,z\r\n" + "\r\n".join(rows) + "\r\n")
    frames, joints, extra = read_joints(p)
    np.testing.assert_array_equal(frames, [0, 1])
    np.testing.assert_array_equal(joints[0, :, 0], np.arange(21))
    np.testing.assert_array_equal(joints[0, :, 2], 400 + np.arange(21))
    assert np.isnan(joints[1]).all() and extra == {}


def test_empty_table_round_trip(tmp_path):
    p = write_joints(tmp_path / "j.csv", np.zeros(0, int), np.zeros((0, 21, 3)))
    frames, joints, extra = read_joints(p)
    assert frames.shape == (0,) and joints.shape == (0, 21, 3) and extra == {}


@pytest.mark.parametrize("x, text", [(0.0, "0"), (-0.0000001, "0"), (1.5, "1.5"),
                                     (100.0, "100"), (-2.0000004, "-2"),
                                     (1 / 3, "0.333333"), (np.nan, "")])
def test_format_mm(x, text):
    assert format_mm(x) == text


def test_writer_refuses_bad_arrays(tmp_path):
    with pytest.raises(ValueError, match="shape"):
        write_joints(tmp_path / "j.csv", [0], np.zeros((1, 20, 3)))
    with pytest.raises(ValueError, match="distinct"):
        write_joints(tmp_path / "j.csv", [1, 1], np.zeros((2, 21, 3)))
    with pytest.raises(ValueError, match="not allowed"):
        write_joints(tmp_path / "j.csv", [0], np.zeros((1, 21, 3)), extra={"x": np.zeros((1, 21))})
    assert not (tmp_path / "j.csv").exists()


def good_lines(frames=(0, 1)):
    return ["frame,joint,x,y,z"] + [f"{f},{n},1.0,2.0,3.0" for f in frames for n in JOINT_NAMES]


def _replace(line_no, new):
    def f(lines):
        lines[line_no - 1] = new
    return f


BAD = [
    # (mutation of the lines, field, fragment)
    (_replace(1, "frame,joint,x,y"), "line 1", "header must start with frame,joint,x,y,z"),
    (_replace(1, "frame,name,x,y,z"), "line 1", "header must start with frame,joint,x,y,z"),
    (_replace(5, "0,pinky_tip,1,2,3"), "line 5", "unknown joint 'pinky_tip'"),
    (_replace(5, "0,wrist,1,2,3"), "line 5", "a second row for frame 0, joint wrist (first at "
     "line 2)"),
    (_replace(5, "0,thumb_tip,1,abc,3"), "line 5", "y must be a finite number"),
    (_replace(5, "0,thumb_tip,1,,3"), "line 5", "y must be a finite number, or x, y, z all"),
    (_replace(5, "0,thumb_tip,1,2,inf"), "line 5", "z must be a finite number"),
    (_replace(5, "x,thumb_tip,1,2,3"), "line 5", "frame must be an integer >= 0, got 'x'"),
    (_replace(5, "-1,thumb_tip,1,2,3"), "line 5", "frame must be an integer >= 0"),
    (_replace(5, "0,thumb_tip,1,2"), "line 5", "4 values, the header has 5 columns"),
    (lambda lines: lines.pop(22 + JOINT_NAMES.index("index_dip")), "frame 1",
     "frame 1 has no row for joint index_dip"),
]


@pytest.mark.parametrize("mutate, field, fragment", BAD, ids=[m[:30] for *_, m in BAD])
def test_bad_table(tmp_path, mutate, field, fragment):
    lines = good_lines()
    mutate(lines)
    p = tmp_path / "ground_truth.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as e:
        read_joints(p)
    assert e.value.path == str(p) and e.value.field == field
    assert fragment in e.value.detail
    assert str(e.value).startswith(f"{p}: {field}: ")


def test_bad_extra_column(tmp_path):
    lines = [ln + (",confidence" if i == 0 else ",0.5") for i, ln in enumerate(good_lines((0,)))]
    lines[3] = lines[3].rsplit(",", 1)[0] + ",high"
    p = tmp_path / "joints.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="confidence must be a number or empty, got 'high'") as e:
        read_joints(p)
    assert e.value.field == "line 4"


def test_empty_and_missing_files(tmp_path):
    p = tmp_path / "ground_truth.csv"
    p.write_text("")
    with pytest.raises(InputError, match="empty file") as e:
        read_joints(p)
    assert e.value.path == str(p)
    with pytest.raises(InputError, match="file not found"):
        read_joints(tmp_path / "nope.csv")
