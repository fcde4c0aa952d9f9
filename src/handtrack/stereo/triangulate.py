"""From disparity maps to coloured 3D clouds in the world frame (report 2.1).

A rectified pixel ``(x, y)`` with disparity ``d`` is the point
``Q @ [x, y, d, 1]`` of the rectified left camera; undoing the rectifying
rotation R1 and the left camera's pose puts it in the world frame (mm).
Clouds of several pairs are merged by concatenation, optionally thinned to one
point per voxel (the mean of the points and colours that fall in it), as the
report does when more than two cameras see the hand [11].
"""

from __future__ import annotations

import numpy as np

from handtrack.stereo.rectify import RectifiedPair

__all__ = ["disparity_to_cloud", "merge_clouds"]


def disparity_to_cloud(disp: np.ndarray, pair: RectifiedPair, left_colour_image=None,
                       mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate a disparity map of a rectified pair.

    Parameters
    ----------
    disp : ndarray, shape (H, W)
        Disparity of the rectified left image (pixels), NaN (or <= 0) where
        unknown.
    pair : RectifiedPair
        The rectification the disparity was computed in.
    left_colour_image : ndarray, shape (H, W, 3) or (H, W), optional
        The rectified left image (RGB, or grey repeated into three channels),
        for the points' colours; None gives zeros.
    mask : ndarray of bool, shape (H, W), optional
        Only these pixels are triangulated.

    Returns
    -------
    points : ndarray, shape (N, 3), float64
        World positions (mm), in row-major pixel order.
    colours : ndarray, shape (N, 3), uint8
        RGB of each point.
    """
    disp = np.asarray(disp)
    H, W = disp.shape
    if (W, H) != tuple(pair.size):
        raise ValueError(f"disparity is {W}x{H}, the rectified pair is "
                         f"{pair.size[0]}x{pair.size[1]}")
    with np.errstate(invalid="ignore"):
        keep = np.isfinite(disp) & (disp > 0)
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool)
    ys, xs = np.nonzero(keep)
    d = disp[ys, xs].astype(np.float64)
    Q = pair.Q
    X = Q[0, 0] * xs + Q[0, 3]
    Y = Q[1, 1] * ys + Q[1, 3]
    Z = np.full_like(d, Q[2, 3])
    Wh = Q[3, 2] * d + Q[3, 3]
    rect = np.stack([X / Wh, Y / Wh, Z / Wh], axis=1)
    Rw, tw = pair.world_from_rectified()
    points = rect @ Rw.T + tw
    if left_colour_image is None:
        colours = np.zeros((len(points), 3), np.uint8)
    else:
        img = np.asarray(left_colour_image)
        if img.shape[:2] != (H, W):
            raise ValueError(f"colour image is {img.shape[1]}x{img.shape[0]}, "
                             f"the disparity {W}x{H}")
        c = img[ys, xs]
        if c.ndim == 1:
            c = np.repeat(c[:, None], 3, axis=1)
        colours = np.ascontiguousarray(c[:, :3]).astype(np.uint8, copy=False)
    return points, colours


def merge_clouds(clouds, voxel_mm: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Merge the clouds of several stereo pairs.

    Parameters
    ----------
    clouds : sequence of (points (N_i, 3), colours (N_i, 3))
        World clouds (mm) and their RGB colours (uint8).
    voxel_mm : float, optional
        If given, points are grouped in cubic voxels of this side (mm, aligned
        on the world origin) and each occupied voxel becomes one point: the
        mean of its points, with their mean colour. Points seen by two pairs
        are then not counted twice.

    Returns
    -------
    points : ndarray, shape (N, 3), float64
    colours : ndarray, shape (N, 3), uint8
    """
    pts = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p, _ in clouds]
    cols = []
    for (_, c), pp in zip(clouds, pts, strict=True):
        c = np.zeros((len(pp), 3), np.uint8) if c is None else np.asarray(c).reshape(-1, 3)
        if len(c) != len(pp):
            raise ValueError(f"a cloud has {len(pp)} points and {len(c)} colours")
        cols.append(c.astype(np.uint8, copy=False))
    points = np.concatenate(pts, axis=0) if pts else np.zeros((0, 3))
    colours = np.concatenate(cols, axis=0) if cols else np.zeros((0, 3), np.uint8)
    if voxel_mm is None or len(points) == 0:
        return points, colours
    if not voxel_mm > 0:
        raise ValueError(f"voxel_mm must be positive, got {voxel_mm}")
    keys = np.floor(points / float(voxel_mm)).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    m = len(counts)
    out_p = np.stack([np.bincount(inverse, points[:, k], m) for k in range(3)], axis=1)
    out_c = np.stack([np.bincount(inverse, colours[:, k].astype(np.float64), m)
                      for k in range(3)], axis=1)
    out_p /= counts[:, None]
    out_c = np.clip(np.rint(out_c / counts[:, None]), 0, 255).astype(np.uint8)
    return out_p, out_c
