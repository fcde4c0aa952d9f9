"""sequence.yaml: round trip, defaults, helpers, and one test per kind of bad field."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from handtrack.camera.camera import Camera
from handtrack.errors import InputError
from handtrack.io.sequence import (
    Sequence,
    Viewpoint,
    default_stereo_pairs,
    read_sequence,
    write_sequence,
)


def rotation(axis, angle):
    """Rodrigues' formula, independent of the code under test."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def camera(name, angle, t, bayer="RGGB"):
    return Camera(K=[[812.3456789, 0.25, 391.5], [0, 811.0987654, 290.25], [0, 0, 1]],
                  dist=[-0.2512345678, 0.1234567891, 1.5e-4, -2.25e-5, 1e-7],
                  R=rotation([0.2, 1.0, 0.1], angle), T=t, image_size=(780, 582),
                  bayer=bayer, name=name)


def good_dict():
    """A valid sequence.yaml as a dict (what a user would write)."""
    return {
        "format": "handtrack-sequence/1", "units": "mm", "fps": 30, "frames": 4,
        "side": "right",
        "cameras": {
            "cam0": {"image_size": [780, 582],
                     "K": [[800.0, 0.0, 390.0], [0, 800.0, 291.0], [0, 0, 1]],
                     "dist": [0.1, -0.2, 0.0, 0.0, 0.0],
                     "R": np.eye(3).tolist(), "T": [0, 0, 0], "bayer": "RGGB"},
            "cam1": {"image_size": [780, 582],
                     "K": [[800.0, 0.0, 390.0], [0, 800.0, 291.0], [0, 0, 1]],
                     "dist": [0.1, -0.2, 0.0, 0.0, 0.0],
                     "R": rotation([0, 1, 0], 0.2).tolist(), "T": [-120.0, 0, 5.0],
                     "bayer": None},
        },
    }


def write_yaml(folder, data):
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "sequence.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def assert_cameras_equal(a: Camera, b: Camera):
    assert a.name == b.name
    for attr in ("K", "dist", "R", "T"):
        np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
    assert a.image_size == b.image_size and a.bayer == b.bayer


# --- round trip ------------------------------------------------------------------------

def test_round_trip_every_field_exactly(tmp_path):
    cams = [camera("left", 0.0, [0, 0, 0]), camera("mid", 0.15, [-60.5, 0.1, 2.0], None),
            camera("right", 0.3, [-121.123456789, 0.5, 4.0], "GBRG")]
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "skin.yaml").write_text("x: 1\n")
    seq = Sequence(path="ignored", fps=29.97, frames=120, side="left", cameras=cams,
                   stereo_pairs=[("left", "right")], skin=tmp_path / "models" / "skin.yaml",
                   viewpoint=Viewpoint([1.5, -2.0, 3.25], [0, 0, 2.0]),
                   extra={"recorded_by": "lab A", "notes": {"light": "daylight"}})
    written = write_sequence(seq, tmp_path / "SEQ")
    assert written == tmp_path / "SEQ" / "sequence.yaml"
    got = read_sequence(tmp_path / "SEQ")
    assert got.path == tmp_path / "SEQ"
    assert (got.fps, got.frames, got.side) == (29.97, 120, "left")
    assert list(got.cameras) == ["left", "mid", "right"]
    for a, b in zip(cams, got.cameras.values(), strict=True):
        assert_cameras_equal(a, b)
    assert got.stereo_pairs == [("left", "right")]
    assert got.skin == (tmp_path / "models" / "skin.yaml").resolve()
    np.testing.assert_array_equal(got.viewpoint.position, [1.5, -2.0, 3.25])
    np.testing.assert_array_equal(got.viewpoint.direction, [0, 0, 1])  # normalised
    assert got.extra == {"recorded_by": "lab A", "notes": {"light": "daylight"}}
    # The skin is written relative to the new folder and still names the same file.
    assert yaml.safe_load(written.read_text())["skin"] == "../models/skin.yaml"
    # Written for any YAML 1.1 reader: plain PyYAML reads the same numbers.
    plain = yaml.safe_load(written.read_text())
    assert plain["cameras"]["left"]["dist"][4] == 1e-7


