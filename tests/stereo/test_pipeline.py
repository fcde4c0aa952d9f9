"""Raw Bayer pair -> filtered world cloud."""

import numpy as np
import pytest
from stereo_helpers import project  # noqa: I001

from handtrack.camera.camera import BAYER_PATTERNS
from handtrack.errors import InputError
from handtrack.stereo import scene
from handtrack.stereo.pipeline import disparity_range, pair_to_cloud, rectify_raw, to_colour
from handtrack.stereo.rectify import cached_rectify_pair, rectify_images, rectify_pair


def smooth_colour_image(rng, shape=(96, 128)):
    return scene.noise_texture(shape, rng, scales=(3.0, 8.0))


@pytest.mark.parametrize("pattern", BAYER_PATTERNS)
def test_demosaic_follows_the_named_pattern(pattern):
    rgb = smooth_colour_image(np.random.default_rng(0))
    back = to_colour(scene.mosaic(rgb, pattern), pattern)
    err = np.abs(back[2:-2, 2:-2].astype(float) - rgb[2:-2, 2:-2])
    assert err.mean() < 4.0
    # any other pattern reading the same mosaic gets the colours wrong
    for other in BAYER_PATTERNS:
        if other != pattern:
            wrong = to_colour(scene.mosaic(rgb, pattern), other)
            assert np.abs(wrong[2:-2, 2:-2].astype(float) - rgb[2:-2, 2:-2]).mean() > 2 * err.mean()


def test_to_colour_inputs():
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    np.testing.assert_array_equal(to_colour(grey, None), np.repeat(grey[..., None], 3, axis=2))
    with pytest.raises(InputError, match="one channel"):
        to_colour(np.zeros((4, 4, 3), np.uint8), "RGGB")
    with pytest.raises(InputError, match="unknown Bayer pattern"):
        to_colour(grey, "RGBG")


def two_object_scene(rng):
    """A grey-blue textured wall at 650 mm and a skin-coloured ball at 480 mm."""
    wall = scene.Plane(np.array([-400.0, -300.0, 650.0]), np.array([1.0, 0, 0]),
                       np.array([0, 1.0, 0]),
                       scene.noise_texture((600, 800), rng, scales=(1.5, 4.0),
                                           colour=(110, 125, 150)), mm_per_px=1.0)
    ball = scene.Sphere(np.array([0.0, 0.0, 480.0]), 60.0,
                        scene.noise_texture((300, 600), rng, scales=(1.5, 4.0),
                                            colour=(200, 140, 110), contrast=1.5))
    return wall, ball


@pytest.fixture(scope="module")
def bayer_frame():
    left, right = scene.stereo_rig(size=(320, 240), focal_px=400.0, baseline_mm=60.0,
                                   vergence_deg=3.0, dist=(-0.1, 0.01, 0, 0, 0), bayer="GRBG")
    wall, ball = two_object_scene(np.random.default_rng(1))
    raw = []
    for cam in (left, right):
        rgb, depth = scene.render(cam, [wall, ball], supersample=2)
        raw.append(scene.mosaic(rgb, cam.bayer))
    return left, right, raw[0], raw[1], wall, ball


def on_surface(points, wall, ball, tol_px, fb=400.0 * 60.0):
    """Points within ``tol_px`` pixels of disparity (as depth: Z^2 / (f B)) of a surface."""
    tol = tol_px * points[:, 2] ** 2 / fb
    d_wall = np.abs(points[:, 2] - 650.0)
    d_ball = np.abs(np.linalg.norm(points - ball.centre, axis=1) - ball.radius)
    return (d_wall < tol) | (d_ball < tol), d_ball < tol


@pytest.mark.parametrize("method", ["ncc", "sgbm"])
def test_bayer_pair_to_cloud(bayer_frame, method):
    left, right, raw_l, raw_r, wall, ball = bayer_frame
    points, colours = pair_to_cloud(raw_l, raw_r, left, right, method=method,
                                    depth_range_mm=(350, 900))
    assert len(points) > 20000
    ok, _ = on_surface(points, wall, ball, 0.5)
    assert ok.mean() > 0.95
    # colours come from the rectified left image: ball points are skin-like, wall blue-grey
    _, is_ball = on_surface(points, wall, ball, 0.5)
    ball_mean = colours[is_ball].mean(axis=0)
    wall_mean = colours[~is_ball & ok].mean(axis=0)
    assert ball_mean[0] > ball_mean[2] + 40
    assert wall_mean[2] > wall_mean[0] + 20


