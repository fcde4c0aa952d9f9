"""Fast synthetic tracking clouds: a dense model surface skinned to its bones.

The model's surface (marching cubes at the rest pose) is fixed once to the
bones; each frame moves it rigidly with the pose and keeps what a camera at
the origin sees (a depth buffer over pixels), plus Gaussian noise. Close to
the true metaball surface (within a fraction of a mm away from joints) and
~100x faster than re-meshing every frame.
"""

from __future__ import annotations

import numpy as np
from fit_cloud_sampler import model_mesh
from scipy.spatial.transform import Rotation


class SkinnedSurface:
    def __init__(self, model, spacing_mm=1.5):
        a0 = model.zero_pose()
        verts, faces = model_mesh(model, a0, spacing_mm)
        v0, v1, v2 = (verts[faces[:, k]] for k in range(3))
        self.points = (v0 + v1 + v2) / 3
        self.area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
        self.local, self.bones = model.attach(self.points, a0)
        self.model = model

    def cloud(self, params, n=10000, noise_mm=1.0, seed=0, pixel_rad=1 / 250.0, tol_mm=3.0):
        """A visible cloud of ``n`` points of the surface at ``params``."""
        rng = np.random.default_rng(seed)
        X = self.model.attached_points(self.local, self.bones, params)
        ux = np.floor(X[:, 0] / X[:, 2] / pixel_rad).astype(np.int64)
        uy = np.floor(X[:, 1] / X[:, 2] / pixel_rad).astype(np.int64)
        ux -= ux.min()
        uy -= uy.min()
        W = ux.max() + 1
        key = uy * W + ux
        zbuf = np.full(key.max() + 1, np.inf)
        np.minimum.at(zbuf, key, X[:, 2])
        vis = np.flatnonzero(X[:, 2] <= zbuf[key] + tol_mm)
        p = self.area[vis] / self.area[vis].sum()
        pick = rng.choice(vis, size=n, p=p)
        jitter = rng.normal(0.0, 0.6, (n, 3))  # spread within a ~1.5 mm facet
        return X[pick] + jitter * np.array([1, 1, 0.3]) + rng.normal(0.0, noise_mm, (n, 3))


def facing_pose(model, translation=(0.0, -90.0, 420.0)):
    """An open right hand, palm toward a camera at the origin looking along +z."""
    rv = Rotation.from_euler("z", 90, degrees=True).as_rotvec()
    return model.zero_pose(translation=translation, rotvec=rv)


def smooth_motion(model, n_frames, seed=0):
    """Poses moving smoothly: fingers closing and opening, the hand drifting and turning."""
    rng = np.random.default_rng(seed)
    a0 = facing_pose(model)
    lo, hi = model.lower, model.upper
    key = np.clip(rng.uniform(-0.1, 1.0, 26) * np.where(np.isfinite(hi), hi, 0), lo, hi)
    key[:6] = 0
    poses = []
    for f in range(n_frames):
        s = 0.5 - 0.5 * np.cos(2 * np.pi * f / n_frames)
        a = a0.copy()
        a[6:] = np.clip(s * key[6:], lo[6:], hi[6:])
        a[0:3] += np.array([30.0, -20.0, 40.0]) * s
        R = Rotation.from_rotvec(a0[3:6]) * Rotation.from_euler("xy", [0.3 * s, -0.25 * s])
        a[3:6] = R.as_rotvec()
        poses.append(a)
    return poses
