"""Synthetic clouds for the fit tests and benchmark, independent of the fitting code.

The model's surface (marching cubes of ``model.distance`` on a fine grid) as
one camera at the origin, looking along +z, sees it: triangles facing the
camera and not hidden in a depth buffer, sampled by area, plus Gaussian noise.
Uses only ``handtrack.model`` and scikit-image.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
from skimage.measure import marching_cubes


def model_mesh(model, params, spacing_mm: float = 1.5):
    """Marching-cubes mesh of the model's surface: vertices (V, 3) mm, faces (F, 3), outward."""
    st = model.pose(params)
    C, _, half = model.ellipsoids(st)
    r = half.max(axis=1)[:, None]
    lo = (C - r).min(axis=0) - 3 * spacing_mm
    hi = (C + r).max(axis=0) + 3 * spacing_mm
    n = np.ceil((hi - lo) / spacing_mm).astype(int) + 1
    axes = [lo[k] + spacing_mm * np.arange(n[k]) for k in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    vol = model.distance(G, st).reshape(tuple(n))
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=(spacing_mm,) * 3)
    verts = verts + lo
    # orient faces outward: the distance grows along the outward normal
    v0, v1, v2 = (verts[faces[:, k]] for k in range(3))
    nrm = np.cross(v1 - v0, v2 - v0)
    c = (v0 + v1 + v2) / 3
    unit = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    k = slice(0, min(2000, len(c)))
    grows = model.distance(c[k] + unit[k], st) - model.distance(c[k] - unit[k], st)
    if np.median(grows) < 0:
        faces = faces[:, ::-1]
    return verts, faces


def visible_faces(verts, faces, pixel_rad: float = 1.0 / 200.0, tol_mm: float = 3.0):
    """Faces a pinhole camera at the origin looking along +z sees (depth buffer of vertices)."""
    v0, v1, v2 = (verts[faces[:, k]] for k in range(3))
    nrm = np.cross(v1 - v0, v2 - v0)
    c = (v0 + v1 + v2) / 3
    facing = np.einsum("ij,ij->i", nrm, c) < 0  # normal toward the camera at 0
    def pix(X):
        return (np.floor(X[:, 0] / X[:, 2] / pixel_rad).astype(np.int64),
                np.floor(X[:, 1] / X[:, 2] / pixel_rad).astype(np.int64))
    ux, uy = pix(verts)
    cx, cy = pix(c)
    x0, y0 = min(ux.min(), cx.min()), min(uy.min(), cy.min())
    W = max(ux.max(), cx.max()) - x0 + 1
    H = max(uy.max(), cy.max()) - y0 + 1
    zbuf = np.full(W * H, np.inf)
    np.minimum.at(zbuf, (uy - y0) * W + (ux - x0), verts[:, 2])
    depth_ok = c[:, 2] <= zbuf[(cy - y0) * W + (cx - x0)] + tol_mm
    return facing & depth_ok


def sample_visible_cloud(model, params, n: int = 10000, noise_mm: float = 1.0, seed: int = 0,
                         spacing_mm: float = 1.5, keep=None):
    """A cloud of ``n`` points on the model's surface seen from the origin, with noise.

    Parameters
    ----------
    keep : callable, optional
        ``keep(points) -> bool mask`` applied to the noiseless samples before
        choosing ``n`` of them (e.g. to cut a finger out).

    Returns
    -------
    ndarray, shape (n, 3)
    """
    rng = np.random.default_rng(seed)
    verts, faces = model_mesh(model, params, spacing_mm)
    vis = visible_faces(verts, faces)
    f = faces[vis]
    v0, v1, v2 = (verts[f[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
    m = 4 * n
    tri = rng.choice(len(f), size=m, p=area / area.sum())
    a, b = rng.random(m), rng.random(m)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    X = v0[tri] + a[:, None] * (v1[tri] - v0[tri]) + b[:, None] * (v2[tri] - v0[tri])
    if keep is not None:
        X = X[keep(X)]
    X = X[rng.choice(len(X), size=min(n, len(X)), replace=False)]
    return X + rng.normal(0.0, noise_mm, X.shape)


def far_start(model, a, rng):
    """15 mm, 15 degrees of global rotation and 20 degrees on every joint away, clipped."""
    b = a.copy()
    d = rng.normal(size=3)
    b[:3] += 15.0 * d / np.linalg.norm(d)
    ax = rng.normal(size=3)
    ax /= np.linalg.norm(ax)
    b[3:6] = (Rotation.from_rotvec(np.radians(15) * ax) * Rotation.from_rotvec(a[3:6])).as_rotvec()
    b[6:] += np.radians(20.0) * rng.choice([-1.0, 1.0], size=b.size - 6)
    return np.clip(b, model.lower, model.upper)


#: Three poses of the one-frame fit tests and the fit benchmark's accuracy table:
#: translation (mm), rotation vector, and the 20 finger angles (degrees).
FIT_POSES = {
    "open": ((-90, -10, 400), (0.1, -0.2, 0.15),
             [25, 10, 25, 25] + [25, 3, 25, 25, 25, 0, 25, 25, 25, -3, 25, 25, 25, -6, 25, 25]),
    "mixed": ((-80, 0, 420), (0.5, 0.4, 0.2),
              [10, 30, 20, 10] + [50, 5, 60, 30, 10, 0, 20, 10, 40, -5, 70, 40, 5, -10, 10, 5]),
    "fist": ((-70, 10, 380), (-0.3, 0.2, -0.4), [40, 20, 40, 40] + [70, 0, 80, 50] * 4),
}


def valid_pose(variant, t, rv, flex_deg):
    """A full pose from translation, rotation vector and finger angles (deg), within limits."""
    a = variant.model.zero_pose(translation=t, rotvec=rv)
    a[6:] = np.radians(flex_deg)
    return variant.to_full(variant.project(variant.from_full(a)))
