"""hand.yaml: the shipped default, round trip, and one test per kind of bad field."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from handtrack.errors import InputError
from handtrack.io.hand_file import default_hand, read_hand, write_hand
from handtrack.model.hand import JOINT_NAMES, SEGMENT_NAMES, HandMeasurements


def test_default_hand_is_the_shipped_file():
    from importlib import resources

    raw = yaml.safe_load((resources.files("handtrack") / "data" / "default_hand.yaml")
                         .read_text())
    hand = default_hand()
    assert hand.side == "right" and hand.palm_thickness == raw["palm_thickness"]
    for i, name in enumerate(JOINT_NAMES):
        np.testing.assert_array_equal(hand.rest_joints[i], raw["rest_joints"][name])
    assert hand.segment_radius == raw["segment_radius"]
    assert default_hand("left").side == "left"
    with pytest.raises(ValueError):
        default_hand("middle")


def test_round_trip_exact_with_extra_fields(tmp_path):
    rng = np.random.default_rng(3)
    joints = rng.normal(scale=60.0, size=(21, 3))
    joints[0] = 0.0
    radii = {n: float(r) for n, r in zip(SEGMENT_NAMES, rng.uniform(5, 12, 15), strict=True)}
    hand = HandMeasurements(rest_joints=joints, segment_radius=radii,
                            palm_thickness=np.float32(27.5), side="left",
                            extra={"subject": "S07", "scale_from": [1, 2]})
    p = write_hand(hand, tmp_path / "sub" / "hand.yaml")
    got = read_hand(p)
    np.testing.assert_array_equal(got.rest_joints, joints)
    assert got.segment_radius == radii and list(got.segment_radius) == list(SEGMENT_NAMES)
    assert got.palm_thickness == 27.5 and got.side == "left"
    assert got.extra == {"subject": "S07", "scale_from": [1, 2]}


def test_write_refuses_a_bad_hand_and_writes_nothing(tmp_path):
    hand = default_hand()
    hand.segment_radius["index_pip"] = -1.0
    with pytest.raises(ValueError, match="segment_radius.index_pip"):
        write_hand(hand, tmp_path / "hand.yaml")
    assert list(tmp_path.iterdir()) == []


BAD = [
    (lambda d: d.update(format="handtrack-hand/0"), "format", "format must be handtrack-hand/1"),
    (lambda d: d.update(units="inch"), "units", "units must be mm"),
    (lambda d: d.update(side="up"), "side", "side must be one of right | left"),
    (lambda d: d.pop("side"), "side", "missing"),
    (lambda d: d["rest_joints"].pop("index_tip"), "rest_joints.index_tip",
     "joint index_tip missing"),
    (lambda d: d["rest_joints"].update(pinky_tip=[1, 2, 3]), "rest_joints.pinky_tip",
     "unknown joint 'pinky_tip'"),
    (lambda d: d["rest_joints"].update(thumb_ip=[1, 2]), "rest_joints.thumb_ip",
     "thumb_ip must have 3 numbers, got 2"),
    (lambda d: d["rest_joints"].update(thumb_ip=[1, float("nan"), 2]), "rest_joints.thumb_ip",
     "thumb_ip[1] must be finite"),
    (lambda d: d["rest_joints"].update(thumb_ip="here"), "rest_joints.thumb_ip",
     "must be a list of 3 numbers"),
    (lambda d: d["rest_joints"].update(wrist=[1.0, 0, 0]), "rest_joints.wrist",
     "the wrist must be at the origin"),
    (lambda d: d.update(rest_joints=[1, 2]), "rest_joints", "rest_joints must be a mapping"),
    (lambda d: d["segment_radius"].pop("ring_dip"), "segment_radius.ring_dip",
     "segment ring_dip missing"),
    (lambda d: d["segment_radius"].update(ring_dip=0), "segment_radius.ring_dip",
     "ring_dip must be positive, got 0"),
    (lambda d: d["segment_radius"].update(ring_dip=-2.0), "segment_radius.ring_dip",
     "must be positive"),
    (lambda d: d["segment_radius"].update(ring_tip=5.0), "segment_radius.ring_tip",
     "unknown segment 'ring_tip'"),
    (lambda d: d.update(palm_thickness=0.0), "palm_thickness", "palm_thickness must be positive"),
    (lambda d: d.pop("palm_thickness"), "palm_thickness", "missing"),
]


@pytest.mark.parametrize("mutate, field, fragment", BAD, ids=[f for _, f, _ in BAD])
def test_bad_field(tmp_path, mutate, field, fragment):
    data = copy.deepcopy(_default_dict())
    mutate(data)
    p = tmp_path / "hand.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(InputError) as e:
        read_hand(p)
    assert e.value.path == str(p) and e.value.field == field
    assert fragment in e.value.detail
    assert str(e.value).startswith(f"{p}: {field}: ")


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(InputError, match="file not found") as e:
        read_hand(tmp_path / "hand.yaml")
    assert e.value.path == str(tmp_path / "hand.yaml")
    (tmp_path / "hand.yaml").write_text("rest_joints: {wrist: [0, 0\n")
    with pytest.raises(InputError, match="not valid YAML"):
        read_hand(tmp_path / "hand.yaml")


def _default_dict():
    from importlib import resources

    return yaml.safe_load((resources.files("handtrack") / "data" / "default_hand.yaml")
                          .read_text())
