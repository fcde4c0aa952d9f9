"""Uniform subsampling of a cloud: a fixed number of points per voxel.

The report (section 5) plans to keep "a fixed number of points per voxel in
order to have a more uniform repartition of the points": dense patches (close
to a camera, or seen by several pairs) then weigh no more in the fit than
sparse ones. :func:`voxel_subsample` keeps at most ``per_voxel`` random points
in each cubic voxel and, given a target number of points instead of a voxel
size, finds the voxel size by a safeguarded bisection (regula falsi on the
logarithms of size and count).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["spatial_keys", "spatial_subset", "voxel_subsample", "voxel_count"]

#: Quantum of the coordinates hashed by :func:`spatial_keys` (mm).
SUBSET_QUANTUM_MM = 1.0 / 64.0


@njit(cache=True, nogil=True)
def _keep_per_voxel(points, order, origin, inv_voxel, per_voxel, mark):
    """Keep the first ``per_voxel`` points (in ``order``) of each voxel.

    Voxels are found in an open-addressing hash table, so a call is O(N).
    Returns the number kept; with ``mark`` (bool, N) also flags them.
    """
    n = order.shape[0]
    size = 1
    while size < 2 * n + 2:
        size *= 2
    mask = size - 1
    kx = np.empty(size, np.int64)
    ky = np.empty(size, np.int64)
    kz = np.empty(size, np.int64)
    cnt = np.zeros(size, np.int32)
    kept = 0
    do_mark = mark.shape[0] == n
    for j in range(n):
        i = order[j]
        ix = np.int64(np.floor((points[i, 0] - origin[0]) * inv_voxel))
        iy = np.int64(np.floor((points[i, 1] - origin[1]) * inv_voxel))
        iz = np.int64(np.floor((points[i, 2] - origin[2]) * inv_voxel))
        h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)
        s = h & mask
        while True:
            if cnt[s] == 0:
                kx[s] = ix
                ky[s] = iy
                kz[s] = iz
                break
            if kx[s] == ix and ky[s] == iy and kz[s] == iz:
                break
            s = (s + 1) & mask
        cnt[s] += 1
        if cnt[s] <= per_voxel:
            kept += 1
            if do_mark:
                mark[j] = True
    return kept


def _prepare(points):
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    if len(pts) and not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    return pts


def voxel_count(points, voxel_mm: float, per_voxel: int = 1) -> int:
    """How many points :func:`voxel_subsample` keeps with this voxel size."""
    pts = _prepare(points)
    if len(pts) == 0:
        return 0
    origin = pts.min(axis=0)
    order = np.arange(len(pts), dtype=np.int64)
    return int(_keep_per_voxel(pts, order, origin, 1.0 / float(voxel_mm), int(per_voxel),
                               np.zeros(0, np.bool_)))


def voxel_subsample(points, target_count: int | None = None, voxel_mm: float | None = None,
                    per_voxel: int = 1, rng=0, tolerance: float = 0.01,
                    max_iter: int = 40, return_voxel: bool = False):
    """Keep at most ``per_voxel`` random points in each voxel.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        The cloud (mm).
    target_count : int, optional
        Number of points wanted: the voxel size is searched for so that
        the number kept is as close to it as the cloud allows.
    voxel_mm : float, optional
        Voxel side (mm); give this or ``target_count``.
    per_voxel : int
        Points kept per occupied voxel (all of them where a voxel has fewer).
    rng : int, numpy Generator or None
        Which points of a voxel are kept is random; the default seed makes it
        reproducible.
    tolerance : float
        With ``target_count``: stop once the count is within this fraction of
        the target.
    max_iter : int
        Search steps at most.
    return_voxel : bool
        Also return the voxel size used.

    Returns
    -------
    indices : ndarray of int64, shape (M,)
        Sorted indices of the kept points.
    voxel_mm : float
        Only with ``return_voxel``.

    Notes
    -----
    Voxels are cubes aligned on the cloud's lowest corner. The number kept
    falls, by steps, as the voxel grows; the search (regula falsi on the
    logarithms, a few O(N) counts) keeps the size whose count is nearest the
    target.
    """
    pts = _prepare(points)
    n = len(pts)
    if per_voxel < 1:
        raise ValueError(f"per_voxel must be at least 1, got {per_voxel}")
    if (target_count is None) == (voxel_mm is None):
        raise ValueError("give exactly one of target_count and voxel_mm")
    gen = np.random.default_rng(rng)
    order = gen.permutation(n).astype(np.int64)
    origin = pts.min(axis=0) if n else np.zeros(3)
    none = np.zeros(0, np.bool_)

    def kept(v):
        return _keep_per_voxel(pts, order, origin, 1.0 / v, int(per_voxel), none)

    if voxel_mm is not None:
        if not voxel_mm > 0:
            raise ValueError(f"voxel_mm must be positive, got {voxel_mm}")
        v = float(voxel_mm)
    else:
        target = int(target_count)
        if target < 0:
            raise ValueError(f"target_count must be >= 0, got {target_count}")
        if n == 0 or target >= n:
            idx = np.arange(n, dtype=np.int64)
            return (idx, 0.0) if return_voxel else idx
        extent = max(float(np.max(pts.max(axis=0) - origin)), 1e-9)
        tol = max(1, int(tolerance * target))
        best = [extent, np.inf]

        def count(v):
            c = kept(v)
            if abs(c - target) < best[1]:
                best[0], best[1] = v, abs(c - target)
            return c

        # bracket the target: kept(lo) >= target >= kept(hi), starting from the
        # size at which a surface-like cloud would keep about the target
        v = extent / np.sqrt(max(target / per_voxel, 1.0))
        c = count(v)
        lo = hi = v
        c_lo = c_hi = c
        for _ in range(60):
            if c_lo >= target:
                break
            lo *= 0.5
            c_lo = count(lo)
        for _ in range(60):
            if c_hi <= target or hi > 2 * extent:
                break
            hi *= 2.0
            c_hi = count(hi)
        if c_lo >= target >= c_hi:
            # regula falsi on log(count) against log(size), kept inside the bracket
            for _ in range(int(max_iter)):
                if best[1] <= tol or hi / lo < 1.0 + 1e-9:
                    break
                if c_lo > target > c_hi > 0:
                    f = (np.log(c_lo) - np.log(target)) / (np.log(c_lo) - np.log(c_hi))
                    f = min(max(f, 0.1), 0.9)
                else:
                    f = 0.5
                mid = float(np.exp(np.log(lo) + f * (np.log(hi) - np.log(lo))))
                c = count(mid)
                if c >= target:
                    lo, c_lo = mid, c
                else:
                    hi, c_hi = mid, c
        v = best[0]
    mark = np.zeros(n, np.bool_)
    _keep_per_voxel(pts, order, origin, 1.0 / v, int(per_voxel), mark)
    idx = np.sort(order[mark])
    return (idx, v) if return_voxel else idx


def spatial_keys(points, seed: int = 0) -> np.ndarray:
    """A pseudo-random 64-bit key per point from its coordinates, shape (N,) uint64.

    The coordinates (mm) are quantised to :data:`SUBSET_QUANTUM_MM` and mixed
    with ``seed`` (splitmix64's finaliser: every input bit reaches every output
    bit), so equal points get equal keys in any cloud and in any order.
    """
    P = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    salt = np.uint64((0x94D049BB133111EB * (int(seed) + 1)) & 0xFFFFFFFFFFFFFFFF)
    return _spatial_keys(P, 1.0 / SUBSET_QUANTUM_MM, salt)


@njit(cache=True, nogil=True)
def _spatial_keys(P, inv_q, salt):
    """:func:`spatial_keys`' hash in one pass (NumPy's twelve passes over the points
    took 1.1 ms a frame for 20,000; the same 64-bit arithmetic, wrapping)."""
    n = P.shape[0]
    out = np.empty(n, np.uint64)
    m0 = np.uint64(0x9E3779B97F4A7C15)
    m1 = np.uint64(0xC2B2AE3D27D4EB4F)
    m2 = np.uint64(0x165667B19E3779F9)
    f1 = np.uint64(0xBF58476D1CE4E5B9)
    f2 = np.uint64(0x94D049BB133111EB)
    s30, s27, s31 = np.uint64(30), np.uint64(27), np.uint64(31)
    for i in range(n):
        qx = np.uint64(np.int64(np.floor(P[i, 0] * inv_q)))
        qy = np.uint64(np.int64(np.floor(P[i, 1] * inv_q)))
        qz = np.uint64(np.int64(np.floor(P[i, 2] * inv_q)))
        h = (qx * m0) ^ (qy * m1)
        h ^= qz * m2
        h ^= salt
        h ^= h >> s30
        h *= f1
        h ^= h >> s27
        h *= f2
        h ^= h >> s31
        out[i] = h
    return out


def spatial_subset(points, k: int, seed: int = 0, ordered: bool = False) -> np.ndarray:
    """Indices of ``k`` points chosen by where they are, not by their order.

    The ``k`` points of smallest :func:`spatial_keys` are kept: as unbiased as a
    random subset, but a point present in two clouds is kept in both or in
    neither whatever the order of the clouds. A hand's cloud reconstructed in a
    crop of the images and the same hand from the whole images (the same
    pixels, another order) give the fit the same points (issue 10: the region
    path gives the full frame's joints).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Finite coordinates (mm).
    k : int
    seed : int
    ordered : bool
        Return the indices in the order of their keys (then any further
        systematic subset of the points, such as
        :func:`handtrack.fit.frame.strided_subset`, is order-independent too)
        instead of increasing.

    Returns
    -------
    ndarray of int64, shape (min(k, N),)
    """
    h = spatial_keys(points, seed)
    n = h.shape[0]
    idx = np.arange(n) if k >= n else np.argpartition(h, k - 1)[:k]
    if ordered:
        return idx[np.argsort(h[idx], kind="stable")].astype(np.int64)
    return np.sort(idx).astype(np.int64)
