"""The projection model against OpenCV, an independent formula and finite differences."""

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handtrack.camera.camera import Camera
from handtrack.camera.projection import (
    depth_in_camera,
    distort,
    project,
    rays,
    to_camera,
    triangulate,
    undistort_points,
)


def random_camera(rng, skew=0.0, strong=True):
    fx = rng.uniform(400, 1200)
    fy = fx * rng.uniform(0.9, 1.1)
    w, h = 640, 480
    K = [[fx, skew, w / 2 + rng.uniform(-30, 30)], [0, fy, h / 2 + rng.uniform(-30, 30)],
         [0, 0, 1]]
    if strong:
        dist = [rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(-5e-3, 5e-3),
                rng.uniform(-5e-3, 5e-3), rng.uniform(-0.1, 0.1)]
    else:  # one-to-one over the whole image, for the inverse
        dist = [rng.uniform(-0.15, 0.1), rng.uniform(-0.05, 0.05), rng.uniform(-2e-3, 2e-3),
                rng.uniform(-2e-3, 2e-3), rng.uniform(-0.02, 0.02)]
    R = Rotation.random(random_state=rng).as_matrix()
    T = rng.uniform(-200, 200, 3)
    return Camera(K, dist, R, T, (w, h))


def points_in_view(rng, cam, n=200):
    """World points whose normalised coordinates lie within +-0.5."""
    z = rng.uniform(300, 1500, n)
    xy = rng.uniform(-0.5, 0.5, (n, 2)) * z[:, None]
    pc = np.column_stack([xy, z])
    return (pc - cam.T) @ cam.R  # R.T @ (pc - T)


def cv2_project(points, cam):
    rvec, _ = cv2.Rodrigues(cam.R)
    uv, _ = cv2.projectPoints(points.reshape(-1, 1, 3), rvec, cam.T, cam.K, cam.dist)
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("seed", range(5))
def test_project_equals_opencv_without_skew(seed):
    rng = np.random.default_rng(seed)
    cam = random_camera(rng)
    X = points_in_view(rng, cam)
    np.testing.assert_allclose(project(X, cam), cv2_project(X, cam), rtol=0, atol=1e-9)
    np.testing.assert_allclose(cam.project(X), cv2_project(X, cam), rtol=0, atol=1e-9)


def report_formula(X, K, kc, R, T):
    """Report 2.1, one point at a time: X2D = KK [R T] X, with kc(1..5) and alpha_c."""
    fc = (K[0][0], K[1][1])
    alpha_c = K[0][1] / K[0][0]
    cc = (K[0][2], K[1][2])
    KK = np.array([[fc[0], alpha_c * fc[0], cc[0]], [0, fc[1], cc[1]], [0, 0, 1]])
    RT = np.eye(4)
    RT[:3, :3] = R
    RT[:3, 3] = T
    out = []
    for p in X:
        xc = RT @ np.append(p, 1.0)
        x, y = xc[0] / xc[2], xc[1] / xc[2]
        r2 = x * x + y * y
        radial = 1 + kc[0] * r2 + kc[1] * r2**2 + kc[4] * r2**3
        dx = [2 * kc[2] * x * y + kc[3] * (r2 + 2 * x * x),
              kc[2] * (r2 + 2 * y * y) + 2 * kc[3] * x * y]
        xd = radial * x + dx[0]
        yd = radial * y + dx[1]
        p2 = KK @ [xd, yd, 1.0]
        out.append(p2[:2] / p2[2])
    return np.array(out)


