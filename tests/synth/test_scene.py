"""The synthetic scene and its rendering: geometry, masks, cross-camera consistency."""

import cv2
import numpy as np
import pytest

from handtrack.camera.projection import project
from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.synth.motion import make_motion
from handtrack.synth.scene import HandShape, Scene, Wall, make_tiles
from handtrack.synth.trace import MAT_HAND, MAT_NONE, MAT_SLEEVE, MAT_WALL
from handtrack.synth.views import CameraView, make_rig


@pytest.fixture(scope="module")
def hand_setup():
    hand = default_hand()
    model = HandModel.full(hand)
    return hand, model, HandShape.from_hand(hand)


@pytest.fixture(scope="module")
def views():
    wall = Wall(0)
    return [CameraView(c, wall, noise=0.0) for c in make_rig(3, (320, 240))]


def _poses(model):
    out = []
    for name, frames in (("count", (0, 20, 40, 59)), ("pinch", (20,)), ("wave", (9, 27)),
                         ("mixed", (15, 45))):
        P = make_motion(name, 60, seed=1, model=model)
        out += [P[f] for f in frames]
    return out


def test_joints_are_inside_the_hand_and_project_onto_its_pixels(hand_setup, views):
    _, model, shape = hand_setup
    for pose in _poses(model):
        scene = Scene(shape, model, pose)
        d = scene.distances(scene.joints)
        assert np.all(d[:, 0] < -0.5), "every joint lies inside the hand's surface"
        for view in views:
            _, mask = view.render(scene)
            uv = np.rint(project(scene.joints, view.cam)).astype(int)
            w, h = view.cam.image_size
            assert np.all((uv >= 0) & (uv < [w, h]))
            on_hand = mask[uv[:, 1], uv[:, 0]]
            assert on_hand.all(), f"{view.cam.name}: joints {np.flatnonzero(~on_hand)} off"


def test_hand_pixels_lie_on_the_surface(hand_setup, views):
    _, model, shape = hand_setup
    pose = make_motion("count", 60, seed=0, model=model)[30]
    scene = Scene(shape, model, pose)
    view = views[0]
    rgb, mask, depth = view.render(scene, depth=True)
    assert 2000 < mask.sum() < 20000
    sel = mask.ravel()
    t = depth.ravel()[sel] / view.axis_cos[sel]
    X = view.origin + t[:, None] * view.dirs[sel]
    d = np.abs(scene.distances(X)[:, 0])
    # on the surface: refined hits where the ray meets it squarely; at grazing
    # silhouettes within a pixel's footprint
    geo, _ = scene.trace(view.origin, view.dirs, view.eps_rel, view.tiles, view.background)
    cos = -np.einsum("ij,ij->i", geo[sel, 2:5], view.dirs[sel])
    assert np.median(d) < 0.01
    assert d[cos > 0.3].max() < 0.02
    assert np.all(d < t / view.cam.K[0, 0])
    # and what is not hand is the sleeve or the wall, farther than the hand there
    wall_z = depth[~mask]
    assert np.isfinite(wall_z).all()


def test_culling_changes_nothing(hand_setup, views):
    """The tile and capsule culling give exactly what testing every primitive gives."""
    _, model, shape = hand_setup
    pose = make_motion("mixed", 30, seed=4, model=model)[20]
    scene = Scene(shape, model, pose)
    view = views[1]
    fast, rgb_fast = scene.trace(view.origin, view.dirs, view.eps_rel, view.tiles,
                                 view.background)
    full, rgb_full = scene.trace(view.origin, view.dirs, view.eps_rel, None, view.background)
    hit = fast[:, 1] != MAT_WALL
    assert hit.sum() > 1000
    np.testing.assert_array_equal(fast[:, 1], full[:, 1])
    np.testing.assert_allclose(fast[hit, 0], full[hit, 0], atol=0.05)
    np.testing.assert_allclose(rgb_fast, rgb_full, atol=2e-3)
    # and a coarser tiling too
    coarse, _ = scene.trace(view.origin, view.dirs, view.eps_rel,
                            make_tiles(view.dirs, view.cam.image_size, tile=64), view.background)
    np.testing.assert_array_equal(coarse[:, 1], full[:, 1])


def test_materials_and_colours(hand_setup, views):
    _, model, shape = hand_setup
    scene = Scene(shape, model, make_motion("open_close", 10, seed=0, model=model)[0])
    view = views[0]
    geo, rgb = scene.trace(view.origin, view.dirs, view.eps_rel, view.tiles, view.background)
    mat = geo[:, 1]
    assert set(np.unique(mat)) == {MAT_HAND, MAT_SLEEVE, MAT_WALL}
    assert not np.any(mat == MAT_NONE)
    skin = rgb[mat == MAT_HAND].mean(axis=0)
    assert skin[0] > skin[1] > skin[2]  # skin: red over green over blue
    wall = rgb[mat == MAT_WALL]
    skin_like = (wall[:, 0] > 1.15 * wall[:, 1]) & (wall[:, 0] > 1.3 * wall[:, 2])
    assert skin_like.mean() < 0.01  # the background is not skin coloured
    sleeve = rgb[mat == MAT_SLEEVE].mean(axis=0)
    assert sleeve[2] > sleeve[0]  # a blue sleeve
    # the normals face the camera on what it sees, except on the silhouette
    # (rays passing within the hit tolerance of the surface)
    facing = np.einsum("ij,ij->i", geo[:, 2:5], view.dirs)
    w, h = view.cam.image_size
    hand = (mat == MAT_HAND).reshape(h, w)
    away = (hand & (facing > 0).reshape(h, w))
    inner = cv2.erode(hand.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert away.sum() < 0.05 * hand.sum()
    assert not np.any(away & inner)
    assert facing.reshape(h, w)[hand].max() < 0.3


def _ncc(a, b):
    a = a - a.mean()
    b = b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


def test_skin_texture_matches_across_cameras(hand_setup):
    """A palm point seen by both cameras: its patches correlate; shifted ones do not."""
    _, model, shape = hand_setup
    wall = Wall(0)
    cams = make_rig(2, (640, 480))
    v0, v1 = (CameraView(c, wall, noise=0.0) for c in cams)
    scene = Scene(shape, model, make_motion("open_close", 10, seed=0, model=model)[0])
    g0, g1 = (v.render(scene, depth=True) for v in (v0, v1))
    grey0, grey1 = (g[0].astype(float).mean(axis=2) for g in (g0, g1))
    X = scene.joints[[0, 9]].mean(axis=0)  # inside the palm, between wrist and middle MCP
    u, v = np.rint(project(X[None], cams[0])[0]).astype(int)
    assert g0[1][v, u]
    z = g0[2][v, u]
    k = v * 640 + u
    P = v0.origin + z / v0.axis_cos[k] * v0.dirs[k]  # the surface point seen there
    u1, v1_ = project(P[None], cams[1])[0]
    r = 7
    a = grey0[v - r:v + r + 1, u - r:u + r + 1]
    assert a.std() > 4.0  # texture, not a flat patch
    scores = {}
    for du in range(-8, 9):
        uu, vv = int(round(u1)) + du, int(round(v1_))
        scores[du] = _ncc(a, grey1[vv - r:vv + r + 1, uu - r:uu + r + 1])
    assert scores[0] > 0.85
    assert max(scores[du] for du in scores if abs(du) >= 4) < 0.75
    assert max(scores, key=scores.get) in (-1, 0, 1)
