"""Disparity -> world cloud: exact geometry, then rendered scenes through both backends."""

import numpy as np
import pytest
from stereo_helpers import project  # noqa: I001

from handtrack.stereo import scene
from handtrack.stereo.disparity import compute_disparity
from handtrack.stereo.rectify import rectify_images, rectify_pair, rectify_points
from handtrack.stereo.triangulate import disparity_to_cloud, merge_clouds


def rig(size=(320, 240)):
    return scene.stereo_rig(size=size, focal_px=420.0, baseline_mm=80.0, vergence_deg=4,
                            dist=(-0.12, 0.02, 0.0005, 0.0, 0.0), skew=1.5,
                            centre=(20.0, -10.0, 5.0))


def tilted_plane(rng, depth=500.0):
    n = np.array([0.25, -0.15, 1.0])
    n /= np.linalg.norm(n)
    u = np.cross([0.0, 1.0, 0.0], n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = np.array([20.0, -10.0, depth])
    tex = scene.noise_texture((500, 640), rng, scales=(1.2, 3.0, 8.0))
    return scene.Plane(c - 0.5 * 0.8 * (640 * u + 500 * v), u, v, tex, mm_per_px=0.8), c, n


def test_true_disparity_gives_points_on_the_plane_that_project_back():
    left, right = rig()
    pair = rectify_pair(left, right)
    plane, c, n = tilted_plane(np.random.default_rng(0))
    # true disparity of every rectified pixel: intersect its ray with the plane
    w, h = pair.size
    xs, ys = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    rays = np.einsum("...j,kj->...k", np.stack([xs, ys, np.ones_like(xs)], axis=-1),
                     np.linalg.inv(pair.K))  # z = 1
    Rw, tw = pair.world_from_rectified()
    dirs = np.einsum("...j,kj->...k", rays, Rw)
    t = ((c - tw) @ n) / np.einsum("...j,j->...", dirs, n)  # t = depth in the rectified frame
    disp = (pair.focal_px * pair.baseline_mm / t).astype(np.float32)
    colour = np.zeros((h, w, 3), np.uint8)
    colour[..., 0] = 7
    points, colours = disparity_to_cloud(disp, pair, colour)
    assert points.shape == (w * h, 3)
    assert np.max(np.abs(np.einsum("nj,j->n", points - c, n))) < 1e-3
    assert np.all(colours == [7, 0, 0])
    # and each point projects into the raw left camera where its pixel came from
    raw = project(left, points)
    back = np.stack([xs.ravel(), ys.ravel()], axis=1)
    np.testing.assert_allclose(rectify_points(pair, raw, "left"), back, atol=1e-3)


def test_mask_nan_and_grey_colours():
    left, right = rig((64, 48))
    pair = rectify_pair(left, right)
    disp = np.full((48, 64), 50.0, np.float32)
    disp[:10] = np.nan
    disp[10:12] = -3.0
    mask = np.ones((48, 64), bool)
    mask[:, :32] = False
    grey = np.arange(48 * 64, dtype=np.uint32).reshape(48, 64).astype(np.uint8)
    points, colours = disparity_to_cloud(disp, pair, grey, mask=mask)
    assert len(points) == (48 - 12) * 32
    ys, xs = np.nonzero(np.isfinite(disp) & (disp > 0) & mask)
    np.testing.assert_array_equal(colours, np.repeat(grey[ys, xs][:, None], 3, axis=1))
    # all at depth f B / 50 in the rectified left frame
    Rw, tw = pair.world_from_rectified()
    z = np.einsum("nj,jk->nk", points - tw, Rw)[:, 2]
    np.testing.assert_allclose(z, pair.focal_px * pair.baseline_mm / 50.0, rtol=1e-9)


@pytest.mark.parametrize("method", ["ncc", "sgbm"])
def test_rendered_plane_is_recovered_within_a_millimetre(method):
    left, right = rig()
    pair = rectify_pair(left, right)
    plane, c, n = tilted_plane(np.random.default_rng(1))
    raw_l, _ = scene.render(left, [plane], supersample=2)
    raw_r, _ = scene.render(right, [plane], supersample=2)
    rect_l, rect_r = rectify_images(pair, raw_l, raw_r)
    grey_l = rect_l.mean(axis=2)
    grey_r = rect_r.mean(axis=2)
    d_lo = int(pair.focal_px * pair.baseline_mm / 700)
    d_hi = int(pair.focal_px * pair.baseline_mm / 380) + 1
    disp = compute_disparity(grey_l, grey_r, d_lo, d_hi - d_lo, method=method)
    points, _ = disparity_to_cloud(disp, pair, rect_l)
    assert len(points) > 0.5 * np.isfinite(disp).size
    err = np.abs(np.einsum("nj,j->n", points - c, n))
    # 1 px of disparity is about 7.4 mm here: the sub-pixel estimate matters
    assert np.median(err) < (1.0 if method == "ncc" else 1.5)
    assert np.percentile(err, 95) < 5.0


def test_rendered_sphere_through_both_backends():
    left, right = rig()
    pair = rectify_pair(left, right)
    rng = np.random.default_rng(2)
    centre = np.array([20.0, -10.0, 480.0])
    ball = scene.Sphere(centre, 90.0, scene.noise_texture((400, 800), rng, scales=(1.0, 2.5)))
    raw_l, _ = scene.render(left, [ball], supersample=2)
    raw_r, _ = scene.render(right, [ball], supersample=2)
    rect_l, rect_r = rectify_images(pair, raw_l, raw_r)
    fb = pair.focal_px * pair.baseline_mm
    lo, hi = int(fb / 600), int(fb / 370) + 1
    for method in ("ncc", "sgbm"):
        # SGBM would also fill the black background: reject untextured windows
        extra = {"min_std": 2.0} if method == "sgbm" else {}
        disp = compute_disparity(rect_l.mean(axis=2), rect_r.mean(axis=2), lo, hi - lo,
                                 method=method, **extra)
        points, _ = disparity_to_cloud(disp, pair, rect_l)
        assert len(points) > 0.4 * np.sum(rect_l.sum(axis=2) > 0)
        err = np.abs(np.linalg.norm(points - centre, axis=1) - 90.0)
        assert np.median(err) < 1.0
        assert np.percentile(err, 90) < 5.0


def test_merge_clouds_concatenates_and_averages_per_voxel():
    a = (np.array([[0.5, 0.5, 0.5], [1.5, 0.2, 0.2]]), np.array([[10, 20, 30], [0, 0, 0]]))
    b = (np.array([[0.7, 0.1, 0.9], [5.0, 5.0, 5.0]]), np.array([[20, 40, 50], [1, 2, 3]]))
    p, c = merge_clouds([a, b])
    assert p.shape == (4, 3) and c.dtype == np.uint8
    np.testing.assert_array_equal(p[2], [0.7, 0.1, 0.9])
    p, c = merge_clouds([a, b], voxel_mm=1.0)
    assert len(p) == 3
    i = int(np.argmin(np.linalg.norm(p - [0.6, 0.3, 0.7], axis=1)))
    np.testing.assert_allclose(p[i], [0.6, 0.3, 0.7])
    np.testing.assert_array_equal(c[i], [15, 30, 40])
    # a random cloud: every voxel kept once, means inside their voxel
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 20, (2000, 3))
    p, _ = merge_clouds([(pts, None), (pts + 0.01, None)], voxel_mm=4.0)
    assert len(p) == len(np.unique(np.floor(np.concatenate([pts, pts + 0.01]) / 4), axis=0))
    with pytest.raises(ValueError, match="colours"):
        merge_clouds([(pts, np.zeros((3, 3)))])
