"""Automatic initialisation from an open hand facing the cameras.

The report set the first frame's pose by hand (its open problem); following
its own suggestion we start from an open hand facing the cameras:

1. :func:`segment_hand` finds the hand in a raw first cloud, which holds more
   than the hand (a wall, a table, the forearm, stray points): skin colour
   where the cloud has colours, then the compact connected cluster nearest the
   viewpoint.
2. :func:`cut_forearm` cuts the forearm off at the wrist along the cluster's
   principal axis, so its points do not drag the fit.
3. :func:`global_pose_candidates` gives the global pose from the points'
   centroid and principal axes, the palm's normal toward the camera.
4. :func:`initialise` refines each candidate through the simplified models
   (6 DOF single ellipsoid, then the 9 DOF glove) before the full model and
   keeps the lowest energy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy import ndimage

from handtrack.cloud.nearest import point_bounds
from handtrack.model.hand import FINGERS, HandMeasurements
from handtrack.model.skeleton import PARAM_INDEX


@dataclass
class Segmentation:
    """Which points of a raw cloud are the hand.

    Attributes
    ----------
    mask : ndarray of bool, shape (N,)
        The hand's points (forearm cut off).
    cluster : ndarray of bool, shape (N,)
        The whole connected cluster the hand was found in (hand + forearm).
    used_colour : bool
        Whether the skin-colour filter was applied.
    axis : ndarray, shape (3,)
        Unit direction wrist -> fingertips estimated from the cluster.
    forearm_cut : bool
        Whether a forearm was found and cut.
    """

    mask: np.ndarray
    cluster: np.ndarray
    used_colour: bool
    axis: np.ndarray
    forearm_cut: bool
    info: dict = field(default_factory=dict)


@njit(cache=True, nogil=True)
def _in_range(points, viewpoint, max_range):
    """Rows with finite coordinates within ``max_range`` of ``viewpoint`` (one pass)."""
    n = points.shape[0]
    out = np.zeros(n, np.bool_)
    r2 = max_range * max_range
    for i in range(n):
        d2 = 0.0
        for k in range(3):
            d = points[i, k] - viewpoint[k]
            d2 += d * d
        # a NaN or an infinite coordinate makes d2 NaN or inf: never below r2
        out[i] = d2 < r2
    return out


@njit(cache=True, nogil=True)
def _voxels(points, lo, voxel):
    """Integer voxel indices ``floor((p - lo) / voxel)``, shape (N, 3)."""
    n = points.shape[0]
    ijk = np.empty((n, 3), np.int64)
    for i in range(n):
        for k in range(3):
            ijk[i, k] = np.int64(np.floor((points[i, k] - lo[k]) / voxel))
    return ijk


@njit(cache=True, nogil=True)
def _moments(points):
    """Mean (3,) and covariance (3, 3; ``n - 1`` normalised) in two passes."""
    n = points.shape[0]
    c = np.zeros(3)
    for i in range(n):
        for k in range(3):
            c[k] += points[i, k]
    c /= max(n, 1)
    cov = np.zeros((3, 3))
    for i in range(n):
        d0 = points[i, 0] - c[0]
        d1 = points[i, 1] - c[1]
        d2 = points[i, 2] - c[2]
        cov[0, 0] += d0 * d0
        cov[0, 1] += d0 * d1
        cov[0, 2] += d0 * d2
        cov[1, 1] += d1 * d1
        cov[1, 2] += d1 * d2
        cov[2, 2] += d2 * d2
    cov[1, 0] = cov[0, 1]
    cov[2, 0] = cov[0, 2]
    cov[2, 1] = cov[1, 2]
    cov /= max(n - 1, 1)
    return c, cov


def _components(points, voxel_mm, max_cells: float = 40e6):
    """Label 26-connected voxel clusters; returns a label per point (0-based).

    Too sparse a cloud for a dense grid of ``voxel_mm`` voxels (more than
    ``max_cells``) gets voxels doubled until it fits (cells counted in floats:
    the product of the sides overflows no integer).
    """
    points = np.ascontiguousarray(points, dtype=float)
    lo, hi, _ = point_bounds(points)  # (finite: the caller kept finite points only)
    span = hi - lo

    def cells(v):
        return float(np.prod(np.floor(span / v) + 1.0))

    while cells(voxel_mm) > max_cells:
        voxel_mm *= 2.0
    ijk = _voxels(points, lo, float(voxel_mm))
    shape = ijk.max(axis=0) + 1
    occ = np.zeros(shape, dtype=bool)
    occ[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    labels, n = ndimage.label(occ, structure=np.ones((3, 3, 3), bool))
    return labels[ijk[:, 0], ijk[:, 1], ijk[:, 2]] - 1, n


def _principal_axes(points):
    """Centroid (3,), axes (3, 3) as columns by decreasing spread, std (3,).

    From the eigenvectors of the covariance (a 3 x 3 problem, not an SVD of
    the N x 3 points: the same axes up to their signs, which no caller uses).
    """
    c, cov = _moments(np.ascontiguousarray(points, dtype=float))
    w, v = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    return c, v[:, order], np.sqrt(np.maximum(w[order], 0.0))


def segment_hand(points, colors=None, viewpoint=(0.0, 0.0, 0.0), skin=None,
                 hand_length=190.0, voxel_mm=8.0, min_points=200,
                 max_range_mm: float = 20_000.0) -> Segmentation:
    """Find the hand in a raw cloud.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        The cloud (mm, world); points with a NaN or infinite coordinate are
        never in the mask.
    colors : ndarray of uint8, shape (N, 3), optional
        Point colours; used with the skin filter when given.
    viewpoint : array_like, shape (3,)
        Where the sensor (or the first camera) is (mm, world).
    skin : object with a ``contains(colors) -> bool mask`` method, optional
        The skin-colour model; :data:`handtrack.cloud.skin.DEFAULT_SKIN` when
        None and colours are given.
    hand_length : float
        Wrist to middle fingertip (mm); bounds the clusters taken for a hand.
    voxel_mm : float
        Voxel size of the connectivity grid.
    max_range_mm : float
        Points farther than this from the viewpoint are never the hand (a
        sensor sees a hand within metres; a stray point kilometres away, or a
        cloud in the wrong unit, would otherwise stretch the grid).

    Returns
    -------
    Segmentation
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    n = len(points)
    vp = np.asarray(viewpoint, dtype=float).reshape(3)
    # a NaN or inf point is never the hand
    points = np.ascontiguousarray(points)
    keep = _in_range(points, vp, float(max_range_mm))
    used_colour = False
    if colors is not None and n:
        mask = _skin_mask(colors, skin)
        # trust colour only when it leaves a hand's worth of points
        if mask is not None and (mask & keep).sum() >= min_points:
            keep = mask & keep
            used_colour = True
    idx = np.flatnonzero(keep)
    if len(idx) < 10:
        empty = np.zeros(n, bool)
        return Segmentation(empty, empty, used_colour, np.array([1.0, 0, 0]), False)
    labels, n_lab = _components(points[idx], voxel_mm)
    counts = np.bincount(labels, minlength=n_lab)
    cands = []
    for lab in np.flatnonzero(counts >= min(min_points, max(10, len(idx) // 20))):
        sel = idx[labels == lab]
        _, _, std = _principal_axes(points[sel])
        # a hand (with some forearm) is neither a speck nor a wall: a uniform
        # bar of length l has std l / sqrt(12), so 0.8 L admits the hand and
        # some 30 cm of forearm, 0.5 L across admits a spread hand
        if not (0.12 * hand_length <= std[0] <= 0.8 * hand_length
                and 0.05 * hand_length <= std[1] <= 0.5 * hand_length):
            continue
        depth = np.median(np.linalg.norm(points[sel] - vp, axis=1))
        cands.append((len(sel), depth, sel))
    best, best_depth = None, np.inf
    if cands:
        # of the clusters holding a hand's worth of points, the nearest
        big = max(c[0] for c in cands)
        for count, depth, sel in cands:
            if count >= 0.25 * big and depth < best_depth:
                best, best_depth = sel, depth
    if best is None:  # nothing hand-like: the largest cluster
        best = idx[labels == np.argmax(counts)]
    cluster = np.zeros(n, dtype=bool)
    cluster[best] = True
    hand_mask, axis, cut = cut_forearm(points, cluster, hand_length)
    return Segmentation(hand_mask, cluster, used_colour, axis, cut,
                        {"cluster_points": int(cluster.sum()), "depth_mm": float(best_depth)})


def _skin_mask(colors, skin):
    try:
        from handtrack.cloud import skin as skin_mod
    except ImportError:  # pragma: no cover - the skin module is part of the package
        return None
    model = skin if skin is not None else getattr(skin_mod, "DEFAULT_SKIN", None)
    if model is None:
        return None
    return np.asarray(skin_mod.skin_mask(np.asarray(colors), model), dtype=bool)


def cut_forearm(points, cluster, hand_length=190.0):
    """Cut the forearm off a hand cluster at the wrist.

    Along the cluster's principal axis, the hand is the wider end (spread
    fingers and thumb against a round forearm); when the cluster is longer
    than a hand, the points farther than ``1.05 * hand_length`` from the
    hand's end are the forearm's.

    Returns
    -------
    mask : ndarray of bool, shape (N,)
    axis : ndarray, shape (3,)
        Unit direction from the wrist toward the fingertips.
    cut : bool
    """
    sel = np.flatnonzero(cluster)
    P = points[sel]
    c, axes, _ = _principal_axes(P)
    s = (P - c) @ axes[:, 0]
    w = (P - c) @ axes[:, 1]
    lo, hi = s.min(), s.max()
    span = hi - lo
    q = max(span * 0.25, 20.0)
    width_lo = np.ptp(w[s < lo + q]) if np.any(s < lo + q) else 0.0
    width_hi = np.ptp(w[s > hi - q]) if np.any(s > hi - q) else 0.0
    axis = axes[:, 0] if width_hi >= width_lo else -axes[:, 0]
    mask = cluster.copy()
    cut = False
    if span > 1.3 * hand_length:
        proj = (P - c) @ axis
        tip = proj.max()
        far = proj < tip - 1.05 * hand_length
        mask[sel[far]] = False
        cut = bool(far.any())
    return mask, axis, cut


def global_pose_candidates(points, hand: HandMeasurements, viewpoint=(0.0, 0.0, 0.0),
                           axis=None) -> list[np.ndarray]:
    """Global poses of an open hand from its points.

    The palm's normal (the smallest principal axis) points to the camera; the
    wrist -> fingers direction is ``axis`` when known (from the forearm cut),
    else both signs of the largest principal axis are returned.

    Returns
    -------
    list of ndarray, shape (26,)
        Full-model poses: translation, rotation vector, every angle 0.
    """
    from scipy.spatial.transform import Rotation

    P = np.asarray(points, dtype=float)
    c, axes, _ = _principal_axes(P)
    vp = np.asarray(viewpoint, dtype=float)
    to_hand = c - vp
    z_w = axes[:, 2] * np.sign(axes[:, 2] @ to_hand or 1.0)  # back of the hand, away from camera
    dirs = [axis] if axis is not None else [axes[:, 0], -axes[:, 0]]
    rest = hand.rest_joints
    # the visible points cover the palm side: aim the rest palm's centroid, shifted to its surface
    rest_c = rest.mean(axis=0) - np.array([0.0, 0.0, hand.palm_thickness / 2])
    out = []
    for x_w in dirs:
        x_w = x_w - (x_w @ z_w) * z_w
        x_w /= np.linalg.norm(x_w)
        if hand.side == "left":
            y_w = np.cross(x_w, z_w)
            R = np.column_stack([x_w, y_w, np.cross(x_w, y_w)])
            S = np.diag([1.0, 1.0, -1.0])
        else:
            y_w = np.cross(z_w, x_w)
            R = np.column_stack([x_w, y_w, z_w])
            S = np.eye(3)
        a = np.zeros(26)
        a[3:6] = Rotation.from_matrix(R).as_rotvec()
        a[0:3] = c - R @ S @ rest_c
        out.append(a)
    return out


def shifted_fingers(params, direction: int) -> np.ndarray:
    """The pose with every finger's angles moved one finger over (report Fig. 18).

    ``direction=+1`` gives each finger the angles of its neighbour toward the
    little finger (index takes middle's, ..., little keeps its own); ``-1``
    the other way. The thumb and the global pose are unchanged.
    """
    a = np.array(params, dtype=float, copy=True)
    src = np.array(params, dtype=float)
    names = ("mcp_flex", "mcp_abd", "pip_flex", "dip_flex")
    for k, f in enumerate(FINGERS):
        j = min(max(k + direction, 0), len(FINGERS) - 1)
        for nm in names:
            a[PARAM_INDEX[f"{f}_{nm}"]] = src[PARAM_INDEX[f"{FINGERS[j]}_{nm}"]]
    return a


__all__ = [
    "Segmentation", "segment_hand", "cut_forearm", "global_pose_candidates", "shifted_fingers",
]
