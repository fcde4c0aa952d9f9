"""The model's implicit surface by marching cubes (report 5.1).

The surface is the zero level of the metaball distance ``model.distance``:
exactly what the fit sees. The distance is sampled on a regular grid around
the hand and :func:`skimage.measure.marching_cubes` extracts the triangles.
The fit takes its E2 model points from it
(:func:`handtrack.fit.frame.model_surface_samples`) and the display shows it
(:mod:`handtrack.render.surface`).

>>> verts, faces, normals = model_surface(model, a, spacing=2.0)   # doctest: +SKIP
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["surface_bounds", "model_surface", "grid_distance"]


def surface_bounds(model, params, margin: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (world, mm) holding every ellipsoid of the pose.

    Parameters
    ----------
    model : HandModel
    params : array_like, shape (P,) or PoseState
    margin : float
        Added on every side (mm), beyond the metaball's blend.

    Returns
    -------
    lo, hi : ndarray, shape (3,)
        Box corners (mm).
    """
    C, axes, half = model.ellipsoids(params)
    # half extent of an ellipsoid along world axis i: sqrt(sum_k (A_ik h_k)^2)
    ext = np.sqrt(np.einsum("eik,ek->ei", axes ** 2, half ** 2))
    pad = margin + 2.0 * float(model.arch.blend)
    return (C - ext).min(axis=0) - pad, (C + ext).max(axis=0) + pad


def _grid_points(lo, n, spacing, index=None):
    """The grid's points (K, 3): all of them, or those of the flat ``index``."""
    if index is None:
        axes = [lo[i] + spacing * np.arange(n[i]) for i in range(3)]
        gx, gy, gz = np.meshgrid(*axes, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    ijk = np.stack(np.unravel_index(index, tuple(n)), axis=1)
    return lo + spacing * ijk


def grid_distance(model, params, lo, n, spacing: float, coarse: bool = True) -> np.ndarray:
    """The model's distance on the grid ``lo + spacing * (i, j, k)``, shape ``n``.

    ``coarse``: the distance is evaluated on every second point first; then
    only in the coarse cells whose corners change sign, and the cells next
    to them; elsewhere the volume holds the sign only (+-1e3), so marching
    cubes gives the same surface as from every point. Every part of the
    model holds a coarse point (its thinnest ellipsoid's inscribed ball is
    wider than a coarse cell's half diagonal, checked, else every point is
    evaluated), and a fine sign change that reaches a point left out makes
    the whole grid be evaluated. For the E2 points' marching cubes (3.5 mm,
    30 random poses) it evaluates 22-45 % of the points (median 32 %) and the
    coarse eighth: 15.4 -> 9.6 ms a grid, the same surface.
    """
    n = np.asarray(n, dtype=int)
    st = model.pose(params)
    half = np.asarray(model.arch.ell_half, dtype=float)
    if not coarse or (n < 5).any() or float(half.min()) <= spacing * np.sqrt(3.0):
        return model.distance(_grid_points(lo, n, spacing), st).reshape(tuple(n))
    nc = (n + 2) // 2                     # coarse points: fine indices 0, 2, ..., 2 (nc - 1)
    vc = model.distance(_grid_points(lo, nc, 2.0 * spacing), st).reshape(tuple(nc))
    inside = vc < 0.0
    any_in = np.zeros(tuple(nc - 1), dtype=bool)   # per coarse cell, over its 8 corners
    all_in = np.ones_like(any_in)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                c = inside[dx:dx + nc[0] - 1, dy:dy + nc[1] - 1, dz:dz + nc[2] - 1]
                any_in |= c
                all_in &= c
    cells = any_in & ~all_in                      # coarse cells whose corners differ
    band = ndimage.binary_dilation(cells, structure=np.ones((3, 3, 3), bool))
    # the fine points of the band's cells: coarse cell c covers fine 2c .. 2c + 2
    fine = np.zeros(tuple(2 * (nc - 1) + 1), dtype=bool)
    for dx in (0, 1, 2):
        for dy in (0, 1, 2):
            for dz in (0, 1, 2):
                fine[dx:dx + 2 * band.shape[0]:2, dy:dy + 2 * band.shape[1]:2,
                     dz:dz + 2 * band.shape[2]:2] |= band
    fine = fine[:n[0], :n[1], :n[2]]
    # the sign elsewhere: that of the nearest coarse point (its cell's, all alike)
    up = np.repeat(np.repeat(np.repeat(inside, 2, 0), 2, 1), 2, 2)[:n[0], :n[1], :n[2]]
    vol = np.where(up, -1e3, 1e3)
    idx = np.flatnonzero(fine)
    vol.flat[idx] = model.distance(_grid_points(lo, n, spacing, idx), st)
    neg = vol < 0.0
    for ax in range(3):  # a sign change next to a point left out: evaluate them all
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax], b[ax] = slice(1, None), slice(None, -1)
        change = neg[tuple(a)] != neg[tuple(b)]
        if (change & ~(fine[tuple(a)] & fine[tuple(b)])).any():
            return model.distance(_grid_points(lo, n, spacing), st).reshape(tuple(n))
    return vol


def model_surface(model, params, spacing: float = 2.0, margin: float | None = None,
                  step_size: int = 1):
    """Marching-cubes surface of the model at a pose.

    Parameters
    ----------
    model : HandModel
    params : array_like, shape (P,) or PoseState
        The pose (mm, rad).
    spacing : float
        Grid step (mm). 2 mm gives a smooth hand, 4 mm a coarse one.
    margin : float, optional
        Space around the ellipsoids' box (mm); default two grid steps.
    step_size : int
        Marching-cubes step in voxels (>1 decimates the mesh).

    Returns
    -------
    verts : ndarray, shape (V, 3)
        Vertices in the world frame (mm), on the zero level of the distance
        (up to the linear interpolation of marching cubes).
    faces : ndarray of int, shape (F, 3)
        Triangles, wound counter-clockwise seen from outside.
    normals : ndarray, shape (V, 3)
        Unit outward normals: the normalised gradient of the distance at each
        vertex (exact, not from the grid).
    """
    from skimage.measure import marching_cubes

    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    st = model.pose(params)
    lo, hi = surface_bounds(model, st, margin=2.0 * spacing if margin is None else margin)
    n = np.ceil((hi - lo) / spacing).astype(int) + 1
    vol = grid_distance(model, st, lo, n, spacing)
    if not (vol.min() < 0 < vol.max()):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3))
    # (with the inside at the lower values, "descent" winds the faces outward: tested)
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=(spacing,) * 3,
                                        gradient_direction="descent", step_size=step_size,
                                        allow_degenerate=False)
    verts = verts + lo
    _, grad, _ = model.distance_and_jacobian(verts, st)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    normals = grad / np.where(norm > 0, norm, 1.0)
    return verts, faces.astype(np.int64), normals