@pytest.mark.parametrize("seed", range(3))
def test_project_with_skew(seed):
    rng = np.random.default_rng(100 + seed)
    skew = rng.uniform(-20, 20)
    cam = random_camera(rng, skew=skew)
    X = points_in_view(rng, cam, 50)
    uv = project(X, cam)
    np.testing.assert_allclose(uv, report_formula(X, cam.K, cam.dist, cam.R, cam.T),
                               rtol=0, atol=1e-9)
    # OpenCV without the skew, then the skew added: u = u0 + skew * yd, yd = (v - cy)/fy
    K0 = cam.K.copy()
    K0[0, 1] = 0
    cam0 = Camera(K0, cam.dist, cam.R, cam.T, cam.image_size)
    uv0 = cv2_project(X, cam0)
    yd = (uv0[:, 1] - K0[1, 2]) / K0[1, 1]
    np.testing.assert_allclose(uv[:, 0], uv0[:, 0] + skew * yd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(uv[:, 1], uv0[:, 1], rtol=0, atol=1e-9)
    assert np.max(np.abs(uv[:, 0] - uv0[:, 0])) > 1.0  # the skew does matter


@pytest.mark.parametrize("skew", [0.0, 7.5])
def test_jacobian_against_finite_differences(skew):
    rng = np.random.default_rng(7)
    cam = random_camera(rng, skew=skew)
    X = points_in_view(rng, cam, 40)
    uv, J = project(X, cam, jacobian=True)
    np.testing.assert_array_equal(uv, project(X, cam))
    h = 1e-3  # mm
    Jfd = np.empty_like(J)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        Jfd[:, :, k] = (project(X + e, cam) - project(X - e, cam)) / (2 * h)
    np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-8)
    assert np.max(np.abs(J)) > 0.1  # pixels per mm: not trivially zero


