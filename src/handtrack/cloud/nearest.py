"""Exact nearest cloud point from a uniform grid of cells.

The fit's ``E2`` term asks, at every energy evaluation, for the cloud point
nearest each of a few hundred model points, on a new cloud every frame. A
k-d tree (:class:`scipy.spatial.cKDTree`) takes about 1 ms to build on 10 000
points, more than the whole search; binning the points into cubic cells
(a counting sort, under 0.1 ms) and searching outward ring by ring from the
query's cell answers the same question exactly.

Search: the cells at Chebyshev distance ``k`` from the query's cell (clamped
into the grid) form ring ``k``; of those only the cells whose box is nearer
than the best point so far are scanned. Every cell of ring ``k`` lies at
least ``gap_k`` from the query along some axis, where ``gap_k`` is the
smallest distance from the query to the far faces of the ``k - 1``
neighbourhood (over the directions where the ring has cells), so the search
stops when the best squared distance found is at most ``gap_k^2``: no later
ring can hold a nearer point. When the cells visited outnumber the occupied
cells (a query far from the cloud) it checks every occupied cell instead,
scanning only those whose box is nearer than the best point so far.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NearestGrid", "nearest_kernel", "point_bounds"]

#: Most cells a grid may have (a fixed ``cell_mm`` tiny for the cloud's extent).
_MAX_CELLS = 1 << 26


@njit(cache=True, fastmath=False, nogil=True)
def point_bounds(points):
    """Lowest and highest coordinates (3,), (3,) of an (N, 3) array, one pass, and
    whether all are finite."""
    x0 = y0 = z0 = np.inf
    x1 = y1 = z1 = -np.inf
    bad = 0.0
    for i in range(points.shape[0]):
        x = points[i, 0]
        y = points[i, 1]
        z = points[i, 2]
        bad += (x - x) + (y - y) + (z - z)  # nan as soon as one is inf or nan
        x0 = min(x0, x)
        y0 = min(y0, y)
        z0 = min(z0, z)
        x1 = max(x1, x)
        y1 = max(y1, y)
        z1 = max(z1, z)
    return np.array([x0, y0, z0]), np.array([x1, y1, z1]), bad == 0.0


@njit(cache=True, nogil=True)
def _build(points, lo, h, dims):
    """Counting sort of the points by cell: start (ncell + 1,), sorted xyz, order."""
    n = points.shape[0]
    nx, ny, nz = dims[0], dims[1], dims[2]
    cell = np.empty(n, np.int64)
    start = np.zeros(nx * ny * nz + 1, np.int64)
    inv = 1.0 / h
    for i in range(n):
        # points are inside the box (the same scaling as the queries' cells)
        ix = min(int((points[i, 0] - lo[0]) * inv), nx - 1)
        iy = min(int((points[i, 1] - lo[1]) * inv), ny - 1)
        iz = min(int((points[i, 2] - lo[2]) * inv), nz - 1)
        c = (iz * ny + iy) * nx + ix
        cell[i] = c
        start[c + 1] += 1
    for c in range(nx * ny * nz):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    sorted_xyz = np.empty((n, 3))
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        k = fill[c]
        fill[c] = k + 1
        sorted_xyz[k, 0] = points[i, 0]
        sorted_xyz[k, 1] = points[i, 1]
        sorted_xyz[k, 2] = points[i, 2]
        order[k] = i
    occupied = np.flatnonzero(start[1:] > start[:-1])
    return start, sorted_xyz, order, occupied


@njit(cache=True, nogil=True)
def _scan(start, P, c, px, py, pz, best, bi):
    """Closer points of cell ``c`` than ``best`` (squared): the new (best, index)."""
    for k in range(start[c], start[c + 1]):
        dx = P[k, 0] - px
        dy = P[k, 1] - py
        dz = P[k, 2] - pz
        d2 = dx * dx + dy * dy + dz * dz
        if d2 < best:
            best = d2
            bi = k
    return best, bi


@njit(cache=True, nogil=True)
def _query(X, start, P, order, occupied, lo, h, dims, max_d2, d_out, i_out):
    """Nearest of the sorted points ``P`` to each ``X``: distance, index in the cloud."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    n_occ = occupied.shape[0]
    box = np.empty(n_occ)
    inv = 1.0 / h
    for q in range(X.shape[0]):
        px, py, pz = X[q, 0], X[q, 1], X[q, 2]
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
            d_out[q] = np.inf
            i_out[q] = -1
            continue
        fx = (px - lo[0]) * inv
        fy = (py - lo[1]) * inv
        fz = (pz - lo[2]) * inv
        cx = min(max(int(math.floor(fx)), 0), nx - 1)
        cy = min(max(int(math.floor(fy)), 0), ny - 1)
        cz = min(max(int(math.floor(fz)), 0), nz - 1)
        best = np.inf
        bi = -1
        visited = 0
        k = 0
        brute = False
        while True:
            if k > 0:
                # smallest gap from the query to ring k, over the directions it has cells
                lb = np.inf
                if cx + k < nx:
                    lb = min(lb, (cx + k - fx) * h)
                if cx - k >= 0:
                    lb = min(lb, (fx - (cx - k + 1)) * h)
                if cy + k < ny:
                    lb = min(lb, (cy + k - fy) * h)
                if cy - k >= 0:
                    lb = min(lb, (fy - (cy - k + 1)) * h)
                if cz + k < nz:
                    lb = min(lb, (cz + k - fz) * h)
                if cz - k >= 0:
                    lb = min(lb, (fz - (cz - k + 1)) * h)
                if lb == np.inf:
                    break  # every cell visited
                if lb > 0.0 and (lb * lb >= best or lb * lb > max_d2):
                    break
            for iz in range(max(cz - k, 0), min(cz + k, nz - 1) + 1):
                ez = iz == cz - k or iz == cz + k
                gz = max(iz - fz, fz - (iz + 1), 0.0) * h
                gz2 = gz * gz
                for iy in range(max(cy - k, 0), min(cy + k, ny - 1) + 1):
                    gy = max(iy - fy, fy - (iy + 1), 0.0) * h
                    gyz2 = gz2 + gy * gy
                    if gyz2 >= best:  # no cell of this row can hold a nearer point
                        visited += 1
                        continue
                    base = (iz * ny + iy) * nx
                    if ez or iy == cy - k or iy == cy + k:
                        x0 = max(cx - k, 0)
                        x1 = min(cx + k, nx - 1)
                        for ix in range(x0, x1 + 1):
                            gx = max(ix - fx, fx - (ix + 1), 0.0) * h
                            if gyz2 + gx * gx < best:
                                best, bi = _scan(start, P, base + ix, px, py, pz, best, bi)
                        visited += x1 - x0 + 1
                    else:
                        for ix in (cx - k, cx + k):
                            if 0 <= ix < nx:
                                gx = max(ix - fx, fx - (ix + 1), 0.0) * h
                                if gyz2 + gx * gx < best:
                                    best, bi = _scan(start, P, base + ix, px, py, pz, best, bi)
                        visited += 2
            if visited > n_occ:
                brute = True
                break
            k += 1
        if brute:
            # far from the cloud: the occupied cells by the distance to their box,
            # the nearest box first, then every box nearer than the best point
            jmin = 0
            for j in range(n_occ):
                c = occupied[j]
                ix = c % nx
                iy = (c // nx) % ny
                iz = c // (nx * ny)
                gx = max(ix - fx, fx - (ix + 1), 0.0) * h
                gy = max(iy - fy, fy - (iy + 1), 0.0) * h
                gz = max(iz - fz, fz - (iz + 1), 0.0) * h
                box[j] = gx * gx + gy * gy + gz * gz
                if box[j] < box[jmin]:
                    jmin = j
            best, bi = _scan(start, P, occupied[jmin], px, py, pz, best, bi)
            for j in range(n_occ):
                if box[j] < best:
                    best, bi = _scan(start, P, occupied[j], px, py, pz, best, bi)
        if best > max_d2:
            d_out[q] = np.inf
            i_out[q] = -1
        else:
            d_out[q] = math.sqrt(best)
            i_out[q] = order[bi]


@njit(cache=True, nogil=True)
def _directions(X, points, idx, d, out):
    """Unit vectors from each query's nearest point to it (0 where they coincide)."""
    for q in range(X.shape[0]):
        i = idx[q]
        if i < 0 or not d[q] > 0.0:
            out[q, 0] = 0.0
            out[q, 1] = 0.0
            out[q, 2] = 0.0
            continue
        inv = 1.0 / d[q]
        out[q, 0] = (X[q, 0] - points[i, 0]) * inv
        out[q, 1] = (X[q, 1] - points[i, 1]) * inv
        out[q, 2] = (X[q, 2] - points[i, 2]) * inv


@njit(cache=True, nogil=True)
def _cell_edge(lo, hi, n, cells_per_point):
    """The cell edge giving at most about ``cells_per_point * n`` cells over the box."""
    ext = hi - lo
    limit = max(cells_per_point * n, 1.0)
    side = max(ext.max(), 1e-9)
    vol = 1.0
    for a in range(3):
        vol *= max(ext[a], 1e-3 * side)
    h = (vol / limit) ** (1.0 / 3.0)
    while True:
        cells = 1.0
        for a in range(3):
            cells *= math.floor(ext[a] / h) + 1.0
        if cells <= limit:
            return h
        h *= 1.25


class NearestGrid:
    """The points of a cloud binned in cubic cells, for exact nearest-point queries.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        The cloud (mm), N >= 1.
    cells_per_point : float
        The cell edge is chosen so the grid over the cloud's box has about
        this many cells per point (at most; fewer for flat or thin clouds,
        whose box would otherwise need tiny cells).
    cell_mm : float, optional
        A fixed cell edge (mm) instead.

    Attributes
    ----------
    points : ndarray, shape (N, 3)
    cell_mm : float
    dims : ndarray of int, shape (3,)
    """

    def __init__(self, points, cells_per_point: float = 2.0, cell_mm: float | None = None):
        P = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        n = P.shape[0]
        if n == 0:
            raise ValueError("the cloud is empty: no nearest point to search")
        lo, hi, finite = point_bounds(P)
        if not finite:
            raise ValueError("the cloud holds non-finite coordinates")
        ext = hi - lo
        if cell_mm is None:
            h = _cell_edge(lo, hi, float(n), float(cells_per_point))
        else:
            h = float(cell_mm)
            if not h > 0:
                raise ValueError(f"cell_mm must be > 0, got {cell_mm}")
        dims = np.floor(ext / h) + 1
        if float(np.prod(dims)) > _MAX_CELLS:
            raise ValueError(f"cell_mm={h:g} mm makes {np.prod(dims):.3g} cells over the "
                             f"cloud's box (at most {_MAX_CELLS})")
        self.points = P
        self.cell_mm = float(h)
        self.origin = lo
        self.dims = dims.astype(np.int64)
        self._start, self._sorted, self._order, self._occupied = _build(
            P, lo, self.cell_mm, self.dims)

    def __len__(self) -> int:
        return self.points.shape[0]

    def query(self, X, max_distance: float | None = None):
        """The nearest cloud point of each query point.

        Parameters
        ----------
        X : array_like, shape (M, 3)
            Query points (mm).
        max_distance : float, optional
            Give up beyond this distance (mm): such queries return ``inf`` and
            index -1 (like ``cKDTree.query``'s ``distance_upper_bound``, but
            inclusive).

        Returns
        -------
        d : ndarray, shape (M,)
            Distance to the nearest point (mm).
        i : ndarray of int, shape (M,)
            Its index in ``points``.
        """
        Xq = np.ascontiguousarray(np.asarray(X, dtype=np.float64).reshape(-1, 3))
        m = Xq.shape[0]
        d = np.empty(m)
        idx = np.empty(m, np.int64)
        md2 = np.inf if max_distance is None else float(max_distance) ** 2
        _query(Xq, self._start, self._sorted, self._order, self._occupied, self.origin,
               self.cell_mm, self.dims, md2, d, idx)
        return d, idx

    @property
    def arrays(self) -> tuple:
        """The grid for compiled callers of :func:`nearest_kernel`.

        ``(start, sorted points, order, occupied cells, origin, cell edge, dims,
        points)``.
        """
        return (self._start, self._sorted, self._order, self._occupied, self.origin,
                self.cell_mm, self.dims, self.points)

    def distance_and_direction(self, X):
        """Distance to the nearest point (M,) and the unit vector from it (M, 3).

        The vector is the gradient of the distance at ``X`` (zero where ``X``
        is a cloud point).
        """
        Xq = np.ascontiguousarray(np.asarray(X, dtype=np.float64).reshape(-1, 3))
        m = Xq.shape[0]
        d, idx, g = np.empty(m), np.empty(m, np.int64), np.empty((m, 3))
        nearest_kernel(Xq, self.arrays, d, idx, g)
        return d, g


@njit(cache=True, nogil=True)
def nearest_kernel(X, grid, d_out, i_out, g_out):
    """Compiled queries of a :class:`NearestGrid` (``grid = NearestGrid.arrays``).

    Writes the distance (M,), the nearest point's index (M,) and the unit
    vector from it (M, 3) of every ``X`` (M, 3).
    """
    start, P, order, occupied, lo, h, dims, points = grid
    _query(X, start, P, order, occupied, lo, h, dims, np.inf, d_out, i_out)
    _directions(X, points, i_out, d_out, g_out)
