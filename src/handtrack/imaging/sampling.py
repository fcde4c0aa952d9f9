"""Sampling images at real-valued pixel coordinates.

Coordinates follow OpenCV: ``u`` is the column, ``v`` the row, and pixel
centres sit at integers, so the image covers ``-0.5 <= u <= W - 0.5`` and
``-0.5 <= v <= H - 0.5``. A point inside that extent is sampled with its
coordinates clamped to the pixel centres ``[0, W - 1] x [0, H - 1]`` (the
edge pixels extend to the image's border); a point outside it, or with a
non-finite coordinate, gets ``fill``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def clamp_coordinate(c, n):
    """``c`` clamped to ``[0, n - 1]``, or -1.0 when outside ``[-0.5, n - 0.5]``.

    NaN is outside. Internal helper for the samplers (numba).
    """
    if not (c >= -0.5 and c <= n - 0.5):
        return -1.0
    if c < 0.0:
        return 0.0
    if c > n - 1.0:
        return n - 1.0
    return c


@njit(cache=True, nogil=True)
def _bilinear_kernel(img, u, v, fill, out):
    h, w, nc = img.shape
    for i in range(u.shape[0]):
        x = clamp_coordinate(u[i], w)
        y = clamp_coordinate(v[i], h)
        if x < 0.0 or y < 0.0:
            for c in range(nc):
                out[i, c] = fill
            continue
        x0 = min(int(x), w - 2) if w > 1 else 0
        y0 = min(int(y), h - 2) if h > 1 else 0
        x1 = min(x0 + 1, w - 1)
        y1 = min(y0 + 1, h - 1)
        fx = x - x0
        fy = y - y0
        for c in range(nc):
            top = img[y0, x0, c] * (1.0 - fx) + img[y0, x1, c] * fx
            bot = img[y1, x0, c] * (1.0 - fx) + img[y1, x1, c] * fx
            out[i, c] = top * (1.0 - fy) + bot * fy


def sample_bilinear(image, u, v, fill=np.nan):
    """Bilinear samples of a grey or colour image at real pixel coordinates.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, C)
        Any real dtype.
    u, v : array_like, shape (N,) (or any shape, flattened)
        Column and row of each sample (pixels; pixel centres at integers).
    fill : float
        Value for samples outside the image's extent (see the module doc).

    Returns
    -------
    ndarray, shape (N,) for a grey image or (N, C), float64
    """
    img = np.asarray(image)
    if img.ndim not in (2, 3) or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"image must have shape (H, W) or (H, W, C), got {img.shape}")
    grey = img.ndim == 2
    img3 = img[:, :, None] if grey else img
    uu = np.ascontiguousarray(np.asarray(u, dtype=np.float64).ravel())
    vv = np.ascontiguousarray(np.asarray(v, dtype=np.float64).ravel())
    if uu.shape != vv.shape:
        raise ValueError(f"u and v must have the same size, got {uu.size} and {vv.size}")
    out = np.empty((uu.size, img3.shape[2]), dtype=np.float64)
    if img3.dtype.kind not in "uif":
        img3 = img3.astype(np.float64)
    _bilinear_kernel(np.ascontiguousarray(img3), uu, vv, float(fill), out)
    return out[:, 0] if grey else out