def test_distort_matches_project_on_identity_camera():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.6, 0.6, (30, 2))
    dist = [-0.2, 0.05, 1e-3, -2e-3, 0.01]
    cam = Camera(np.eye(3), dist, np.eye(3), np.zeros(3), (1, 1))
    X = np.column_stack([xy * 500.0, np.full(30, 500.0)])
    np.testing.assert_allclose(distort(xy, dist), project(X, cam), rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_undistort_points_against_opencv(seed):
    rng = np.random.default_rng(200 + seed)
    cam = random_camera(rng, strong=False)
    w, h = cam.image_size
    uv = rng.uniform([0, 0], [w, h], (300, 2))
    ours = undistort_points(uv, cam)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, criteria=crit).reshape(-1, 2)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10)
    # and both really invert the distortion: distorting gives back the pixels
    back = project(np.column_stack([ours, np.ones(len(ours))]),
                   Camera(cam.K, cam.dist, np.eye(3), np.zeros(3), cam.image_size))
    np.testing.assert_allclose(back, uv, rtol=0, atol=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_undistort_round_trip_with_skew(seed):
    rng = np.random.default_rng(300 + seed)
    cam = random_camera(rng, skew=rng.uniform(-15, 15))
    X = points_in_view(rng, cam)
    pc = to_camera(X, cam)
    xy = undistort_points(project(X, cam), cam)
    np.testing.assert_allclose(xy, pc[:, :2] / pc[:, 2:], rtol=0, atol=1e-12)


def test_undistort_without_distortion_is_exact_and_nan_stays_nan():
    K = [[500, 3, 320], [0, 480, 240], [0, 0, 1]]
    cam = Camera(K, np.zeros(5), np.eye(3), np.zeros(3), (640, 480))
    uv = np.array([[320 + 3 * 0.5 + 500 * 0.2, 240 + 480 * 0.5], [np.nan, 1.0]])
    xy = undistort_points(uv, cam)
    np.testing.assert_allclose(xy[0], [0.2, 0.5], atol=1e-15)
    assert np.all(np.isnan(xy[1]))


def test_undistort_not_invertible_gives_nan():
    # strong barrel distortion folds back beyond r ~ 0.9: no inverse for pixels out there
    K = [[500, 0, 320], [0, 500, 240], [0, 0, 1]]
    cam = Camera(K, [-0.5, 0, 0, 0, 0], np.eye(3), np.zeros(3), (640, 480))
    xy = undistort_points([[320 + 500 * 0.9, 240], [320 + 500 * 0.1, 240]], cam)
    assert np.all(np.isnan(xy[0]))
    assert np.isfinite(xy[1]).all()


def test_rays_pass_through_the_points():
    rng = np.random.default_rng(11)
    cam = random_camera(rng, skew=4.0)
    X = points_in_view(rng, cam, 100)
    o, d = rays(project(X, cam), cam)
    np.testing.assert_allclose(o, np.broadcast_to(cam.center, o.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-14)
    v = X - o
    t = np.einsum("ij,ij->i", v, d)
    assert np.all(t > 0)  # in front of the camera
    np.testing.assert_allclose(o + t[:, None] * d, X, rtol=0, atol=1e-8)


def test_depth_in_camera():
    rng = np.random.default_rng(12)
    cam = random_camera(rng)
    X = points_in_view(rng, cam, 20)
    np.testing.assert_allclose(depth_in_camera(X, cam), to_camera(X, cam)[:, 2], atol=1e-12)
    # a point 250 mm along the optical axis (the third row of R, in world terms)
    np.testing.assert_allclose(depth_in_camera(cam.center + 250 * cam.R[2], cam), [250.0])
    np.testing.assert_allclose(depth_in_camera(cam.center - 250 * cam.R[2], cam), [-250.0])


def look_at(center, target, rng, skew=0.0):
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(rng.normal(size=3), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    cam = random_camera(rng, skew=skew)
    return Camera(cam.K, cam.dist, R, -R @ center, cam.image_size)


def three_cameras(rng):
    centers = [np.array([-300.0, 0, -700]), np.array([300.0, 50, -700]),
               np.array([0.0, 400, -600])]
    skews = [0.0, 2.0, -3.0]
    return [look_at(c, np.zeros(3), rng, skew=s) for c, s in zip(centers, skews, strict=True)]


@pytest.mark.parametrize("refine", [False, True])
def test_triangulate_noise_free(refine):
    rng = np.random.default_rng(21)
    cams = three_cameras(rng)
    X = rng.uniform(-100, 100, (200, 3))
    uvs = [project(X, c) for c in cams]
    np.testing.assert_allclose(triangulate(uvs, cams, refine=refine), X, rtol=0, atol=1e-6)
    np.testing.assert_allclose(triangulate(uvs[:2], cams[:2], refine=refine), X,
                               rtol=0, atol=1e-6)


def test_triangulate_missing_views():
    rng = np.random.default_rng(22)
    cams = three_cameras(rng)
    X = rng.uniform(-100, 100, (10, 3))
    uvs = [project(X, c) for c in cams]
    uvs[0][3] = np.nan  # point 3 seen by cameras 1 and 2 only
    uvs[1][5] = np.nan  # point 5 seen by camera 2 only
    uvs[2][5] = np.nan
    out = triangulate(uvs, cams)
    assert np.all(np.isnan(out[5]))
    keep = np.arange(10) != 5
    np.testing.assert_allclose(out[keep], X[keep], rtol=0, atol=1e-6)


def test_refinement_lowers_reprojection_error_with_noise():
    rng = np.random.default_rng(23)
    cams = three_cameras(rng)
    X = rng.uniform(-100, 100, (300, 3))
    uvs = [project(X, c) + rng.normal(0, 0.5, (300, 2)) for c in cams]

    def sse(P):
        return sum(np.sum((project(P, c) - u) ** 2, axis=1) for c, u in zip(cams, uvs, strict=True))

    lin = triangulate(uvs, cams, refine=False)
    ref = triangulate(uvs, cams, refine=True)
    e_lin, e_ref = sse(lin), sse(ref)
    assert np.all(e_ref <= e_lin + 1e-9)
    assert e_ref.sum() < e_lin.sum()
    # and the refined points are stationary: the gradient of the error vanishes
    g = sum(np.einsum("nki,nk->ni", project(ref, c, jacobian=True)[1], project(ref, c) - u)
            for c, u in zip(cams, uvs, strict=True))
    assert np.max(np.abs(g)) < 1e-6
    # noise of 0.5 px at ~700 mm and f ~ 800 px: errors about 1 mm,
    # for the linear estimate too (no pull towards far points)
    assert np.sqrt(np.mean(np.sum((ref - X) ** 2, axis=1))) < 2.0
    assert np.sqrt(np.mean(np.sum((lin - X) ** 2, axis=1))) < 2.0


def test_bad_shapes():
    cam = Camera(np.eye(3), np.zeros(5), np.eye(3), np.zeros(3), (1, 1))
    with pytest.raises(ValueError, match="shape"):
        project(np.zeros((4, 2)), cam)
    with pytest.raises(ValueError, match="at least 2"):
        triangulate([np.zeros((1, 2))], [cam])
