"""The report's distance to an ellipsoid, ``d3`` (report 3.3), in 3D.

For a point ``p`` in the ellipsoid's own frame (centre at the origin, axes
along x, y, z with half lengths ``a, b, c``), let ``q = |p / (a, b, c)|``:

* outside (``q >= 1``): ``d2 = |p| (1 - 1/q)``, the signed distance from the
  point to ``I``, the intersection of the segment centre -> point with the
  surface;
* inside (``q < 1``): ``(q - 1) r`` with ``r = min(a, b, c)``: the ellipsoid
  seen as a sphere, 0 on the surface and ``-r`` at the centre.

Both branches are 0 on the surface, so ``d3`` is continuous; its gradient is
analytic everywhere except at the centre and on the surface's crease between
the branches.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def d3_local(px, py, pz, ha, hb, hc, r):
    """``d3`` and its gradient for one point in the ellipsoid's frame.

    Parameters
    ----------
    px, py, pz : float
        The point in the ellipsoid's frame (mm).
    ha, hb, hc : float
        Half axes (mm).
    r : float
        The smallest half axis (mm).

    Returns
    -------
    d, gx, gy, gz : float
        Signed distance (mm) and its gradient with respect to the point.
    """
    ux = px / ha
    uy = py / hb
    uz = pz / hc
    q2 = ux * ux + uy * uy + uz * uz
    q = math.sqrt(q2)
    if q < 1e-12:
        return -r, 0.0, 0.0, 0.0
    # grad q = (p / h^2) / q
    dqx = ux / ha / q
    dqy = uy / hb / q
    dqz = uz / hc / q
    if q >= 1.0:
        n = math.sqrt(px * px + py * py + pz * pz)
        f = 1.0 - 1.0 / q
        d = n * f
        s = n / q2
        inv_n = 1.0 / n
        return (d, px * inv_n * f + s * dqx, py * inv_n * f + s * dqy,
                pz * inv_n * f + s * dqz)
    return (q - 1.0) * r, r * dqx, r * dqy, r * dqz


@njit(cache=True)
def _d3_batch(p, h, out_d, out_g):
    r = min(h[0], min(h[1], h[2]))
    for i in range(p.shape[0]):
        d, gx, gy, gz = d3_local(p[i, 0], p[i, 1], p[i, 2], h[0], h[1], h[2], r)
        out_d[i] = d
        out_g[i, 0] = gx
        out_g[i, 1] = gy
        out_g[i, 2] = gz


def ellipsoid_distance(points, half_axes):
    """``d3`` of points given in the ellipsoid's own frame.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Points in the ellipsoid's frame (mm).
    half_axes : array_like, shape (3,)
        Half axis lengths (mm), all positive.

    Returns
    -------
    d : ndarray, shape (N,)
        Signed distance estimate (mm): negative inside, 0 on the surface.
    grad : ndarray, shape (N, 3)
        Its gradient with respect to the point.
    """
    p = np.ascontiguousarray(np.atleast_2d(points), dtype=np.float64)
    h = np.ascontiguousarray(half_axes, dtype=np.float64).reshape(3)
    if np.any(h <= 0):
        raise ValueError("half axes must be positive")
    d = np.empty(p.shape[0])
    g = np.empty((p.shape[0], 3))
    _d3_batch(p, h, d, g)
    return d, g
