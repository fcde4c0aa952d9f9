"""synthesize() and 'handtrack synth': the files of a sequence, as formats.md says."""

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from handtrack.cli import main
from handtrack.cloud.ply import read_cloud
from handtrack.errors import InputError
from handtrack.io.hand_file import default_hand, read_hand, write_hand
from handtrack.io.joints import read_joints
from handtrack.io.sequence import read_sequence
from handtrack.model.hand import JOINT_INDEX
from handtrack.model.hand_model import HandModel
from handtrack.synth.synthesize import Synthesizer, synthesize

ARGS = dict(motion="wave", frames=3, seed=2, images=True, clouds=True, n_cameras=2,
            image_size=(96, 72), cloud_size=(64, 48))


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "SEQ"
    synthesize(out, **ARGS)
    return out


def test_sequence_yaml_reads_back(seq):
    s = read_sequence(seq)
    ref = Synthesizer(**ARGS)
    assert s.frames == 3 and s.fps == 30 and s.side == "right"
    assert list(s.cameras) == ["cam0", "cam1"]
    for name, cam in s.cameras.items():
        want = next(c for c in ref.cameras if c.name == name)
        np.testing.assert_allclose(cam.K, want.K)
        np.testing.assert_allclose(cam.R, want.R)
        np.testing.assert_allclose(cam.T, want.T)
        np.testing.assert_allclose(cam.dist, want.dist)
        assert cam.image_size == (96, 72) and cam.bayer == "RGGB"
    np.testing.assert_allclose(s.viewpoint.position, ref.sensor.position)
    np.testing.assert_allclose(s.viewpoint.direction, ref.sensor.direction)
    assert s.has_images and s.has_clouds
    assert s.extra["synthetic"]["motion"] == "wave"
    # the rig: baseline 80 mm, verging on the hand 450 mm away
    c0, c1 = (c.center for c in s.cameras.values())
    assert abs(np.linalg.norm(c1 - c0) - 80.0) < 1e-6
    for cam in s.cameras.values():
        fwd = cam.R[2]
        target = np.array([0.0, 0.0, 450.0])
        to_t = (target - cam.center) / np.linalg.norm(target - cam.center)
        assert fwd @ to_t > 0.9999


def test_ground_truth_and_hand(seq):
    frames, joints, _ = read_joints(seq / "ground_truth.csv")
    ref = Synthesizer(**ARGS)
    np.testing.assert_array_equal(frames, [0, 1, 2])
    want = np.array([ref.model.joints(p) for p in ref.poses])
    np.testing.assert_allclose(joints, want, atol=1e-5)
    h = read_hand(seq / "hand.yaml")
    np.testing.assert_array_equal(h.rest_joints, default_hand().rest_joints)


def test_raw_images_are_the_bayer_mosaic_of_the_rendered_colours(seq):
    """R sites hold the red of the colour image, G sites green, B sites blue."""
    ref = list(Synthesizer(**ARGS))  # the same stream of noise: the same images
    for fr in ref:
        for cam in ("cam0", "cam1"):
            raw = cv2.imread(str(seq / cam / f"{fr.index:06d}.png"), cv2.IMREAD_UNCHANGED)
            rgb = fr.images[cam]
            assert raw.dtype == np.uint8 and raw.shape == rgb.shape[:2]
            np.testing.assert_array_equal(raw[0::2, 0::2], rgb[0::2, 0::2, 0])  # R
            np.testing.assert_array_equal(raw[0::2, 1::2], rgb[0::2, 1::2, 1])  # G
            np.testing.assert_array_equal(raw[1::2, 0::2], rgb[1::2, 0::2, 1])  # G
            np.testing.assert_array_equal(raw[1::2, 1::2], rgb[1::2, 1::2, 2])  # B
            mask = cv2.imread(str(seq / "masks" / cam / f"{fr.index:06d}.png"),
                              cv2.IMREAD_UNCHANGED)
            np.testing.assert_array_equal(mask > 0, fr.masks[cam])
            assert set(np.unique(mask)) <= {0, 255} and mask.any()
        pts, col = read_cloud(seq / "clouds" / f"{fr.index:06d}.ply")
        np.testing.assert_allclose(pts, fr.cloud[0], atol=1e-4)  # float32 in the file
        np.testing.assert_array_equal(col, fr.cloud[1])


def test_another_hand_and_three_cameras(tmp_path):
    big = default_hand().scaled(1.1)
    write_hand(big, tmp_path / "big.yaml")
    out = synthesize(tmp_path / "S", "open_close", frames=2, seed=0, images=True,
                     hand=tmp_path / "big.yaml", n_cameras=3, image_size=(64, 48), masks=False)
    s = read_sequence(out)
    assert list(s.cameras) == ["cam0", "cam1", "cam2"]
    assert not (out / "masks").exists() and not (out / "clouds").exists()
    np.testing.assert_allclose(read_hand(out / "hand.yaml").rest_joints, big.rest_joints)
    _, joints, _ = read_joints(out / "ground_truth.csv")
    # the palm is rigid: wrist to middle MCP is the big hand's length
    L = np.linalg.norm(joints[0, JOINT_INDEX["middle_mcp"]] - joints[0, 0])
    assert L == pytest.approx(1.1 * np.linalg.norm(default_hand().joint("middle_mcp")),
                              abs=1e-4)
    # and every joint is the big hand's forward kinematics of the motion
    model = HandModel.full(big)
    poses = Synthesizer("open_close", 2, 0, hand=big, image_size=(64, 48)).poses
    np.testing.assert_allclose(joints, [model.joints(p) for p in poses], atol=1e-5)


def test_bad_arguments(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        synthesize(tmp_path / "file", "wave", frames=1, image_size=(32, 24))
    with pytest.raises(InputError, match="hand.yaml|no such|not found"):
        synthesize(tmp_path / "S", "wave", frames=1, hand=tmp_path / "none.yaml")
    with pytest.raises(ValueError, match="unknown motion"):
        synthesize(tmp_path / "S", "juggle", frames=1)
    with pytest.raises(ValueError, match="n_cameras"):
        synthesize(tmp_path / "S", "wave", frames=1, n_cameras=4)


def test_cli(tmp_path):
    r = CliRunner().invoke(main, ["synth", "--out", str(tmp_path / "S"), "--motion", "pinch",
                                  "--frames", "2", "--size", "64x48", "--clouds"])
    assert r.exit_code == 0, r.output
    assert "pinch, 2 frames" in r.output
    s = read_sequence(tmp_path / "S")
    assert s.frames == 2 and not s.cameras and s.has_clouds  # clouds only: no cameras
    assert not s.viewpoint.is_default()
    r = CliRunner().invoke(main, ["synth", "--out", str(tmp_path / "T"), "--size", "big"])
    assert r.exit_code == 2 and "handtrack: error: --size" in r.output
    r = CliRunner().invoke(main, ["synth", "--out", str(tmp_path / "T"), "--hand",
                                  str(tmp_path / "nope.yaml")])
    assert r.exit_code == 2 and "handtrack: error:" in r.output
    assert "Traceback" not in r.output
