"""Generic bilinear sampling at real-valued pixel coordinates."""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from handtrack.imaging.sampling import sample_bilinear


@pytest.mark.parametrize("dtype", [np.uint8, np.float32, np.float64])
def test_grey_matches_scipy_map_coordinates(dtype):
    rng = np.random.default_rng(0)
    img = (rng.uniform(0, 255, (30, 40))).astype(dtype)
    u, v = rng.uniform(0, 39, 300), rng.uniform(0, 29, 300)
    want = map_coordinates(img.astype(float), [v, u], order=1)
    got = sample_bilinear(img, u, v)
    assert got.shape == (300,)
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_colour_samples_each_channel():
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 1, (20, 25, 3))
    u, v = rng.uniform(0, 24, 100), rng.uniform(0, 19, 100)
    got = sample_bilinear(img, u, v)
    assert got.shape == (100, 3)
    for c in range(3):
        np.testing.assert_allclose(got[:, c], map_coordinates(img[..., c], [v, u], order=1),
                                   atol=1e-12)


def test_pixel_centres_and_border():
    img = np.arange(12.0).reshape(3, 4)
    # centres give the pixel; inside the half-pixel border the edge pixel
    got = sample_bilinear(img, [0, 3, 1.5, -0.5, 3.5, -0.6, 4.0, 1.0],
                          [0, 2, 1.0, 1.0, 2.5, 1.0, 1.0, np.nan])
    np.testing.assert_allclose(got[:5], [0, 11, 5.5, 4, 11])
    assert np.isnan(got[5:]).all()
    assert (sample_bilinear(img, [9.0], [9.0], fill=-1.0) == -1.0).all()


def test_bad_shapes():
    with pytest.raises(ValueError):
        sample_bilinear(np.zeros(5), [1.0], [1.0])
    with pytest.raises(ValueError):
        sample_bilinear(np.zeros((5, 5)), [1.0, 2.0], [1.0])