def test_colour_filter_and_mask_hooks(bayer_frame):
    left, right, raw_l, raw_r, wall, ball = bayer_frame

    def reddish(colours):
        c = colours.astype(int)
        return c[:, 0] > c[:, 2] + 30

    points, colours = pair_to_cloud(raw_l, raw_r, left, right, depth_range_mm=(350, 900),
                                    colour_filter=reddish)
    assert len(points) > 3000
    assert np.all(reddish(colours))
    _, is_ball = on_surface(points, wall, ball, 0.5)
    assert is_ball.mean() > 0.97
    # a mask on the raw left image: only its left half
    mask = np.zeros((240, 320), bool)
    mask[:, :160] = True
    pts_all, _ = pair_to_cloud(raw_l, raw_r, left, right, depth_range_mm=(350, 900))
    pts_half, _ = pair_to_cloud(raw_l, raw_r, left, right, depth_range_mm=(350, 900),
                                mask=mask)
    assert 0.3 * len(pts_all) < len(pts_half) < 0.7 * len(pts_all)
    # the kept points project into the mask (up to a pixel of resampling)
    u = project(left, pts_half)[:, 0]
    assert u.max() < 160.0 + 1.5
    assert np.mean(project(left, pts_all)[:, 0] > 161.5) > 0.3
    with pytest.raises(InputError, match="mask"):
        pair_to_cloud(raw_l, raw_r, left, right, mask=mask[:100])


def test_rectification_is_computed_once_per_rig(bayer_frame):
    left, right, raw_l, raw_r, *_ = bayer_frame
    pair = cached_rectify_pair(left, right)
    a = pair_to_cloud(raw_l, raw_r, left, right, depth_range_mm=(350, 900))
    b = pair_to_cloud(raw_l, raw_r, left, right, depth_range_mm=(350, 900), pair=pair)
    np.testing.assert_array_equal(a[0], b[0])
    assert cached_rectify_pair(left, right) is pair


def test_rectify_raw_matches_rectify_images(bayer_frame):
    left, right, raw_l, raw_r, *_ = bayer_frame
    pair = rectify_pair(left, right)
    rgb_l, grey_l, grey_r = rectify_raw(pair, raw_l, raw_r)
    ref_l, ref_r = rectify_images(pair, to_colour(raw_l, "GRBG"), to_colour(raw_r, "GRBG"))
    assert np.abs(rgb_l.astype(int) - ref_l).max() <= 1
    grey_ref = np.einsum("...j,j->...", ref_r.astype(float), [0.299, 0.587, 0.114])
    assert np.abs(grey_r - grey_ref).mean() < 1.0


def test_one_step_sampling_of_the_mosaic_matches_two_steps(bayer_frame):
    """Sampling the mosaic at the maps' positions ~ demosaic, then bilinear remap."""
    left, right, raw_l, raw_r, *_ = bayer_frame
    pair = rectify_pair(left, right)
    two = rectify_raw(pair, raw_l, raw_r, "anisotropic_hq", one_step=False)
    one = rectify_raw(pair, raw_l, raw_r, "anisotropic_hq", one_step=True)
    inner = (slice(8, -8), slice(8, -8))
    for a, b in zip(two, one, strict=True):
        diff = np.abs(a[inner].astype(float) - b[inner])
        assert diff.mean() < 2.0
        assert np.percentile(diff, 99) < 20


def test_disparity_range_covers_the_depths():
    left, right = scene.stereo_rig(size=(320, 240), focal_px=400.0, baseline_mm=60.0)
    pair = rectify_pair(left, right)
    lo, num = disparity_range(pair, (400.0, 800.0), multiple=16)
    fb = pair.focal_px * pair.baseline_mm
    assert lo < fb / 800 - 0.5 and lo + num - 1 > fb / 400 + 0.5
    assert num % 16 == 0
    with pytest.raises(InputError, match="depth range"):
        disparity_range(pair, (800.0, 400.0))
