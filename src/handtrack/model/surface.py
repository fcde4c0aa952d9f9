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

__all__ = ["surface_bounds", "model_surface"]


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
    axes = [lo[i] + spacing * np.arange(n[i]) for i in range(3)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    vol = model.distance(pts, st).reshape(n)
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
