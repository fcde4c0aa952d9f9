"""The depth camera: points on the true surfaces, depth noise as specified, holes."""

import numpy as np
import pytest

from handtrack.io.hand_file import default_hand
from handtrack.model.hand_model import HandModel
from handtrack.synth.motion import make_motion
from handtrack.synth.scene import WALL_Z, HandShape, Scene, Wall
from handtrack.synth.trace import MAT_HAND, MAT_SLEEVE, MAT_WALL
from handtrack.synth.views import DepthSensor


@pytest.fixture(scope="module")
def capture():
    hand = default_hand()
    model = HandModel.full(hand)
    scene = Scene(HandShape.from_hand(hand), model,
                  make_motion("count", 40, seed=0, model=model)[15])
    sensor = DepthSensor(size=(160, 120), wall=Wall(0))
    rng = np.random.default_rng(0)
    return scene, sensor, sensor.capture(scene, rng)


def test_true_points_lie_on_the_hand_sleeve_and_wall(capture):
    scene, sensor, (pts, col, mat, true) = capture
    assert set(np.unique(mat)) == {MAT_HAND, MAT_SLEEVE, MAT_WALL}
    d = scene.distances(true)
    hand = mat == MAT_HAND
    assert hand.sum() > 500
    assert np.median(np.abs(d[hand, 0])) < 0.01
    assert np.abs(d[mat == MAT_SLEEVE, 1]).max() < 0.2
    np.testing.assert_allclose(true[mat == MAT_WALL, 2], WALL_Z, atol=1e-6)


def test_depth_noise_grows_with_depth(capture):
    """Along the ray, sigma = 1 mm at 400 mm, growing as depth squared."""
    _, sensor, (pts, _, mat, true) = capture
    along = np.linalg.norm(pts - sensor.position, axis=1) \
        - np.linalg.norm(true - sensor.position, axis=1)
    z_true = (true - sensor.position) @ sensor.direction
    for sel in (mat == MAT_HAND, mat == MAT_WALL):
        z = z_true[sel]
        # the depth error (along the optical axis) over its expected sigma
        cos = ((true[sel] - sensor.position) @ sensor.direction) \
            / np.linalg.norm(true[sel] - sensor.position, axis=1)
        ratio = along[sel] * cos / (z / 400.0) ** 2
        assert abs(ratio.std() - 1.0) < 0.1
        assert abs(ratio.mean()) < 0.1
    # the wall (farther) is noisier than the hand, in mm
    assert np.std(along[mat == MAT_WALL]) > 2.5 * np.std(along[mat == MAT_HAND])


def test_holes_and_colours(capture):
    _, sensor, (pts, col, mat, _) = capture
    w, h = sensor.size
    # 3 % of pixels dropped at random, patches, and grazing surfaces
    assert 0.80 * w * h < len(pts) < 0.975 * w * h
    assert col.dtype == np.uint8 and col.shape == pts.shape
    skin = col[mat == MAT_HAND].astype(float).mean(axis=0)
    assert skin[0] > skin[1] > skin[2]
    wall = col[mat == MAT_WALL].astype(float).mean(axis=0)
    assert wall[2] > wall[0]  # a blue-green wall, not skin


def test_capture_is_deterministic_given_the_generator(capture):
    scene, sensor, (pts, *_) = capture
    again = sensor.capture(scene, np.random.default_rng(0))[0]
    np.testing.assert_array_equal(pts, again)
    other = sensor.capture(scene, np.random.default_rng(1))[0]
    assert len(other) != len(pts) or np.abs(other - pts).max() > 0
