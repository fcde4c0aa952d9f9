"""Depth-image folders: back-projection against the synthesiser's clouds, and the same
joints as ``handtrack track`` on those clouds."""

import shutil

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from handtrack.cli import main
from handtrack.cloud.ply import read_cloud
from handtrack.errors import InputError
from handtrack.io.joints import read_joints
from handtrack.pipeline.source_depth import DepthFolderSource
from handtrack.synth.synthesize import synthesize

FRAMES = 3


@pytest.fixture(scope="module")
def depth_seq(tmp_path_factory):
    """A synthetic depth camera's frames as clouds and as a depth folder (1 mm units)."""
    out = tmp_path_factory.mktemp("depthseq") / "seq"
    synthesize(out, "open_close", frames=FRAMES, seed=0, images=False, clouds=True,
               depth_images=True)
    return out


def test_depth_folder_points_are_the_clouds_to_the_depth_unit(depth_seq):
    src = DepthFolderSource(depth_seq)
    assert src.camera.depth_scale_mm == 1.0
    n = 0
    for fr in src:
        P, C = read_cloud(depth_seq / "clouds" / f"{fr.index:06d}.ply")
        # same pixels, same order: each point moved along its ray by the depth's rounding
        assert fr.points.shape == P.shape
        d = np.linalg.norm(fr.points - P, axis=1)
        # |dz| <= 0.5 mm, seen along each point's ray: |ray| / z times that
        X = P @ src.camera.R.T + src.camera.T
        assert np.all(d <= 0.5 * np.linalg.norm(X, axis=1) / X[:, 2] + 1e-3)
        assert 0.2 < np.median(d) < 0.35          # uniform rounding, seen along the ray
        np.testing.assert_array_equal(fr.colours, C)
        n += 1
    assert n == FRAMES


def test_live_on_a_depth_folder_gives_the_joints_of_track_on_its_clouds(depth_seq, tmp_path):
    r = CliRunner()
    res = r.invoke(main, ["track", str(depth_seq), "--out", str(tmp_path / "track"),
                          "--source", "clouds"])
    assert res.exit_code == 0, res.output
    res = r.invoke(main, ["live", "--depth", str(depth_seq), "--every-frame",
                          "--out", str(tmp_path / "live")])
    assert res.exit_code == 0, res.output
    assert f"tracked {FRAMES} of {FRAMES} frames delivered (0 dropped)" in res.output
    for name in ("joints.csv", "poses.csv", "summary.json", "hand.yaml"):
        assert (tmp_path / "live" / name).is_file()
    fa, a, _ = read_joints(tmp_path / "live" / "joints.csv")
    fb, b, _ = read_joints(tmp_path / "track" / "joints.csv")
    _, truth, _ = read_joints(depth_seq / "ground_truth.csv")
    np.testing.assert_array_equal(fa, fb)
    d = np.linalg.norm(a - b, axis=2)
    # the fit moves by about a millimetre for depths rounded to the millimetre
    # (measured 0.47 mm mean, 2.81 max; 0.94 and 2.05 with E2's points drawn at random)
    assert d.mean() < 0.8 and d.max() < 3.2
    err_a = np.linalg.norm(a - truth, axis=2).mean()
    err_b = np.linalg.norm(b - truth, axis=2).mean()
    # (0.25 mm apart with d3 and the flat thumb; 0.62 with the Sampson distance and the
    # pronated thumb, 2.74 vs 3.36 mm)
    assert abs(err_a - err_b) < 0.8


def test_a_depth_image_that_is_not_16_bit_is_named(depth_seq, tmp_path):
    seq = tmp_path / "bad"
    shutil.copytree(depth_seq, seq)
    bad = seq / "depth" / "000001.png"
    cv2.imwrite(str(bad), np.zeros((240, 320), np.uint8))
    frames = iter(DepthFolderSource(seq))
    next(frames)
    with pytest.raises(InputError, match=r"000001\.png: must be a 16-bit one-channel PNG"):
        next(frames)


def test_a_depth_image_of_the_wrong_size_is_named(depth_seq, tmp_path):
    seq = tmp_path / "small"
    shutil.copytree(depth_seq, seq)
    cv2.imwrite(str(seq / "depth" / "000000.png"), np.zeros((10, 20), np.uint16))
    with pytest.raises(InputError, match=r"000000\.png: is 20x10 but the depth camera is 320x240"):
        next(iter(DepthFolderSource(seq)))


def test_a_sequence_without_depth_camera_block_is_refused(depth_seq, tmp_path):
    seq = tmp_path / "noblock"
    shutil.copytree(depth_seq, seq)
    text = (seq / "sequence.yaml").read_text()
    (seq / "sequence.yaml").write_text(text.split("depth_camera:")[0])
    with pytest.raises(InputError, match="depth_camera: has no depth_camera block"):
        DepthFolderSource(seq)
    r = CliRunner().invoke(main, ["live", "--depth", str(seq), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "depth_camera" in r.output


def test_a_missing_depth_image_is_a_dropped_frame(depth_seq, tmp_path):
    seq = tmp_path / "hole"
    shutil.copytree(depth_seq, seq)
    (seq / "depth" / "000002.png").unlink()
    frames = list(DepthFolderSource(seq))
    assert [f.index for f in frames] == list(range(FRAMES))
    assert frames[2].points is None and frames[1].points is not None


def test_synth_writes_a_depth_folder_alone(tmp_path):
    seq = tmp_path / "d"
    res = CliRunner().invoke(main, ["synth", "--out", str(seq), "--frames", "1",
                                    "--depth-images"])
    assert res.exit_code == 0, res.output
    assert "depth images" in res.output
    assert not (seq / "clouds").exists() and not (seq / "cam0").exists()
    depth = cv2.imread(str(seq / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and depth.shape == (240, 320)
    src = DepthFolderSource(seq)
    assert src.frames == 1 and src.camera.depth_scale_mm == 1.0
    # the synthetic hand is 350-550 mm away, the wall behind it
    z = depth[depth > 0]
    assert 300 < np.percentile(z, 5) < 500
    fr = next(iter(src))
    assert fr.colours is not None and len(fr.points) == np.count_nonzero(depth)
