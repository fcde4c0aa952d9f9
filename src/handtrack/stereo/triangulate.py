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
from numba import njit

from handtrack.stereo.rectify import RectifiedPair

__all__ = ["disparity_to_cloud", "merge_clouds"]


def disparity_to_cloud(disp: np.ndarray, pair: RectifiedPair, left_colour_image=None,
                       mask: np.ndarray | None = None, origin: tuple[int, int] | None = None,
                       disparity_offset: float = 0.0, row_step: int = 1
                       ) -> tuple[np.ndarray, np.ndarray]:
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
    origin : (int, int), optional
        ``(x0, y0)``: ``disp`` is a window of the rectified left image whose
        pixel ``(0, 0)`` is the full image's ``(x0, y0)``
        (:mod:`handtrack.stereo.roi`); ``disp`` may then be smaller than
        the pair's images. Default: the whole image.
    disparity_offset : float
        Added to every disparity first (a crop's band offset, pixels).
    row_step : int
        Row ``y`` of ``disp`` is the rectified row ``y0 + row_step * y`` (a
        window of every ``row_step``-th row, :attr:`PairWindow.row_step`).

    Returns
    -------
    points : ndarray, shape (N, 3), float64
        World positions (mm), in row-major pixel order.
    colours : ndarray, shape (N, 3), uint8
        RGB of each point.
    """
    disp = np.asarray(disp)
    H, W = disp.shape
    x0, y0 = (0, 0) if origin is None else (int(origin[0]), int(origin[1]))
    step = int(row_step)
    if step < 1:
        raise ValueError(f"row_step must be >= 1, got {row_step}")
    if x0 < 0 or y0 < 0 or x0 + W > pair.size[0] or y0 + step * (H - 1) + 1 > pair.size[1]:
        raise ValueError(f"disparity is {W}x{H} at ({x0}, {y0}), the rectified pair is "
                         f"{pair.size[0]}x{pair.size[1]}")
    if origin is None and (W, H) != tuple(pair.size):
        raise ValueError(f"disparity is {W}x{H}, the rectified pair is "
                         f"{pair.size[0]}x{pair.size[1]}")
    use_mask = mask is not None
    m = np.ascontiguousarray(mask, dtype=bool) if use_mask else np.zeros((1, 1), bool)
    if use_mask and m.shape != (H, W):
        raise ValueError(f"mask is {m.shape[1]}x{m.shape[0]}, the disparity {W}x{H}")
    if left_colour_image is None:
        col = np.zeros((1, 1, 3), np.uint8)
    else:
        col = np.asarray(left_colour_image)
        if col.shape[:2] != (H, W):
            raise ValueError(f"colour image is {col.shape[1]}x{col.shape[0]}, "
                             f"the disparity {W}x{H}")
        if col.ndim == 2:
            col = col[:, :, None]
        col = np.ascontiguousarray(col[:, :, :3]).astype(np.uint8, copy=False)
    Rw, tw = pair.world_from_rectified()
    Q = np.asarray(pair.Q, dtype=np.float64)
    return _triangulate(np.ascontiguousarray(disp, dtype=np.float32), m, use_mask, col,
                        left_colour_image is not None, Q, np.ascontiguousarray(Rw),
                        np.ascontiguousarray(tw, dtype=np.float64), x0, y0,
                        float(disparity_offset), step)


@njit(cache=True, nogil=True)
def _triangulate(disp, mask, use_mask, col, use_col, Q, Rw, tw, x0, y0, d0, step):
    """Kept pixels -> world points and colours (row-major order); no BLAS call.

    Pixel (x, y) of ``disp`` is the rectified (x0 + x, y0 + step * y), its disparity
    ``d0 + disp[y, x]``.
    """
    H, W = disp.shape
    n = 0
    for y in range(H):
        for x in range(W):
            d = disp[y, x]
            if d + d0 > 0 and np.isfinite(d) and (not use_mask or mask[y, x]):
                n += 1
    pts = np.empty((n, 3), np.float64)
    cols = np.zeros((n, 3), np.uint8)
    grey = col.shape[2] == 1
    k = 0
    for y in range(H):
        yr = Q[1, 1] * (step * y + y0) + Q[1, 3]
        for x in range(W):
            d = disp[y, x]
            if d + d0 > 0 and np.isfinite(d) and (not use_mask or mask[y, x]):
                d = d + d0
                iw = 1.0 / (Q[3, 2] * d + Q[3, 3])
                a = (Q[0, 0] * (x + x0) + Q[0, 3]) * iw
                b = yr * iw
                c = Q[2, 3] * iw
                for j in range(3):
                    pts[k, j] = Rw[j, 0] * a + Rw[j, 1] * b + Rw[j, 2] * c + tw[j]
                if use_col:
                    for j in range(3):
                        cols[k, j] = col[y, x, 0] if grey else col[y, x, j]
                k += 1
    return pts, cols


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
