"""Rectification: rows align, maps follow the full camera model (with skew)."""

import cv2
import numpy as np
import pytest
from stereo_helpers import project  # noqa: I001

from handtrack.camera.camera import Camera
from handtrack.errors import InputError
from handtrack.stereo import scene
from handtrack.stereo.rectify import (
    cached_rectify_pair,
    rectify_images,
    rectify_pair,
    rectify_points,
)


def make_rig(skew=0.0, size=(640, 480)):
    """A verged, slightly twisted pair with distortion (and skew)."""
    left, right = scene.stereo_rig(size=size, focal_px=600.0, baseline_mm=60.0, vergence_deg=5,
                                   dist=(-0.2, 0.05, 0.001, -0.002, 0.0), skew=skew)
    twist = cv2.Rodrigues(np.array([0.02, -0.03, 0.01]))[0]
    right = Camera(K=right.K * [[1.02, 1, 1], [1, 1.02, 1], [1, 1, 1]], dist=right.dist,
                   R=twist @ right.R, T=twist @ right.T + np.array([0.0, 2.0, 1.0]),
                   image_size=right.image_size, name="cam1")
    return left, right


def visible_points(left, right, n=400, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-150, -100, 350], [150, 100, 700], (n, 3))
    ul, ur = project(left, X), project(right, X)
    w, h = left.image_size
    ok = np.all((ul > 0) & (ul < [w - 1, h - 1]) & (ur > 0) & (ur < [w - 1, h - 1]), axis=1)
    return X[ok], ul[ok], ur[ok]


@pytest.mark.parametrize("skew", [0.0, 4.0])
def test_corresponding_points_share_a_row(skew):
    left, right = make_rig(skew)
    pair = rectify_pair(left, right)
    X, ul, ur = visible_points(left, right)
    assert len(X) > 200
    rl = rectify_points(pair, ul, "left")
    rr = rectify_points(pair, ur, "right")
    assert np.max(np.abs(rl[:, 1] - rr[:, 1])) < 0.05
    # disparity is f * B / Z in the rectified left camera, and positive
    Z = ((X @ left.R.T + left.T) @ pair.R1.T)[:, 2]
    d = rl[:, 0] - rr[:, 0]
    assert np.all(d > 0)
    np.testing.assert_allclose(d, pair.disparity_for_depth(Z), atol=1e-3)
    assert pair.baseline_mm == pytest.approx(np.linalg.norm(left.center - right.center), rel=1e-9)


@pytest.mark.parametrize("skew", [0.0, 4.0])
def test_maps_sample_where_the_point_projects(skew):
    """The rectified image at a point's rectified position samples its raw projection."""
    left, right = make_rig(skew)
    pair = rectify_pair(left, right)
    X, ul, ur = visible_points(left, right, seed=1)
    for side, raw, cam in (("left", ul, left), ("right", ur, right)):
        P, R_ = (pair.P1, pair.R1) if side == "left" else (pair.P2, pair.R2)
        # the rectified camera's own projection of X (its frame: R_ times the raw one's)
        Xr = (X @ cam.R.T + cam.T) @ R_.T
        p = Xr @ P[:3, :3].T
        pix = p[:, :2] / p[:, 2:]
        m = pair.map_left if side == "left" else pair.map_right
        sampled = cv2.remap(m, pix[:, 0].astype(np.float32)[:, None],
                            pix[:, 1].astype(np.float32)[:, None],
                            cv2.INTER_LINEAR).reshape(-1, 2)
        assert np.max(np.abs(sampled - raw)) < 0.05, side


def test_maps_equal_opencv_without_skew():
    left, right = make_rig(0.0)
    pair = rectify_pair(left, right)
    for cam, R_, P, m in ((left, pair.R1, pair.P1, pair.map_left),
                          (right, pair.R2, pair.P2, pair.map_right)):
        mx, my = cv2.initUndistortRectifyMap(cam.K, cam.dist, R_, P, pair.size, cv2.CV_32FC1)
        inside = (mx > -1) & (mx < 640) & (my > -1) & (my < 480)
        assert inside.mean() > 0.9
        assert np.max(np.abs(mx - m[..., 0])[inside]) < 1e-2
        assert np.max(np.abs(my - m[..., 1])[inside]) < 1e-2


