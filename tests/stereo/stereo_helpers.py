"""Shared by the stereo tests: the report's projection written out as a reference."""

import numpy as np


def project(cam, X):
    """Pixel (u, v) of world points X (N, 3) in ``cam``: distortion, then K with skew."""
    Xc = np.einsum("nj,kj->nk", X, cam.R) + cam.T  # einsum: no BLAS threads
    x, y = Xc[:, 0] / Xc[:, 2], Xc[:, 1] / Xc[:, 2]
    k1, k2, p1, p2, k3 = cam.dist
    r2 = x * x + y * y
    rad = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    K = cam.K
    return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)
