"""A camera turned 90 degrees with its image: what makes a vertical stereo pair horizontal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handtrack.camera.camera import Camera, rotated_bayer, rotated_camera
from handtrack.camera.projection import project
from handtrack.imaging.bayer import mosaic


def test_turned_camera_projects_to_the_turned_pixels():
    rng = np.random.default_rng(1)
    cam = Camera(K=[[700, 0, 322.5], [0, 705, 240.2], [0, 0, 1]],
                 dist=[-0.1, 0.02, 0.001, -0.002, 0.01],
                 R=Rotation.from_rotvec([0.1, -0.2, 0.05]).as_matrix(), T=[10, -20, 30],
                 image_size=(640, 480), bayer="RGGB")
    X = rng.normal(0, 60, (200, 3)) + [0, 0, 500]
    uv = project(X, cam)
    turned = rotated_camera(cam)
    assert turned.image_size == (480, 640)
    np.testing.assert_allclose(project(X, turned), np.c_[479 - uv[:, 1], uv[:, 0]], atol=1e-9)
    np.testing.assert_allclose(turned.center, cam.center, atol=1e-9)


@pytest.mark.parametrize("pattern", ["RGGB", "BGGR", "GRBG", "GBRG"])
@pytest.mark.parametrize("height", [6, 7])
def test_turned_mosaic_has_the_turned_pattern(pattern, height):
    rgb = np.random.default_rng(2).integers(0, 256, (height, 8, 3)).astype(np.uint8)
    turned_raw = np.rot90(mosaic(rgb, pattern), -1)
    raw_of_turned = mosaic(np.ascontiguousarray(np.rot90(rgb, -1)),
                           rotated_bayer(pattern, height))
    np.testing.assert_array_equal(turned_raw, raw_of_turned)


def test_a_skewed_camera_cannot_be_turned():
    cam = Camera(K=[[700, 2.0, 320], [0, 700, 240], [0, 0, 1]], dist=np.zeros(5), R=np.eye(3),
                 T=np.zeros(3), image_size=(640, 480))
    with pytest.raises(ValueError, match="skew"):
        rotated_camera(cam)