def test_rectified_image_is_the_virtual_camera_view():
    """Rectifying a rendering of the raw camera = rendering the rectified camera."""
    size = (320, 240)
    left, right = scene.stereo_rig(size=size, focal_px=300.0, baseline_mm=60.0, vergence_deg=4,
                                   dist=(-0.15, 0.03, 0.0, 0.0, 0.0), skew=2.0)
    pair = rectify_pair(left, right)
    rng = np.random.default_rng(3)
    tex = scene.noise_texture((400, 500), rng, scales=(3.0, 8.0))
    plane = scene.Plane(np.array([-250.0, -200.0, 500.0]), np.array([1.0, 0, 0.1]),
                        np.array([0, 1.0, 0]), tex, mm_per_px=1.0)
    raw_l, _ = scene.render(left, [plane])
    raw_r, _ = scene.render(right, [plane])
    rect_l, rect_r = rectify_images(pair, raw_l, raw_r)
    for rect, R_, cam in ((rect_l, pair.R1, left), (rect_r, pair.R2, right)):
        virtual = Camera(K=pair.K, dist=np.zeros(5), R=R_ @ cam.R, T=R_ @ cam.T,
                         image_size=size)
        ref, depth = scene.render(virtual, [plane])
        inner = np.isfinite(depth) & (rect.sum(axis=2) > 0)
        inner = cv2.erode(inner.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        assert inner.mean() > 0.8
        err = np.abs(rect.astype(float) - ref.astype(float))[inner]
        assert err.mean() < 2.0


def test_bad_rigs_raise_input_error():
    left, right = scene.stereo_rig(size=(320, 240), focal_px=300.0)
    with pytest.raises(InputError, match="left of"):
        rectify_pair(right, left)
    with pytest.raises(InputError, match="same optical centre"):
        rectify_pair(left, Camera(K=left.K, dist=left.dist, R=left.R, T=left.T,
                                  image_size=left.image_size))
    with pytest.raises(InputError, match="image sizes differ"):
        rectify_pair(left, Camera(K=right.K, dist=right.dist, R=right.R, T=right.T,
                                  image_size=(640, 480)))
    # one camera above the other
    up = Camera(K=left.K, dist=left.dist, R=left.R, T=left.T + np.array([0.0, 60.0, 0.0]),
                image_size=left.image_size)
    with pytest.raises(InputError, match="vertical"):
        rectify_pair(left, up)


def test_rectify_images_checks_sizes():
    left, right = scene.stereo_rig(size=(320, 240), focal_px=300.0)
    pair = rectify_pair(left, right)
    with pytest.raises(InputError, match="320x240"):
        rectify_images(pair, np.zeros((100, 100), np.uint8), np.zeros((240, 320), np.uint8))


def test_cached_pair_is_reused_for_equal_cameras():
    left, right = scene.stereo_rig(size=(320, 240), focal_px=300.0)
    a = cached_rectify_pair(left, right)
    left2 = Camera(K=left.K.copy(), dist=left.dist.copy(), R=left.R.copy(), T=left.T.copy(),
                   image_size=left.image_size)
    assert cached_rectify_pair(left2, right) is a
    moved = Camera(K=left.K, dist=left.dist, R=left.R, T=left.T + np.array([1.0, 0, 0]),
                   image_size=left.image_size)
    assert cached_rectify_pair(moved, right) is not a
    bayer = Camera(K=left.K, dist=left.dist, R=left.R, T=left.T, image_size=left.image_size,
                   bayer="RGGB")
    assert cached_rectify_pair(bayer, right).cam_left.bayer == "RGGB"
