"""Filter a cloud by its distance to the previous frame's hand (report 2.3).

"Points that are more far than a distance d_max from the hand position at the
previous frame are removed": the tracker samples the surface of the previous
pose's model and keeps the cloud points within ``d_max`` (mm) of any sample.
Even a generous d_max (about 10 cm) removes most of the background.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["within_distance"]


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
        Threads of the k-d tree query (-1: all cores).

    Returns
    -------
    ndarray of bool, shape (N,)
        True where the nearest surface sample is at most ``d_max`` away; all
        False when there are no surface samples.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    surf = np.asarray(surface_points, dtype=np.float64).reshape(-1, 3)
    if not d_max >= 0:
        raise ValueError(f"d_max must be >= 0, got {d_max}")
    if len(pts) == 0 or len(surf) == 0:
        return np.zeros(len(pts), dtype=bool)
    # only points in the surface's box grown by d_max can be near it
    lo = surf.min(axis=0) - d_max
    hi = surf.max(axis=0) + d_max
    out = np.zeros(len(pts), dtype=bool)
    cand = np.nonzero(np.all((pts >= lo) & (pts <= hi), axis=1))[0]
    if len(cand) == 0:
        return out
    tree = cKDTree(surf)
    # the bound is exclusive in scipy: nudge it so that d == d_max is kept
    bound = float(d_max) * (1.0 + 1e-12) + 1e-12
    dist, _ = tree.query(pts[cand], k=1, distance_upper_bound=bound, workers=workers)
    out[cand] = dist <= d_max
    return out
