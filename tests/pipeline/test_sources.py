"""Every kind of source gives the joints ``handtrack track`` gives on the same data."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import FRAMES

import handtrack as ht
from handtrack.errors import InputError
from handtrack.io.joints import read_joints
from handtrack.io.opencv_yaml import cameras_to_yaml_dict
from handtrack.io.sequence import read_sequence
from handtrack.pipeline import CloudSource, RigSource, SequenceSource
from handtrack.pipeline.sources import stereo_views
from handtrack.stereo.sequence import read_image


def _joints(results) -> np.ndarray:
    return np.array([r.joints for r in results])


def _images(seq, f) -> tuple:
    return tuple(read_image(seq.image_path(c, f), c.bayer) for c in seq.cameras.values())


def test_sequence_images_rig_arrays_and_their_clouds_give_the_same_joints(tiny_seq,
                                                                           tracked_images):
    frames, tracked, _ = read_joints(tracked_images / "joints.csv")
    assert list(frames) == list(range(FRAMES))
    hand = tiny_seq / "hand.yaml"
    from_seq = list(ht.track(tiny_seq, kind="images", hand=hand))
    assert [r.detail for r in from_seq][3] == "dropped"   # cam1 has no frame 3
    assert np.isnan(tracked[3]).all() and np.isfinite(tracked[[0, 1, 2, 4]]).all()
    # the CSV keeps 6 decimals
    np.testing.assert_allclose(_joints(from_seq), tracked, rtol=0, atol=1e-6)

    seq = read_sequence(tiny_seq)
    arrays = [_images(seq, f) for f in range(FRAMES)]
    from_rig = list(ht.track(RigSource(tiny_seq, frames=arrays), hand=hand))
    np.testing.assert_array_equal(_joints(from_rig), _joints(from_seq))

    rig = RigSource(tiny_seq / "sequence.yaml")
    for imgs in arrays:                                      # a camera pushing dicts
        rig.push(dict(zip(seq.cameras, imgs, strict=True)))
    rig.close()
    np.testing.assert_array_equal(_joints(ht.track(rig, hand=hand)), _joints(from_seq))

    # the whole views' clouds (the default reconstructs only the predicted region)
    full = list(ht.track(tiny_seq, kind="images", hand=hand, full_frame=True))
    clouds = [None if r.input.points is None else (r.input.points, r.input.colours)
              for r in full]
    assert clouds[3] is None and len(clouds[0][0]) > 1000
    # with the rig's views: visibility is judged from both cameras of the pair
    from_clouds = ht.track(CloudSource(clouds, viewpoint=seq.cameras["cam0"].center,
                                       viewpoints=stereo_views(seq.cameras, seq.stereo_pairs)),
                           hand=hand)
    np.testing.assert_array_equal(_joints(from_clouds), _joints(full))


def test_cloud_folder_and_an_iterable_of_its_clouds_give_the_same_joints(tiny_seq,
                                                                          tracked_clouds):
    _, tracked, _ = read_joints(tracked_clouds / "joints.csv")
    seq = read_sequence(tiny_seq)
    clouds = [ht.read_cloud(seq.cloud_path(f)) if seq.cloud_path(f).exists() else None
              for f in range(FRAMES)]
    results = list(ht.track(clouds, hand=tiny_seq / "hand.yaml",
                            viewpoint=seq.viewpoint.position))
    assert [r.status for r in results][2] == "empty"   # the missing cloud
    np.testing.assert_allclose(_joints(results), tracked, rtol=0, atol=1e-6)
    assert np.isfinite(tracked[[0, 1, 3, 4]]).all()
    # points alone (no colours) are a source too; the colour filter is then off
    alone = list(ht.track([None if c is None else c[0] for c in clouds],
                          viewpoint=seq.viewpoint.position))
    assert [r.fitted for r in alone] == [True, True, False, True, True]


def test_the_sequence_source_says_what_it_reads(tiny_seq):
    src = SequenceSource(tiny_seq)
    assert src.kind == "images" and list(src.cameras) == ["cam0", "cam1"]
    assert src.frames == FRAMES == len(src) and src.fps == 30
    fr = src.frame(3)
    assert fr.images["cam0"].shape == (240, 320) and fr.images["cam1"] is None
    assert fr.time_s == pytest.approx(0.1)
    clouds = SequenceSource(tiny_seq, "clouds")
    np.testing.assert_allclose(clouds.viewpoint, read_sequence(tiny_seq).viewpoint.position)
    assert clouds.frame(2).dropped and not clouds.frame(1).dropped
    with pytest.raises(InputError, match="unknown source"):
        SequenceSource(tiny_seq, "video")


def test_a_rig_from_the_calibrate_yaml_and_its_errors(tiny_seq, tmp_path):
    seq = read_sequence(tiny_seq)
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump({"units": "mm", "cameras": cameras_to_yaml_dict(seq.cameras),
                                    "calibration": {"board": [9, 6]}}))
    rig = RigSource(path)
    assert rig.stereo_pairs == [("cam0", "cam1")]
    np.testing.assert_array_equal(rig.cameras["cam1"].R, seq.cameras["cam1"].R)
    np.testing.assert_allclose(rig.viewpoint, seq.cameras["cam0"].center)
    with pytest.raises(InputError, match="3 images for a rig of 2 cameras"):
        rig.push((None, None, None))
    with pytest.raises(InputError, match="no camera 'cam7'"):
        rig.push({"cam7": None})
    with pytest.raises(InputError, match="camera cam1: image is 160x120 but the calibration "
                                         "says 320x240"):
        rig.push((None, np.zeros((120, 160), np.uint8)))
    with pytest.raises(InputError, match="a Bayer RGGB camera gives one channel"):
        rig.push({"cam0": np.zeros((240, 320, 3), np.uint8)})
    path.write_text("units: mm\n")
    with pytest.raises(InputError, match="has no cameras"):
        RigSource(path)


def test_a_bad_cloud_item_is_a_clear_error():
    with pytest.raises(InputError, match=r"cloud 1: points must have shape \(N, 3\)"):
        list(CloudSource([np.zeros((10, 3)), np.zeros((10, 2))]))
    with pytest.raises(InputError, match="colours must have the points' shape"):
        list(CloudSource([(np.zeros((10, 3)), np.zeros((9, 3)))]))