def test_write_from_fields_and_read_the_yaml_path(tmp_path):
    cams = {"cam0": camera("x", 0.0, [0, 0, 0]), "cam1": camera("y", 0.1, [-100, 0, 0])}
    p = write_sequence({"fps": 60, "frames": 0, "side": "right", "cameras": cams}, tmp_path)
    got = read_sequence(p)  # the file itself, not its folder
    assert got.path == tmp_path and got.frames == 0 and got.fps == 60.0
    assert [c.name for c in got.cameras.values()] == ["cam0", "cam1"]  # names from the keys
    assert got.stereo_pairs == [("cam0", "cam1")]
    assert "stereo_pairs" not in yaml.safe_load(p.read_text())  # the default is not written


def test_clouds_only_sequence_defaults(tmp_path):
    write_yaml(tmp_path, {"format": "handtrack-sequence/1", "units": "mm", "fps": 15,
                          "frames": 3, "side": "left"})
    seq = read_sequence(tmp_path)
    assert seq.cameras == {} and seq.stereo_pairs == [] and seq.skin is None
    np.testing.assert_array_equal(seq.viewpoint.position, [0, 0, 0])
    np.testing.assert_array_equal(seq.viewpoint.direction, [0, 0, 1])
    assert seq.extra == {}


def test_default_pairs_each_camera_with_the_next():
    assert default_stereo_pairs(["a", "b", "c"]) == [("a", "b"), ("b", "c")]
    assert default_stereo_pairs(["a"]) == []


def test_unknown_fields_are_kept_and_camera_extras_ignored(tmp_path):
    data = good_dict()
    data["operator"] = "Q"
    data["cameras"]["cam0"]["serial"] = 1234
    write_yaml(tmp_path, data)
    seq = read_sequence(tmp_path)
    assert seq.extra == {"operator": "Q"}
    write_sequence(seq, tmp_path / "copy")
    assert read_sequence(tmp_path / "copy").extra == {"operator": "Q"}


def test_exponent_without_dot_is_a_number(tmp_path):
    # PyYAML alone reads "1e-5" as a string; people write it for distortion terms.
    text = write_yaml(tmp_path, good_dict()).read_text().replace("- -0.2", "- 1e-5", 1)
    (tmp_path / "sequence.yaml").write_text(text)
    assert read_sequence(tmp_path).cameras["cam0"].dist[1] == 1e-5


def test_helpers(tmp_path):
    write_yaml(tmp_path, good_dict())
    seq = read_sequence(tmp_path)
    assert seq.image_path("cam1", 7) == tmp_path / "cam1" / "000007.png"
    assert seq.image_path(seq.cameras["cam0"], 12) == tmp_path / "cam0" / "000012.png"
    assert seq.cloud_path(3) == tmp_path / "clouds" / "000003.ply"
    assert not seq.has_images and not seq.has_clouds
    assert seq.ground_truth_path is None and seq.hand_path is None
    (tmp_path / "cam0").mkdir()
    seq.image_path("cam0", 0).write_bytes(b"")
    assert not seq.has_images  # cam1 has none yet
    (tmp_path / "cam1").mkdir()
    seq.image_path("cam1", 0).write_bytes(b"")
    assert seq.has_images
    (tmp_path / "clouds").mkdir()
    assert not seq.has_clouds
    seq.cloud_path(0).write_bytes(b"")
    assert seq.has_clouds
    (tmp_path / "ground_truth.csv").write_text("frame,joint,x,y,z\n")
    (tmp_path / "hand.yaml").write_text("")
    assert seq.ground_truth_path == tmp_path / "ground_truth.csv"
    assert seq.hand_path == tmp_path / "hand.yaml"


