"""Distances to an ellipsoid: the report's ``d3`` (report 3.3), and two smooth ones.

For a point ``p`` in the ellipsoid's own frame (centre at the origin, axes
along x, y, z with half lengths ``a, b, c``), let ``q = |p / (a, b, c)|``:

* outside (``q >= 1``): ``d2 = |p| (1 - 1/q)``, the signed distance from the
  point to ``I``, the intersection of the segment centre -> point with the
  surface;
* inside (``q < 1``): ``(q - 1) r`` with ``r = min(a, b, c)``: the ellipsoid
  seen as a sphere, 0 on the surface and ``-r`` at the centre.

Both branches are 0 on the surface, so ``d3`` is continuous; its gradient is
analytic everywhere except at the centre and on the surface's crease between
the branches: on the surface it is ``|p| grad q`` from outside and
``r grad q`` from inside, a jump by ``|p| / r`` (up to the ratio of the
longest to the shortest half axis), and inside points are penalised
``r / |p|`` as much as outside ones.

Two distances smooth across the surface, with one formula inside and out
(negative inside, the same sign behaviour on both sides):

* ``radial``: ``|p| (1 - 1/q)`` everywhere, the signed distance along the ray
  from the centre (``d3``'s outside branch carried inside; ``-|p|/q``, the
  ray's radius, at the centre);
* ``sampson``: ``(q - 1) / |grad q| = q (q - 1) / |p / h^2|``, the first-order
  (Sampson) approximation of the Euclidean distance: exact on a sphere, its
  gradient the unit normal on the surface (``d3``'s and ``radial``'s is
  ``|p| grad q``, longer than 1 where the surface is oblique to the ray).

:data:`DISTANCES` names them; the kernels take their index (``kind``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: The distances, by their ``kind`` index.
DISTANCES: tuple[str, ...] = ("d3", "radial", "sampson")


@njit(cache=True, inline="always")
def distance_local(px, py, pz, ha, hb, hc, r, kind):
    """A distance of :data:`DISTANCES` and its gradient for one point in the ellipsoid's frame.

    Parameters
    ----------
    px, py, pz : float
        The point in the ellipsoid's frame (mm).
    ha, hb, hc : float
        Half axes (mm).
    r : float
        The smallest half axis (mm).
    kind : int
        0 ``d3``, 1 ``radial``, 2 ``sampson``.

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
    wx = ux / ha
    wy = uy / hb
    wz = uz / hc
    if kind == 2:
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        d = q * (q - 1.0) / wn
        a = (2.0 * q - 1.0) / (q * wn)
        c = q * (q - 1.0) / (wn * wn * wn)
        return (d, a * wx - c * wx / ha / ha, a * wy - c * wy / hb / hb,
                a * wz - c * wz / hc / hc)
    dqx = wx / q
    dqy = wy / q
    dqz = wz / q
    if q >= 1.0 or kind == 1:
        n = math.sqrt(px * px + py * py + pz * pz)
        f = 1.0 - 1.0 / q
        d = n * f
        s = n / q2
        inv_n = 1.0 / n
        return (d, px * inv_n * f + s * dqx, py * inv_n * f + s * dqy,
                pz * inv_n * f + s * dqz)
    return (q - 1.0) * r, r * dqx, r * dqy, r * dqz


@njit(cache=True, inline="always")
def d3_local(px, py, pz, ha, hb, hc, r):
    """``d3`` and its gradient for one point in the ellipsoid's frame
    (:func:`distance_local` of kind 0)."""
    return distance_local(px, py, pz, ha, hb, hc, r, 0)


@njit(cache=True, nogil=True)
def _d3_batch(p, h, out_d, out_g, kind):
    r = min(h[0], min(h[1], h[2]))
    for i in range(p.shape[0]):
        d, gx, gy, gz = distance_local(p[i, 0], p[i, 1], p[i, 2], h[0], h[1], h[2], r, kind)
        out_d[i] = d
        out_g[i, 0] = gx
        out_g[i, 1] = gy
        out_g[i, 2] = gz


def ellipsoid_distance(points, half_axes, distance: str = "d3"):
    """A distance (default ``d3``) of points given in the ellipsoid's own frame.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Points in the ellipsoid's frame (mm).
    half_axes : array_like, shape (3,)
        Half axis lengths (mm), all positive.
    distance : {'d3', 'radial', 'sampson'}
        See the module's notes.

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
    _d3_batch(p, h, d, g, distance_kind(distance))
    return d, g


def distance_kind(distance: str) -> int:
    """The kernels' index of a distance of :data:`DISTANCES` (ValueError if unknown)."""
    if distance not in DISTANCES:
        raise ValueError(f"unknown distance {distance!r}; one of {', '.join(DISTANCES)}")
    return DISTANCES.index(distance)
