"""The fast display: ellipsoid meshes, exact projected outlines, overlays, the 3D view."""

import cv2
import numpy as np
import pytest
from render_fixtures import camera, hand_pose, pixel_rays, ray_ellipsoids, true_mask

from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.render.ellipsoids import (
    SKELETON_EDGES,
    draw_model,
    ellipsoid_mesh,
    ellipsoid_outlines,
    icosphere,
    ortho_view,
    projected_ellipses,
    render_ortho,
    silhouette_mask,
)
from handtrack.render.surface import boundary_edges


@pytest.fixture(scope="module")
def model():
    return HandModel.full(default_hand())


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


@pytest.mark.parametrize("s, nv", [(0, 12), (1, 42), (2, 162)])
def test_icosphere(s, nv):
    v, f = icosphere(s)
    assert v.shape == (nv, 3) and f.shape == (20 * 4 ** s, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    assert boundary_edges(f) == 0
    assert len(v) - 3 * len(f) // 2 + len(f) == 2  # Euler: a sphere
    # outward winding: positive volume, approaching the ball's 4/3 pi
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    assert 0.6 * 4 / 3 * np.pi < vol < 4 / 3 * np.pi


def test_ellipsoid_mesh_lies_on_the_model_ellipsoids(model):
    a = hand_pose(model, 2)
    v, f, n, part = ellipsoid_mesh(model, a, subdivisions=1)
    st = model.pose(a)
    H = model.arch.ell_half
    # into each ellipsoid's own frame through the model's world_to_local
    loc = np.einsum("nij,nj->ni", st.world_to_local[part], v - st.centers[part]) / H[part]
    np.testing.assert_allclose(np.linalg.norm(loc, axis=1), 1.0, atol=1e-9)
    assert v.shape == (16 * 42, 3) and f.max() == len(v) - 1
    # normals: the quadric's gradient direction
    g = np.einsum("nji,nj->ni", st.world_to_local[part], loc / H[part])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    np.testing.assert_allclose(n, g, atol=1e-9)


def test_sphere_on_axis_projects_to_the_right_circle():
    r, dist = 20.0, 300.0
    m, M, ok = projected_ellipses([[0.0, 0.0, dist]], [np.eye(3)], [[r, r, r]], np.eye(3),
                                  np.zeros(3))
    assert ok[0]
    np.testing.assert_allclose(m[0], 0.0, atol=1e-15)
    rho = r / np.sqrt(dist ** 2 - r ** 2)  # tangent of the cone's half angle
    np.testing.assert_allclose(M[0], rho ** 2 * np.eye(2), rtol=1e-12)


def test_ellipsoid_behind_or_around_the_camera_is_not_drawn():
    c = [[0, 0, -100.0], [0, 0, 5.0], [0, 0, 100.0]]
    _, _, ok = projected_ellipses(c, [np.eye(3)] * 3, [[10.0, 10, 10]] * 3, np.eye(3),
                                  np.zeros(3))
    assert ok.tolist() == [False, False, True]


def test_outlines_match_opencv_projection_of_the_surface(model):
    """The conic outline, distorted, against cv2.projectPoints of dense surface points."""
    R = cv2.Rodrigues(np.array([0.1, -0.2, 0.05]))[0]
    cam = camera((640, 480), f=520.0, dist=(-0.25, 0.08, 0.001, -0.0015, 0.01), R=R,
                 T=(5.0, -10.0, 20.0))
    a = hand_pose(model, 1)
    polys, depth, ok = ellipsoid_outlines(model, a, cam, n=256)
    assert ok.all()
    C, A, H = model.ellipsoids(a)
    sv, _ = icosphere(5)
    rvec = cv2.Rodrigues(cam.R)[0]
    for e in range(len(C)):
        X = C[e] + (sv * H[e]) @ A[e].T
        uv = cv2.projectPoints(X, rvec, cam.T, cam.K, cam.dist)[0].reshape(-1, 2)
        hull = cv2.convexHull(uv.astype(np.float32))
        poly = polys[e].astype(np.float32)
        a_hull, a_poly = cv2.contourArea(hull), cv2.contourArea(poly)
        assert a_poly == pytest.approx(a_hull, rel=0.01)
        # every vertex of the outline lies on the hull's boundary (within 0.2 px)
        dist_px = [abs(cv2.pointPolygonTest(hull, (float(p[0]), float(p[1])), True))
                   for p in poly[::8]]
        assert max(dist_px) < 0.2
        assert depth[e] == pytest.approx((cam.R @ C[e] + cam.T)[2])


@pytest.mark.parametrize("dist", [(0, 0, 0, 0, 0), (-0.2, 0.05, 0.001, 0.0, 0.0)])
def test_silhouette_matches_ray_cast_ellipsoids(model, dist):
    cam = camera((320, 240), dist=dist)
    a = hand_pose(model, 1)
    ours = silhouette_mask(model, a, cam)
    truth = true_mask(model, a, cam)
    assert truth.sum() > 3000
    assert _iou(ours, truth) > 0.95


def test_projected_model_lands_on_the_hand_seen_by_the_fit(model):
    """IoU with the metaball surface itself, ray-cast by sphere tracing model.distance."""
    cam = camera((240, 180), dist=(-0.1, 0.0, 0.0, 0.0, 0.0))
    a = hand_pose(model, 2)
    o, d = pixel_rays(cam)
    C, A, H = model.ellipsoids(a)
    bound = np.linalg.norm(C - C.mean(0), axis=1).max() + H.max() + 10
    # start each ray on the bounding sphere (skip those missing it)
    oc = o - C.mean(0)
    b = np.einsum("ij,ij->i", oc, d)
    disc = b * b - (np.einsum("ij,ij->i", oc, oc) - bound ** 2)
    t = np.where(disc > 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
    t_end = np.where(disc > 0, -b + np.sqrt(np.maximum(disc, 0)), -np.inf)
    live = np.nonzero(disc > 0)[0]
    hit = np.zeros(len(d), bool)
    for _ in range(80):
        if not len(live):
            break
        dd = model.distance(o[live] + t[live, None] * d[live], a)
        hit[live[dd < 0.05]] = True
        t[live] += np.maximum(dd, 0.05) * 0.9
        live = live[(dd >= 0.05) & (t[live] < t_end[live])]
    metaball = hit.reshape(cam.image_size[1], cam.image_size[0])
    ours = silhouette_mask(model, a, cam)
    assert metaball.sum() > 1500
    assert (ours & metaball).sum() / ours.sum() >= 0.9  # the silhouette inside the hand
    assert _iou(ours, metaball) >= 0.9


def test_draw_model_paints_the_silhouette_and_leaves_the_rest(model):
    cam = camera((320, 240))
    a = hand_pose(model, 0)
    img = np.full((240, 320, 3), 100, np.uint8)
    out = draw_model(img, model, a, cam, alpha=0.5, outline=False, skeleton=False)
    assert np.array_equal(img, np.full((240, 320, 3), 100, np.uint8))  # input untouched
    mask = silhouette_mask(model, a, cam)
    changed = np.any(np.abs(out.astype(int) - img) > 2, axis=2)  # AA may touch a level
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    outer = ~cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert changed[inner].mean() > 0.99
    assert not changed[outer].any()
    # with the skeleton: the wrist joint's pixel is drawn
    from handtrack.camera.projection import project

    out2 = draw_model(img, model, a, cam, alpha=0.0, outline=False, skeleton=True)
    u, v = np.round(project(model.joints(a)[:1], cam)[0]).astype(int)
    assert np.any(out2[v, u] != 100)


def test_skeleton_edges_form_the_hand_tree():
    assert len(SKELETON_EDGES) == 20
    children = {c for _, c in SKELETON_EDGES}
    assert children == set(range(1, 21))
    assert sum(p == 0 for p, _ in SKELETON_EDGES) == 5  # wrist -> cmc and the four mcps


def test_orthographic_view_matches_ray_cast(model):
    a = hand_pose(model, 1)
    C, A, H = model.ellipsoids(a)
    view = ortho_view(model.joints(a), size=(300, 240), direction=(0.3, -0.2, 1.0),
                      down=(0, 1, 0))
    # parallel rays through every pixel centre
    w, h = view.size
    u, v = np.meshgrid(np.arange(w) + 0.0, np.arange(h) + 0.0)
    q = np.stack([(u.ravel() - w / 2) / view.scale, (v.ravel() - h / 2) / view.scale], 1)
    o = view.center + q @ view.R[:2] - 1000 * view.R[2]
    d = np.broadcast_to(view.R[2], o.shape)
    truth = np.isfinite(ray_ellipsoids(o, d, C, A, H)).reshape(h, w)
    img = render_ortho(view, model, a)
    drawn = np.any(np.abs(img.astype(int) - 255) > 60, axis=2)  # over half covered
    assert truth.sum() > 1500
    assert (truth & ~drawn).sum() < 0.01 * truth.sum()
    assert _iou(drawn, truth) > 0.93  # the rest: the antialiased rim, the skeleton's tips
    # projecting a point: scale * R[:2] (X - centre) + size / 2
    uv, depth = view.project(view.center + 10 * view.R[0] + 5 * view.R[2])
    np.testing.assert_allclose(uv[0], [w / 2 + 10 * view.scale, h / 2], atol=1e-9)
    assert depth[0] == pytest.approx(5.0)
