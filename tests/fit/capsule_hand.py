"""A hand of another geometry than the tracker's: capsules between the joints.

Each finger segment is a capsule between its two joints (radius from the hand's
``segment_radius``), the palm a fan of capsules from the wrist to the four MCPs
and between neighbouring MCPs (radius half the palm thickness). The posed joints
come from the model's kinematics; the surface is not the model's ellipsoids.
"""

from __future__ import annotations

import numpy as np

from handtrack.model.hand import FINGERS, JOINT_INDEX, SEGMENT_CHILD, SEGMENT_NAMES


def capsules(hand, joints):
    """(a, b, r) of every capsule of the hand at posed ``joints`` (21, 3)."""
    caps = []
    for seg in SEGMENT_NAMES:
        caps.append((joints[JOINT_INDEX[seg]], joints[JOINT_INDEX[SEGMENT_CHILD[seg]]],
                     hand.segment_radius[seg]))
    rp = hand.palm_thickness / 2
    mcps = [joints[JOINT_INDEX[f"{f}_mcp"]] for f in FINGERS]
    for m in mcps:
        caps.append((joints[0], m, rp))
    for m1, m2 in zip(mcps[:-1], mcps[1:], strict=True):
        caps.append((m1, m2, rp))
    return caps


def _capsule_sdf(X, a, b, r):
    ab = b - a
    t = np.clip(((X - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(X - (a + t[:, None] * ab), axis=1) - r


def capsule_cloud(hand, joints, n=10000, noise_mm=1.0, seed=0, pixel_rad=1 / 250.0):
    """A cloud of the capsule hand as a camera at the origin (looking along +z) sees it."""
    rng = np.random.default_rng(seed)
    caps = capsules(hand, joints)
    pts = []
    for a, b, r in caps:
        m = 6000
        d = rng.normal(size=(m, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        t = rng.random(m)[:, None]
        pts.append(a + t * (b - a) + r * d)  # a point on the swept sphere
    X = np.vstack(pts)
    sdf = np.min([_capsule_sdf(X, a, b, r) for a, b, r in caps], axis=0)
    X = X[sdf > -0.3]  # on the union's outer surface
    ux = np.floor(X[:, 0] / X[:, 2] / pixel_rad).astype(np.int64)
    uy = np.floor(X[:, 1] / X[:, 2] / pixel_rad).astype(np.int64)
    ux -= ux.min()
    uy -= uy.min()
    key = uy * (ux.max() + 1) + ux
    zbuf = np.full(key.max() + 1, np.inf)
    np.minimum.at(zbuf, key, X[:, 2])
    X = X[X[:, 2] <= zbuf[key] + 3.0]
    X = X[rng.choice(len(X), size=min(n, len(X)), replace=False)]
    return X + rng.normal(0.0, noise_mm, X.shape)
