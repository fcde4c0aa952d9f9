"""A sequence folder of Bayer PNGs -> one cloud per frame."""

import cv2
import numpy as np
import pytest

from handtrack.errors import InputError
from handtrack.io.sequence import read_sequence, write_sequence
from handtrack.pipeline.sources import SequenceSource
from handtrack.stereo import scene
from handtrack.stereo.sequence import SequenceReconstructor, read_image


@pytest.fixture(scope="module")
def bayer_sequence(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seq")
    left, right = scene.stereo_rig(size=(240, 180), focal_px=300.0, baseline_mm=60.0,
                                   vergence_deg=3.0, bayer="BGGR")
    rng = np.random.default_rng(0)
    wall = scene.Plane(np.array([-300.0, -250.0, 520.0]), np.array([1.0, 0, 0]),
                       np.array([0, 1.0, 0]), scene.noise_texture((500, 600), rng), 1.0)
    (folder / "cam0").mkdir()
    (folder / "cam1").mkdir()
    for f in range(2):
        for cam in (left, right):
            if f == 1 and cam.name == "cam1":
                continue  # a dropped frame
            rgb, _ = scene.render(cam, [wall], supersample=2)
            cv2.imwrite(str(folder / cam.name / f"{f:06d}.png"), scene.mosaic(rgb, "BGGR"))
    write_sequence({"fps": 30, "frames": 2, "side": "right",
                    "cameras": {"cam0": left, "cam1": right}}, folder)
    return folder


def _images(seq, f):
    return {n: read_image(seq.image_path(c, f), c.bayer) for n, c in seq.cameras.items()}


def test_frames_become_clouds(bayer_sequence):
    seq = read_sequence(bayer_sequence)
    rec = SequenceReconstructor(seq, method="ncc", depth_range_mm=(300, 900))
    points, colours = rec.cloud(_images(seq, 0))
    assert len(points) > 10000 and colours.dtype == np.uint8
    assert np.median(np.abs(points[:, 2] - 520.0)) < 1.5
    assert rec.cloud(_images(seq, 1)) == (None, None)
    # listing the pair right-to-left gives the same cloud
    seq.stereo_pairs = [("cam1", "cam0")]
    p2, _ = SequenceReconstructor(seq, method="ncc", depth_range_mm=(300, 900)).cloud(
        _images(seq, 0))
    np.testing.assert_allclose(p2, points)


def test_bad_images(tmp_path):
    assert read_image(tmp_path / "missing.png", None) is None
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    with pytest.raises(InputError, match="not a PNG"):
        read_image(bad, "RGGB")
    colour = tmp_path / "colour.png"
    cv2.imwrite(str(colour), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="Bayer RGGB"):
        read_image(colour, "RGGB")
    img = np.zeros((4, 4, 3), np.uint8)
    img[..., 2] = 200  # red, in OpenCV's BGR order
    cv2.imwrite(str(colour), img)
    assert read_image(colour, None)[0, 0].tolist() == [200, 0, 0]


def test_image_of_the_wrong_size_names_its_file(bayer_sequence, tmp_path):
    import shutil

    folder = tmp_path / "seq"
    shutil.copytree(bayer_sequence, folder)
    bad = folder / "cam1" / "000000.png"
    cv2.imwrite(str(bad), np.zeros((90, 120), np.uint8))
    with pytest.raises(InputError) as e:
        SequenceSource(read_sequence(folder)).frame(0)
    assert str(e.value) == f"{bad}: image is 120x90, the camera cam1 is 240x180"


def test_one_pair_searches_its_whole_view_at_twice_the_region_row_step(bayer_sequence):
    from handtrack.stereo.prefetch import reconstruct_in
    from handtrack.stereo.sequence import ONE_PAIR_ROW_STEP, ONE_PAIR_SEARCH_FACTOR

    seq = read_sequence(bayer_sequence)
    rec = SequenceReconstructor(seq, method="ncc", depth_range_mm=(300, 900),
                                region_row_step=None)
    assert rec.region_row_step == ONE_PAIR_ROW_STEP
    assert rec.search_row_step == ONE_PAIR_SEARCH_FACTOR * ONE_PAIR_ROW_STEP
    raws = rec.raws(_images(seq, 0))
    P, _ = reconstruct_in(rec, raws, None, {})
    P_region_step, _ = rec.reconstruct(raws, None, {}, rec.region_row_step)
    P_search_step, _ = rec.reconstruct(raws, None, {}, rec.search_row_step)
    np.testing.assert_array_equal(P, P_search_step)
    # half the rows: half the points, of the same wall
    assert 0.4 < len(P) / len(P_region_step) < 0.6
    assert np.median(np.abs(P[:, 2] - 520.0)) < 1.5


def test_a_rig_matches_with_sgbm_3way_and_3_pixel_blocks_unless_told(bayer_sequence):
    from handtrack.stereo.disparity import disparity_sgbm
    from handtrack.stereo.pipeline import DEFAULT_DEMOSAIC, pair_to_cloud

    seq = read_sequence(bayer_sequence)
    rec = SequenceReconstructor(seq, method="sgbm", depth_range_mm=(300, 900))
    assert rec.disparity_options == {"mode": "3way", "window": 3}
    # SGBM's rig demosaics with OpenCV's bilinear, NCC's with the pipeline's default
    assert rec.demosaic == "opencv_bilinear"
    assert SequenceReconstructor(seq, method="ncc").demosaic == DEFAULT_DEMOSAIC
    with pytest.raises(ValueError, match="demosaic must be one of"):
        SequenceReconstructor(seq, demosaic="nearest")
    mine = SequenceReconstructor(seq, method="sgbm", depth_range_mm=(300, 900),
                                 disparity_options={"window": 7, "mode": "sgbm"})
    assert mine.disparity_options == {"mode": "sgbm", "window": 7}
    # the rig's cloud is the pair's own with those options
    images = _images(seq, 0)
    P, _ = rec.cloud(images)
    cl, cr, pair, _ = rec.pairs[0]
    raw = rec.raws(images)[0]
    Q, _ = pair_to_cloud(raw[0], raw[1], cl, cr, method="sgbm", depth_range_mm=(300, 900),
                         pair=pair, disparity_options={"mode": "3way", "window": 3},
                         demosaic_method="opencv_bilinear")
    np.testing.assert_array_equal(P, Q)
    # and another demosaicing, when asked, is the pair's own with it (not the same cloud)
    hq = SequenceReconstructor(seq, method="sgbm", depth_range_mm=(300, 900),
                               demosaic="anisotropic_hq")
    P_hq, _ = hq.cloud(images)
    Q_hq, _ = pair_to_cloud(raw[0], raw[1], cl, cr, method="sgbm", depth_range_mm=(300, 900),
                            pair=pair, disparity_options={"mode": "3way", "window": 3},
                            demosaic_method="anisotropic_hq")
    np.testing.assert_array_equal(P_hq, Q_hq)
    assert len(P_hq) != len(P) or not np.array_equal(P_hq, P)
    # the wall at 520 mm (SGBM's 1/16 pixel steps are 3.9 mm there at 240x180, with
    # 3 pixels as with 5; points more than 10 mm off: 0.5 %, 0.1 % with 5)
    err = np.abs(P[:, 2] - 520.0)
    assert len(P) > 30000 and np.median(err) < 4.0 and np.mean(err > 10.0) < 0.01
    import inspect  # the function's own default (the library call's) stays 5
    assert inspect.signature(disparity_sgbm).parameters["window"].default == 5