def test_read_hand_default_and_side_mismatch(tmp_path):
    from handtrack.io.hand_file import default_hand, write_hand

    data = good_dict()
    data["side"] = "left"
    write_yaml(tmp_path, data)
    seq = read_sequence(tmp_path)
    assert seq.read_hand().side == "left"  # the default hand, for this side
    write_hand(default_hand("right"), tmp_path / "hand.yaml")
    with pytest.raises(InputError) as e:
        seq.read_hand()
    assert e.value.field == "side" and e.value.path == str(tmp_path / "hand.yaml")


def test_write_refuses_an_invalid_sequence(tmp_path):
    bad = camera("cam0", 0.0, [0, 0, 0])
    bad.R = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="cameras.cam0.R"):
        write_sequence({"fps": 30, "frames": 1, "cameras": [bad]}, tmp_path)
    assert not (tmp_path / "sequence.yaml").exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left either


# --- bad files: one per kind -----------------------------------------------------------

def _set(path):
    """A mutation that sets data[path...] = value (None deletes)."""
    def mutate(value):
        def apply(d):
            *head, last = path
            for k in head:
                d = d[k]
            if value is _DELETE:
                del d[last]
            else:
                d[last] = value
        return apply
    return mutate


_DELETE = object()
K0 = ("cameras", "cam0", "K")

BAD = [
    # (mutation, field, fragment of the message)
    (_set(("format",))("handtrack-sequence/2"), "format", "format must be handtrack-sequence/1"),
    (_set(("format",))(_DELETE), "format", "missing"),
    (_set(("units",))("cm"), "units", "units must be mm"),
    (_set(("fps",))(0), "fps", "fps must be positive, got 0"),
    (_set(("fps",))("fast"), "fps", "fps must be a number"),
    (_set(("fps",))(float("nan")), "fps", "fps must be finite"),
    (_set(("frames",))(-1), "frames", "frames must be >= 0, got -1"),
    (_set(("frames",))(2.5), "frames", "frames must be an integer"),
    (_set(("side",))("both"), "side", "side must be one of right | left"),
    (_set(K0)([[800, 0, 390], [0, 800, 291]]), "cameras.cam0.K", "K must be 3x3, got 2x3"),
    (_set(K0)([[800, 0, 390], [0.5, 800, 291], [0, 0, 1]]), "cameras.cam0.K",
     "K[1][0] is 0.5, must be 0"),
    (_set(K0)([[800, 0, 390], [0, 800, 291], [0, 0, 2]]), "cameras.cam0.K",
     "K[2][2] is 2.0, must be 1"),
    (_set(K0)([[-800, 0, 390], [0, 800, 291], [0, 0, 1]]), "cameras.cam0.K",
     "fx = K[0][0] must be positive"),
    (_set(K0)([[800, 0, 390], [0, 0, 291], [0, 0, 1]]), "cameras.cam0.K",
     "fy = K[1][1] must be positive"),
    (_set(K0)([[800, 0, float("inf")], [0, 800, 291], [0, 0, 1]]), "cameras.cam0.K",
     "K[0][2] must be finite"),
    (_set(K0)(_DELETE), "cameras.cam0.K", "missing"),
    (_set(("cameras", "cam0", "dist"))([0, 0, 0, 0]), "cameras.cam0.dist",
     "dist must have 5 numbers, got 4"),
    (_set(("cameras", "cam0", "R"))((np.eye(3) * 1.001).tolist()), "cameras.cam0.R",
     "R must be orthonormal"),
    (_set(("cameras", "cam0", "R"))(np.diag([1.0, 1, -1]).tolist()), "cameras.cam0.R",
     "R must have det +1"),
    (_set(("cameras", "cam0", "T"))([0, 0]), "cameras.cam0.T", "T must have 3 numbers, got 2"),
    (_set(("cameras", "cam0", "T"))([0, "x", 0]), "cameras.cam0.T", "T[1] must be a number"),
    (_set(("cameras", "cam0", "image_size"))([780]), "cameras.cam0.image_size",
     "two positive integers"),
    (_set(("cameras", "cam0", "image_size"))([780, 0]), "cameras.cam0.image_size",
     "two positive integers"),
    (_set(("cameras", "cam0", "image_size"))([780.5, 582]), "cameras.cam0.image_size",
     "two positive integers"),
    (_set(("cameras", "cam0", "bayer"))("RGBG"), "cameras.cam0.bayer",
     "bayer must be one of RGGB | BGGR | GRBG | GBRG | null"),
    (_set(("stereo_pairs",))([["cam0", "cam9"]]), "stereo_pairs[0]",
     "unknown camera 'cam9' (cameras: cam0, cam1)"),
    (_set(("stereo_pairs",))([["cam0"]]), "stereo_pairs[0]", "each pair must be [camA, camB]"),
    (_set(("stereo_pairs",))([["cam0", "cam0"]]), "stereo_pairs[0]", "two different cameras"),
    (_set(("skin",))("nothere.yaml"), "skin", "skin file not found"),
    (_set(("viewpoint",))({"direction": [0, 0, 0]}), "viewpoint.direction",
     "must not be [0, 0, 0]"),
    (_set(("viewpoint",))({"position": [0, 0]}), "viewpoint.position",
     "position must have 3 numbers"),
    (_set(("cameras",))({"clouds": good_dict()["cameras"]["cam0"]}), "cameras.clouds",
     "must be a folder name"),
]


