"""Distance from any point to a cloud: the E2 term's lookup (report 4).

Two interchangeable fields, both called as ``field(X) -> (d, grad)``:

* :class:`DistanceMap` -- the report's precomputed map: the Euclidean
  distance transform (Danielsson's algorithm; here
  :func:`scipy.ndimage.distance_transform_edt`, the exact EDT) of the cloud's
  voxel occupancy on a grid around the cloud, read back by trilinear
  interpolation. The gradient returned is the exact derivative of that
  interpolant, so residuals and Jacobians are consistent.
* :class:`NearestCloudPoint` -- the exact distance to the nearest cloud point,
  from a grid of cells (:class:`handtrack.cloud.nearest.NearestGrid`, built
  ~10x faster than a k-d tree); the gradient is the unit vector from that
  point.

>>> field = DistanceMap.from_points(cloud, voxel_mm=2.5)
>>> d, grad = field(X)          # (M,) mm, (M, 3)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import ndimage

from handtrack.cloud.nearest import NearestGrid


@njit(cache=True, fastmath=True, nogil=True)
def _trilinear(X, grid, origin, voxel, out_d, out_g):
    """Trilinear value and gradient of ``grid`` (voxel centres) at ``X``.

    Points outside the grid are clamped to its box; the distance from the
    point to the box is added (gradient: the unit vector out of the box).
    """
    nx, ny, nz = grid.shape
    inv = 1.0 / voxel
    hx = nx - 1.0
    hy = ny - 1.0
    hz = nz - 1.0
    for m in range(X.shape[0]):
        ux = (X[m, 0] - origin[0]) * inv
        uy = (X[m, 1] - origin[1]) * inv
        uz = (X[m, 2] - origin[2]) * inv
        ex = 0.0
        ey = 0.0
        ez = 0.0
        if ux < 0.0:
            ex = ux * voxel
            ux = 0.0
        elif ux > hx:
            ex = (ux - hx) * voxel
            ux = hx
        if uy < 0.0:
            ey = uy * voxel
            uy = 0.0
        elif uy > hy:
            ey = (uy - hy) * voxel
            uy = hy
        if uz < 0.0:
            ez = uz * voxel
            uz = 0.0
        elif uz > hz:
            ez = (uz - hz) * voxel
            uz = hz
        i0 = min(int(ux), nx - 2)
        j0 = min(int(uy), ny - 2)
        k0 = min(int(uz), nz - 2)
        fx = ux - i0
        fy = uy - j0
        fz = uz - k0
        c000 = grid[i0, j0, k0]
        c100 = grid[i0 + 1, j0, k0]
        c010 = grid[i0, j0 + 1, k0]
        c110 = grid[i0 + 1, j0 + 1, k0]
        c001 = grid[i0, j0, k0 + 1]
        c101 = grid[i0 + 1, j0, k0 + 1]
        c011 = grid[i0, j0 + 1, k0 + 1]
        c111 = grid[i0 + 1, j0 + 1, k0 + 1]
        # along x
        c00 = c000 + fx * (c100 - c000)
        c10 = c010 + fx * (c110 - c010)
        c01 = c001 + fx * (c101 - c001)
        c11 = c011 + fx * (c111 - c011)
        # along y
        c0 = c00 + fy * (c10 - c00)
        c1 = c01 + fy * (c11 - c01)
        d = c0 + fz * (c1 - c0)
        gz = (c1 - c0) * inv
        gy = ((1.0 - fz) * (c10 - c00) + fz * (c11 - c01)) * inv
        gx = ((1.0 - fz) * ((1.0 - fy) * (c100 - c000) + fy * (c110 - c010))
              + fz * ((1.0 - fy) * (c101 - c001) + fy * (c111 - c011))) * inv
        extra2 = ex * ex + ey * ey + ez * ez
        if extra2 > 0.0:
            # d = map(clamped X) + |X - clamped X|; a clamped axis only moves the second part
            e = math.sqrt(extra2)
            d += e
            if ex != 0.0:
                gx = ex / e
            if ey != 0.0:
                gy = ey / e
            if ez != 0.0:
                gz = ez / e
        out_d[m] = d
        out_g[m, 0] = gx
        out_g[m, 1] = gy
        out_g[m, 2] = gz


def _as_points(points) -> np.ndarray:
    P = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    if P.shape[0] == 0:
        raise ValueError("the cloud is empty")
    return P


class DistanceMap:
    """A voxel map of the distance to a cloud, trilinearly interpolated.

    Parameters
    ----------
    dist : ndarray, shape (nx, ny, nz)
        Distance (mm) at each voxel centre.
    origin : ndarray, shape (3,)
        World position of voxel ``(0, 0, 0)``'s centre (mm).
    voxel_mm : float
        Voxel edge (mm).
    """

    def __init__(self, dist, origin, voxel_mm: float):
        self.dist = np.ascontiguousarray(dist, dtype=np.float64)
        self.origin = np.asarray(origin, dtype=np.float64).reshape(3)
        self.voxel_mm = float(voxel_mm)
        if min(self.dist.shape) < 2:
            raise ValueError("a distance map needs at least 2 voxels along each axis")

    @classmethod
    def from_points(cls, points, voxel_mm: float = 2.5, margin_mm: float = 20.0) -> "DistanceMap":
        """The distance map of a cloud (report 4: Danielsson's distance).

        Parameters
        ----------
        points : array_like, shape (N, 3)
            The cloud (mm).
        voxel_mm : float
            Voxel edge (mm).
        margin_mm : float
            The grid covers the cloud's bounding box grown by this much;
            farther points get the box's value plus their distance to it.

        Returns
        -------
        DistanceMap
            Voxels holding a cloud point are 0, the others hold the distance
            (mm) from their centre to the nearest such voxel's centre.
        """
        P = _as_points(points)
        lo = P.min(axis=0) - margin_mm
        hi = P.max(axis=0) + margin_mm
        shape = np.maximum(np.ceil((hi - lo) / voxel_mm).astype(int) + 1, 2)
        idx = np.floor((P - lo) / voxel_mm + 0.5).astype(np.intp)
        idx = np.minimum(idx, shape - 1)
        free = np.ones(tuple(shape), dtype=bool)
        free[idx[:, 0], idx[:, 1], idx[:, 2]] = False
        dist = ndimage.distance_transform_edt(free, sampling=voxel_mm)
        return cls(dist, lo, voxel_mm)

    @property
    def shape(self) -> tuple:
        return self.dist.shape

    def __call__(self, X):
        """Distance (M,) in mm and its gradient (M, 3) at world points ``X``."""
        X = np.ascontiguousarray(np.asarray(X, dtype=np.float64).reshape(-1, 3))
        d = np.empty(X.shape[0])
        g = np.empty((X.shape[0], 3))
        _trilinear(X, self.dist, self.origin, self.voxel_mm, d, g)
        return d, g

    def distance(self, X) -> np.ndarray:
        """Distance (M,) in mm alone."""
        return self(X)[0]


class NearestCloudPoint:
    """Exact distance to the nearest point of a cloud.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        The cloud (mm).
    """

    def __init__(self, points):
        self.points = _as_points(points)
        # a grid of cells builds ~10x faster than a k-d tree and queries as fast near the cloud
        self.grid = NearestGrid(self.points, cells_per_point=1.0)

    def __call__(self, X):
        """Distance (M,) in mm and its gradient (M, 3): the unit vector from the nearest point."""
        return self.grid.distance_and_direction(X)

    def distance(self, X) -> np.ndarray:
        """Distance (M,) in mm alone (no directions: the residual-only evaluations)."""
        return self.grid.query(X)[0]


def make_field(points, mode: str = "edt", voxel_mm: float = 2.5, margin_mm: float = 20.0):
    """The distance field of a cloud: ``'edt'`` (:class:`DistanceMap`) or ``'nearest'``.

    ``'kdtree'`` is accepted for ``'nearest'`` (its name when a k-d tree did it).
    """
    if mode == "edt":
        return DistanceMap.from_points(points, voxel_mm=voxel_mm, margin_mm=margin_mm)
    if mode in ("nearest", "kdtree"):
        return NearestCloudPoint(points)
    raise ValueError(f"unknown distance mode {mode!r}: expected 'edt' or 'nearest'")
