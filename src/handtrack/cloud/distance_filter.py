"""Filter a cloud by its distance to the previous frame's hand (report 2.3).

"Points that are more far than a distance d_max from the hand position at the
previous frame are removed": the tracker samples the surface of the previous
pose's model and keeps the cloud points within ``d_max`` (mm) of any sample.
Even a generous d_max (about 10 cm) removes most of the background.

The samples are binned in a grid of cells ``d_max`` wide, so only the 27 cells
around a point can hold a sample within ``d_max``; a point is accepted at the
first such sample. This is exact, and several times faster than a k-d tree
query when most points are near the hand or far from it (a k-d tree,
:class:`scipy.spatial.cKDTree`, takes over when the grid would be too large).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

__all__ = ["within_distance"]

_MAX_CELLS = 1 << 22


@njit(cache=True, nogil=True)
def _grid_within(points, samples, origin, h, dims, d2max):
    nx, ny, nz = dims[0], dims[1], dims[2]
    m = samples.shape[0]
    cell = np.empty(m, np.int64)
    for j in range(m):
        ix = int(np.floor((samples[j, 0] - origin[0]) / h))
        iy = int(np.floor((samples[j, 1] - origin[1]) / h))
        iz = int(np.floor((samples[j, 2] - origin[2]) / h))
        cell[j] = (iz * ny + iy) * nx + ix
    order = np.argsort(cell)
    ncell = nx * ny * nz
    start = np.zeros(ncell + 1, np.int64)
    for j in range(m):
        start[cell[j] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    sx = samples[order, 0].copy()
    sy = samples[order, 1].copy()
    sz = samples[order, 2].copy()
    n = points.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        ix = int(np.floor((px - origin[0]) / h))
        iy = int(np.floor((py - origin[1]) / h))
        iz = int(np.floor((pz - origin[2]) / h))
        if ix < -1 or iy < -1 or iz < -1 or ix > nx or iy > ny or iz > nz:
            continue
        found = False
        for cz in range(max(iz - 1, 0), min(iz + 2, nz)):
            for cy in range(max(iy - 1, 0), min(iy + 2, ny)):
                base = (cz * ny + cy) * nx
                for cx in range(max(ix - 1, 0), min(ix + 2, nx)):
                    c = base + cx
                    for k in range(start[c], start[c + 1]):
                        dx = sx[k] - px
                        dy = sy[k] - py
                        dz = sz[k] - pz
                        if dx * dx + dy * dy + dz * dz <= d2max:
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                break
        out[i] = found
    return out


def within_distance(points, surface_points, d_max: float = 100.0,
                    workers: int = 1) -> np.ndarray:
    """Which points lie within ``d_max`` of a set of surface samples.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        The cloud (mm).
    surface_points : ndarray, shape (M, 3)
        Samples of the previous hand's surface (mm).
    d_max : float
        Largest distance kept (mm, inclusive).
    workers : int
        Threads of the k-d tree query, when one is used (-1: all cores).

    Returns
    -------
    ndarray of bool, shape (N,)
        True where the nearest surface sample is at most ``d_max`` away; all
        False when there are no surface samples.
    """
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    surf = np.ascontiguousarray(np.asarray(surface_points, dtype=np.float64).reshape(-1, 3))
    if not d_max >= 0:
        raise ValueError(f"d_max must be >= 0, got {d_max}")
    if len(pts) == 0 or len(surf) == 0:
        return np.zeros(len(pts), dtype=bool)
    d_max = float(d_max)
    lo = surf.min(axis=0)
    extent = surf.max(axis=0) - lo
    if d_max > 0:
        dims = (np.floor(extent / d_max) + 1).astype(np.int64)
        if np.prod(dims.astype(float)) <= _MAX_CELLS:
            return _grid_within(pts, surf, lo, d_max, dims, d_max * d_max)
    # tiny d_max for the samples' extent: a k-d tree on the candidates near the box
    out = np.zeros(len(pts), dtype=bool)
    cand = np.nonzero(np.all((pts >= lo - d_max) & (pts <= lo + extent + d_max), axis=1))[0]
    if len(cand) == 0:
        return out
    tree = cKDTree(surf)
    # the bound is exclusive in scipy: nudge it so that d == d_max is kept
    bound = d_max * (1.0 + 1e-12) + 1e-12
    dist, _ = tree.query(pts[cand], k=1, distance_upper_bound=bound, workers=workers)
    out[cand] = dist <= d_max
    return out
