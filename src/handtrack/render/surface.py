"""The model's implicit surface by marching cubes (report 5.1).

The surface is the zero level of the metaball distance ``model.distance``:
exactly what the fit sees. The distance is sampled on a regular grid around
the hand and :func:`skimage.measure.marching_cubes` extracts the triangles.
This is the precise (and slow) display; :mod:`handtrack.render.ellipsoids` is
the fast one. The mesher itself lives in :mod:`handtrack.model.surface`, shared
with the fit.

>>> verts, faces, normals = model_surface(model, a, spacing=2.0)   # doctest: +SKIP
"""

from __future__ import annotations

import numpy as np

from handtrack.model.surface import model_surface, surface_bounds

__all__ = ["surface_bounds", "model_surface", "mesh_area", "boundary_edges"]


def mesh_area(verts, faces) -> float:
    """Total area of a triangle mesh (mm^2)."""
    v = np.asarray(verts, dtype=float)
    f = np.asarray(faces)
    if len(f) == 0:
        return 0.0
    cr = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return float(0.5 * np.linalg.norm(cr, axis=1).sum())


def boundary_edges(faces) -> int:
    """Number of edges used by one face only (0 for a closed mesh)."""
    f = np.asarray(faces)
    if len(f) == 0:
        return 0
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return int((counts == 1).sum())
