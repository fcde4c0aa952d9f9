"""Reconstruction in a window: crops give the whole image's pixels there (issue 10)."""

from __future__ import annotations

import numpy as np
import pytest
from stereo_helpers import project  # noqa: I001

from handtrack.imaging.bayer import demosaic
from handtrack.stereo import scene
from handtrack.stereo.pipeline import pair_to_cloud, rectify_raw
from handtrack.stereo.rectify import rectify_pair, rectify_points
from handtrack.stereo.roi import DEMOSAIC_MARGIN, crop_maps, pair_window


@pytest.mark.parametrize("method", ["anisotropic_hq", "anisotropic", "bilinear",
                                    "opencv_bilinear"])
def test_a_crop_with_its_margin_demosaics_as_the_whole_image(method):
    raw = np.random.default_rng(0).integers(0, 256, (60, 80)).astype(np.uint8)
    full = demosaic(raw, "RGGB", method)
    x0, y0, x1, y1 = 20, 14, 58, 44  # even offsets keep the pattern
    m = DEMOSAIC_MARGIN
    crop = demosaic(raw[y0 - m:y1 + m, x0 - m:x1 + m], "RGGB", method)
    np.testing.assert_array_equal(crop[m:-m, m:-m], full[y0:y1, x0:x1])


@pytest.fixture(scope="module")
def frame():
    rng = np.random.default_rng(1)
    left, right = scene.stereo_rig(size=(320, 240), focal_px=300.0, baseline_mm=60.0,
                                   vergence_deg=3.0, dist=(-0.05, 0.01, 0, 0, 0), bayer="GRBG")
    wall = scene.Plane(np.array([-400.0, -300.0, 650.0]), np.array([1.0, 0, 0]),
                       np.array([0, 1.0, 0]), scene.noise_texture((700, 800), rng), 1.0)
    ball = scene.Sphere(np.array([15.0, 5.0, 420.0]), 40.0,
                        scene.noise_texture((200, 400), rng, scales=(1.0, 3.0),
                                            colour=(205, 145, 115), contrast=1.5))
    raws = [scene.mosaic(scene.render(c, [wall, ball], supersample=1)[0], c.bayer)
            for c in (left, right)]
    return left, right, rectify_pair(left, right), raws, ball


def test_the_window_holds_the_region_and_its_depths(frame):
    left, right, pair, raws, ball = frame
    w = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm")
    assert w is not None and w.raw_left[0] % 2 == 0 and w.raw_left[1] % 2 == 0
    assert w.num_disp % 16 == 0 and w.pixels < 0.8 * 320 * 240
    # points of the sphere's surface: inside the kept columns and the band
    u = np.random.default_rng(2).normal(size=(500, 3))
    X = ball.centre + ball.radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    xl = rectify_points(pair, project(left, X), "left")
    xr = rectify_points(pair, project(right, X), "right")
    d = xl[:, 0] - xr[:, 0]
    x0, y0, x1, y1 = w.rect
    assert np.all((xl[:, 0] >= w.keep_x0) & (xl[:, 0] < x1))
    assert np.all((xl[:, 1] >= y0) & (xl[:, 1] < y1))
    assert np.all((d > w.shift) & (d < w.shift + w.num_disp - 1))
    # the band reaches the far end of the depth range (the wall at 650 mm is in it)
    assert pair.disparity_for_depth(1000.0) >= w.shift


def test_the_rectified_window_is_the_whole_image_s_pixels(frame):
    left, right, pair, raws, ball = frame
    w = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm")
    rgb, gl, gr = rectify_raw(pair, raws[0], raws[1])
    rgb_c, gl_c, gr_c = rectify_raw(pair, raws[0], raws[1], roi=w)
    x0, y0, x1, y1 = w.rect
    np.testing.assert_array_equal(rgb_c, rgb[y0:y1, x0:x1])
    np.testing.assert_array_equal(gl_c, gl[y0:y1, x0:x1])
    a = max(x0 - w.shift, 0)
    np.testing.assert_array_equal(gr_c[:, a - (x0 - w.shift):], gr[y0:y1, a:x1 - w.shift])


@pytest.mark.parametrize("method", ["sgbm", "ncc"])
def test_the_window_s_cloud_is_the_whole_image_s_on_the_region(frame, method):
    left, right, pair, raws, ball = frame
    w = pair_window(pair, ball.centre[None], [ball.radius + 5.0], method,
                    block=5 if method == "sgbm" else 9)
    full, _ = pair_to_cloud(raws[0], raws[1], left, right, method=method, pair=pair)
    crop, _ = pair_to_cloud(raws[0], raws[1], left, right, method=method, pair=pair, roi=w)
    on = lambda P: P[np.abs(np.linalg.norm(P - ball.centre, axis=1) - ball.radius) < 3.0]  # noqa: E731
    a, b = on(full), on(crop)
    assert len(a) > 1500 and abs(len(b) - len(a)) < 0.1 * len(a)
    # the same points, but for a few near the window's border (SGBM's paths start there)
    d = np.array([np.min(np.linalg.norm(a - p, axis=1)) for p in b])
    assert np.mean(d < 0.05) > 0.85
    # nothing far from the sphere that the whole image does not have as well
    assert len(crop) < len(full)