@pytest.mark.parametrize("mutate, field, fragment", BAD,
                         ids=[f"{f}:{m[:24]}" for _, f, m in BAD])
def test_bad_field_names_file_and_field(tmp_path, mutate, field, fragment):
    data = copy.deepcopy(good_dict())
    mutate(data)
    p = write_yaml(tmp_path, data)
    with pytest.raises(InputError) as e:
        read_sequence(tmp_path)
    err = e.value
    assert err.path == str(p) and err.field == field
    assert fragment in err.detail
    assert str(err) == f"{p}: {field}: {err.detail}" and "\n" not in str(err)


def test_message_form_of_the_spec(tmp_path):
    data = good_dict()
    data["cameras"]["cam0"]["K"] = [[800, 0, 390], [0, 800, 291]]
    write_yaml(tmp_path / "SEQ", data)
    with pytest.raises(InputError) as e:
        read_sequence(tmp_path / "SEQ")
    assert str(e.value) == f"{tmp_path}/SEQ/sequence.yaml: cameras.cam0.K: K must be 3x3, got 2x3"


@pytest.mark.parametrize("text, fragment", [
    ("format: [unclosed\n", "not valid YAML"),
    ("- a\n- b\n", "expected a YAML mapping"),
    ("", "got an empty file"),
])
def test_not_a_yaml_mapping(tmp_path, text, fragment):
    (tmp_path / "sequence.yaml").write_text(text)
    with pytest.raises(InputError, match=fragment) as e:
        read_sequence(tmp_path)
    assert e.value.path == str(tmp_path / "sequence.yaml")


def test_missing_sequence_yaml_and_missing_folder(tmp_path):
    with pytest.raises(InputError, match="no sequence.yaml in this folder") as e:
        read_sequence(tmp_path)
    assert e.value.path == str(tmp_path)
    with pytest.raises(InputError, match="no such file or folder"):
        read_sequence(tmp_path / "nope")


def test_odd_camera_names_round_trip(tmp_path):
    # Names YAML would read as a number, or that break a flow list unquoted.
    names = ["0", "a,b", "x:y", "[c]"]
    cams = [camera(n, 0.05 * i, [-50.0 * i, 0, 0]) for i, n in enumerate(names)]
    write_sequence({"fps": 30, "frames": 1, "cameras": cams,
                    "stereo_pairs": [("x:y", "a,b"), ("[c]", "0")]}, tmp_path)
    got = read_sequence(tmp_path)
    assert list(got.cameras) == names
    assert got.stereo_pairs == [("x:y", "a,b"), ("[c]", "0")]