def test_a_window_of_every_second_row_is_those_rows_of_the_whole_image(frame):
    left, right, pair, raws, ball = frame
    w = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm", row_step=2)
    assert w.row_step == 2
    rgb, gl, gr = rectify_raw(pair, raws[0], raws[1])
    rgb_c, gl_c, gr_c = rectify_raw(pair, raws[0], raws[1], roi=w)
    x0, y0, x1, y1 = w.rect
    np.testing.assert_array_equal(rgb_c, rgb[y0:y1:2, x0:x1])
    np.testing.assert_array_equal(gl_c, gl[y0:y1:2, x0:x1])
    assert w.pixels == gl_c.size


def test_every_second_row_gives_half_the_points_on_the_surface_as_well_placed(frame):
    left, right, pair, raws, ball = frame
    w1 = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm")
    w2 = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm", row_step=2)
    err = lambda P: np.abs(np.linalg.norm(P - ball.centre, axis=1) - ball.radius)  # noqa: E731
    p1, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=w1)
    p2, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=w2)
    on1, on2 = p1[err(p1) < 3.0], p2[err(p2) < 3.0]
    # measured: 1031 of 2367 (speckles of a given pixel count are rarer on half the rows)
    assert 0.40 * len(on1) < len(on2) < 0.55 * len(on1)
    # matched on half the rows, the sphere's points are about as close to it (0.98 mm
    # median against 0.88)
    assert np.median(err(on2)) < 1.2 * np.median(err(on1))
    # the points' rows: every second rectified row of the window, from its first
    xl = rectify_points(pair, project(left, on2), "left")
    assert np.all(np.abs((xl[:, 1] - w2.rect[1]) / 2 - np.round((xl[:, 1] - w2.rect[1]) / 2))
                  < 0.26)


def test_points_behind_the_region_are_matched_but_not_kept(frame):
    left, right, pair, raws, ball = frame
    keep = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm")
    cut = pair_window(pair, ball.centre[None], [ball.radius + 5.0], "sgbm", keep_behind=False)
    assert keep.min_disp_kept == 0 and cut.min_disp_kept > keep.shift
    a, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=keep)
    b, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=cut)
    far = ball.centre[2] + ball.radius + 5.0
    depth = lambda P: ((P - pair.cam_left.center) @ pair.cam_left.R[2])  # noqa: E731
    assert np.sum(depth(a) > far + 20) > 1000          # the wall at 650 mm, in the window
    assert np.sum(depth(b) > far + 20) == 0
    # in front of the region's far end: the same points
    na = np.sort(depth(a[depth(a) < far - 5]))
    nb = np.sort(depth(b[depth(b) < far - 5]))
    np.testing.assert_array_equal(na, nb)


def test_the_whole_window_gives_the_whole_image_s_cloud(frame):
    from handtrack.stereo.roi import whole_window

    left, right, pair, raws, ball = frame
    full, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair)
    w = whole_window(pair, "sgbm", (250.0, 1000.0))
    win, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=w)
    # the same matcher on the same pixels (the right image pre-shifted by the band's
    # start): the same points but for a few along the left border
    assert abs(len(win) - len(full)) < 0.02 * len(full)
    d = np.array([np.min(np.linalg.norm(full - p, axis=1)) for p in win[::20]])
    assert np.mean(d < 0.05) > 0.97
    # every second row: half of them, on the rows of the full image's
    w2 = whole_window(pair, "sgbm", (250.0, 1000.0), row_step=2)
    half, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=w2)
    assert 0.40 * len(full) < len(half) < 0.55 * len(full)


def test_a_window_at_the_image_s_left_edge_keeps_its_first_columns(frame):
    from handtrack.stereo.roi import sgbm_pad

    left, right, pair, raws, ball = frame
    # a region at the left edge: its kept columns start before num_disp
    X = np.array([[-185.0, 0.0, 420.0]])
    w = pair_window(pair, X, [30.0], "sgbm")
    assert w is not None and w.rect[0] == 0 and w.keep_x0 < w.num_disp
    assert sgbm_pad(w) >= w.num_disp
    P, _ = pair_to_cloud(raws[0], raws[1], left, right, method="sgbm", pair=pair, roi=w)
    xl = rectify_points(pair, project(left, P), "left")
    assert np.sum(xl[:, 0] < w.num_disp) > 100      # matched there (the wall), not dropped


@pytest.mark.parametrize("rect, box, step", [((10, 20, 300, 250), (4, 6, 350, 300), 1),
                                             ((-30, 1, 200, 299), (0, 0, 210, 300), 2),
                                             ((0, 0, 400, 300), (100, 50, 300, 200), 3)])
def test_cropped_maps_are_the_full_maps_shifted_into_the_crop(rect, box, step):
    rng = np.random.default_rng(0)
    xy = rng.integers(-32768, 32767, (300, 400, 2)).astype(np.int16)
    frac = rng.integers(0, 1024, (300, 400)).astype(np.uint16)
    got_xy, got_frac = crop_maps((xy, frac), rect, box, step)
    x0, y0, x1, y1 = rect
    cols = np.maximum(np.arange(x0, x1), 0)   # left of column 0: the first column's map
    rows = np.arange(y0, y1, step)
    want = xy[rows][:, cols].astype(np.int64) - np.array(box[:2])
    np.testing.assert_array_equal(got_xy, np.clip(want, -32768, 32767))
    np.testing.assert_array_equal(got_frac, frac[rows][:, cols])
    assert got_xy.dtype == np.int16 and got_frac.dtype == np.uint16
