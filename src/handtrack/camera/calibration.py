"""Chessboard calibration of one camera or a stereo pair (report 2.1).

As in the report, OpenCV finds the inner corners of a chessboard seen in many
views (:func:`cv2.findChessboardCorners`, refined by :func:`cv2.cornerSubPix`)
and calibrates from them (:func:`cv2.calibrateCamera`,
:func:`cv2.stereoCalibrate`) with the five-term distortion model and no skew.

A stereo pair is calibrated camera by camera first, then jointly. The joint
step refines everything (intrinsics and the pose between the cameras, from
the mono estimates: ``CALIB_USE_INTRINSIC_GUESS``) unless ``fix_intrinsic``;
on the 25 real pairs of ``stereo-chessboard`` the refinement gives the lower
RMS reprojection error (0.174 px against 0.178 px with the intrinsics fixed)
and a baseline nearer the recording author's own.

The board's corners are the object points ``(i * square_mm, j * square_mm,
0)``, so every length that comes out (T) is in millimetres.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import numpy as np

from handtrack.camera.camera import Camera
from handtrack.errors import InputError

__all__ = [
    "board_points",
    "find_corners",
    "detect_corners",
    "calibrate_mono",
    "calibrate_mono_from_corners",
    "calibrate_stereo",
    "calibrate_stereo_from_corners",
]

_SUBPIX_WINDOW = (11, 11)


def board_points(board=(9, 6), square_mm: float = 1.0) -> np.ndarray:
    """The board's inner corners in its own frame, in OpenCV's corner order.

    Parameters
    ----------
    board : (int, int)
        Inner corners per row and per column, ``(columns, rows)`` as OpenCV's
        ``patternSize`` (9x6 for the usual 10x7-square board).
    square_mm : float
        Side of a square (mm).

    Returns
    -------
    ndarray, shape (columns * rows, 3)
        ``(i * square_mm, j * square_mm, 0)``, i fastest.
    """
    nx, ny = int(board[0]), int(board[1])
    j, i = np.mgrid[0:ny, 0:nx]
    return np.column_stack([i.ravel(), j.ravel(), np.zeros(nx * ny)]) * float(square_mm)


def _grey(image) -> np.ndarray:
    import cv2

    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim == 3:
        a = cv2.cvtColor(a, cv2.COLOR_RGBA2GRAY if a.shape[2] == 4 else cv2.COLOR_RGB2GRAY)
    if a.ndim != 2:
        raise ValueError(f"an image must be (H, W) or (H, W, 3), got shape {a.shape}")
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a * (255.0 / max(float(a.max()), 1e-12))), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(a)


def find_corners(image, board=(9, 6)) -> np.ndarray | None:
    """The inner corners of a chessboard in an image, to a fraction of a pixel.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 3)
        Grey or RGB image (uint8 best; others are scaled to 0..255).
    board : (int, int)
        Inner corners ``(columns, rows)``.

    Returns
    -------
    ndarray, shape (columns * rows, 2) or None
        Pixel positions (u, v) in OpenCV's order (row by row), or None if the
        whole board was not found.
    """
    import cv2

    g = _grey(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(g, (int(board[0]), int(board[1])), flags=flags)
    if not found:
        return None
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-3)
    corners = cv2.cornerSubPix(g, corners.astype(np.float32), _SUBPIX_WINDOW, (-1, -1), crit)
    return corners.reshape(-1, 2).astype(float)


def _load(image, what):
    """An image from a path or an array; InputError for an unreadable file."""
    if isinstance(image, (str, os.PathLike)):
        import cv2

        a = cv2.imread(os.fspath(image), cv2.IMREAD_GRAYSCALE)
        if a is None:
            raise InputError("cannot be read as an image", image)
        return a
    a = np.asarray(image)
    if a.ndim not in (2, 3):
        raise InputError(f"{what} is not an image (shape {a.shape})")
    return a


def detect_corners(images: Sequence, board=(9, 6),
                   progress: Callable[[int, int], None] | None = None):
    """Chessboard corners in each of several images.

    Parameters
    ----------
    images : sequence of path or ndarray
        All of one size.
    board : (int, int)
        Inner corners ``(columns, rows)``.
    progress : callable(done, total), optional
        Called after each image.

    Returns
    -------
    corners : list of (ndarray, shape (M, 2)) or None
        One per image; None where the board was not found.
    image_size : (int, int)
        ``(width, height)``.

    Raises
    ------
    InputError
        An unreadable image, or images of different sizes.
    """
    corners, size = [], None
    for k, im in enumerate(images):
        a = _load(im, f"image {k}")
        s = (int(a.shape[1]), int(a.shape[0]))
        if size is None:
            size = s
        elif s != size:
            where = im if isinstance(im, (str, os.PathLike)) else None
            raise InputError(f"image is {s[0]}x{s[1]}, the first one {size[0]}x{size[1]}",
                             where)
        corners.append(find_corners(a, board))
        if progress is not None:
            progress(k + 1, len(images))
    return corners, size


def _check_args(board, square_mm):
    if len(board) != 2 or min(int(board[0]), int(board[1])) < 2:
        raise InputError(f"board must be two counts of inner corners, both >= 2, got {board}")
    if not square_mm > 0:
        raise InputError(f"square size must be positive, got {square_mm}")


def _mono(obj, pts, size, flags):
    import cv2

    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        rms, K, D, rvecs, tvecs = cv2.calibrateCamera(
            [obj.astype(np.float32)] * len(pts), [p.astype(np.float32) for p in pts],
            size, None, None, flags=flags, criteria=crit)
    except cv2.error as exc:
        raise InputError(f"calibration failed with {len(pts)} views: "
                         f"{str(exc).strip().splitlines()[-1]}") from None
    return float(rms), K, D.ravel()[:5], rvecs, tvecs


def calibrate_mono(images: Sequence, board=(9, 6), square_mm: float = 1.0, *, flags: int = 0,
                   progress: Callable[[int, int], None] | None = None):
    """Calibrate one camera from views of a chessboard.

    Parameters
    ----------
    images : sequence of path or ndarray
        Views of the board, all of one size.
    board : (int, int)
        Inner corners ``(columns, rows)``.
    square_mm : float
        Side of a square (mm).
    flags : int
        Extra flags for :func:`cv2.calibrateCamera` (for example
        ``cv2.CALIB_FIX_K3``); the rational, thin prism and tilted models are
        not allowed (the model here has five terms).
    progress : callable(done, total), optional
        Called after each image's corner detection.

    Returns
    -------
    cam : Camera
        Intrinsics, five distortion terms, pose R = I, T = 0, ``bayer`` None.
    rms : float
        RMS reprojection error (px) over all corners: the square root of the
        mean of squared distances, as returned by OpenCV.
    used : list of int
        Indices of the views where the board was found.
    skipped : list of int
        Indices of the views where it was not.

    Raises
    ------
    InputError
        No view with the board, an unreadable image, images of different sizes.
    """
    _check_args(board, square_mm)
    _check_flags(flags)
    corners, size = detect_corners(images, board, progress)
    return calibrate_mono_from_corners(corners, size, board, square_mm, flags=flags)


def calibrate_mono_from_corners(corners: Sequence, image_size, board=(9, 6),
                                square_mm: float = 1.0, *, flags: int = 0):
    """:func:`calibrate_mono` from corners already found (:func:`detect_corners`).

    Parameters
    ----------
    corners : sequence of (ndarray, shape (M, 2)) or None
        One per view; None where the board was not found.
    image_size : (int, int)
        ``(width, height)``.
    board, square_mm, flags
        As for :func:`calibrate_mono`.

    Returns
    -------
    cam, rms, used, skipped
        As for :func:`calibrate_mono`.
    """
    _check_args(board, square_mm)
    _check_flags(flags)
    used = [k for k, c in enumerate(corners) if c is not None]
    skipped = [k for k, c in enumerate(corners) if c is None]
    if not used:
        raise InputError(f"no {board[0]}x{board[1]} chessboard found in any of the "
                         f"{len(corners)} images")
    rms, K, D, _, _ = _mono(board_points(board, square_mm), [corners[k] for k in used],
                           image_size, flags)
    return Camera(K, D, np.eye(3), np.zeros(3), image_size, None, "cam0"), rms, used, skipped


def _check_flags(flags):
    import cv2

    bad = cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL | cv2.CALIB_TILTED_MODEL
    if flags & bad:
        raise ValueError("the rational, thin prism and tilted models have more than five "
                         "distortion terms")


def calibrate_stereo(left_images: Sequence, right_images: Sequence, board=(9, 6),
                     square_mm: float = 1.0, *, fix_intrinsic: bool = False,
                     flags: int = 0, progress: Callable[[int, int], None] | None = None):
    """Calibrate a stereo pair from pairs of views of a chessboard.

    Each camera is first calibrated alone (:func:`cv2.calibrateCamera`) from
    every view where it sees the board, then both together
    (:func:`cv2.stereoCalibrate`) from the pairs where both see it.

    Parameters
    ----------
    left_images, right_images : sequence of path or ndarray
        The pairs, same length, same order; all images of one camera of one size.
    board : (int, int)
        Inner corners ``(columns, rows)``.
    square_mm : float
        Side of a square (mm).
    fix_intrinsic : bool
        Keep the mono intrinsics in the joint step (``CALIB_FIX_INTRINSIC``)
        instead of refining them with the pose (``CALIB_USE_INTRINSIC_GUESS``,
        the default, which reaches the lower RMS).
    flags : int
        Extra flags for both calibrations (five-term models only).
    progress : callable(done, total), optional
        Called after each image's corner detection (2 per pair).

    Returns
    -------
    cam_left, cam_right : Camera
        Named ``cam0`` and ``cam1``. The left camera is the world frame
        (R = I, T = 0); the right one has ``X_right = R X_left + T``, T in mm.
    rms : dict
        RMS reprojection errors (px): ``'left'`` and ``'right'`` of the mono
        calibrations, ``'stereo'`` of the joint one (over the corners of both
        cameras).
    used : list of int
        Indices of the pairs used in the joint calibration.
    skipped : list of (int, str)
        The other pairs: index and which image lacks the board, ``'left'``,
        ``'right'`` or ``'both'``.

    Raises
    ------
    InputError
        Different numbers of left and right images, no pair with the board
        in both, an unreadable image, images of different sizes.
    """

    _check_args(board, square_mm)
    _check_flags(flags)
    n = len(left_images)
    if len(right_images) != n:
        raise InputError(f"{n} left images but {len(right_images)} right images")
    total = 2 * n

    def prog(offset):
        if progress is None:
            return None
        return lambda done, _total: progress(offset + done, total)

    cl, size_l = detect_corners(left_images, board, prog(0))
    cr, size_r = detect_corners(right_images, board, prog(n))
    return calibrate_stereo_from_corners(cl, cr, size_l, size_r, board, square_mm,
                                         fix_intrinsic=fix_intrinsic, flags=flags)


def calibrate_stereo_from_corners(corners_left: Sequence, corners_right: Sequence,
                                  size_left, size_right, board=(9, 6), square_mm: float = 1.0,
                                  *, fix_intrinsic: bool = False, flags: int = 0):
    """:func:`calibrate_stereo` from corners already found (:func:`detect_corners`).

    Parameters
    ----------
    corners_left, corners_right : sequence of (ndarray, shape (M, 2)) or None
        One per pair; None where the board was not found.
    size_left, size_right : (int, int)
        ``(width, height)`` of each camera's images.
    board, square_mm, fix_intrinsic, flags
        As for :func:`calibrate_stereo`.

    Returns
    -------
    cam_left, cam_right, rms, used, skipped
        As for :func:`calibrate_stereo`.
    """
    import cv2

    _check_args(board, square_mm)
    _check_flags(flags)
    cl, cr = list(corners_left), list(corners_right)
    n = len(cl)
    if len(cr) != n:
        raise InputError(f"{n} left images but {len(cr)} right images")
    used = [k for k in range(n) if cl[k] is not None and cr[k] is not None]
    skipped = [(k, "both" if cl[k] is None and cr[k] is None else
                "left" if cl[k] is None else "right")
               for k in range(n) if cl[k] is None or cr[k] is None]
    if not used:
        raise InputError(f"no {board[0]}x{board[1]} chessboard found in both images of any of "
                         f"the {n} pairs")
    obj = board_points(board, square_mm)
    size_l, size_r = tuple(size_left), tuple(size_right)
    rms_l, K1, D1, _, _ = _mono(obj, [c for c in cl if c is not None], size_l, flags)
    rms_r, K2, D2, _, _ = _mono(obj, [c for c in cr if c is not None], size_r, flags)
    sflags = flags | (cv2.CALIB_FIX_INTRINSIC if fix_intrinsic else cv2.CALIB_USE_INTRINSIC_GUESS)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        out = cv2.stereoCalibrate(
            [obj.astype(np.float32)] * len(used),
            [cl[k].astype(np.float32) for k in used], [cr[k].astype(np.float32) for k in used],
            K1, D1.reshape(1, 5).copy(), K2, D2.reshape(1, 5).copy(), size_l,
            flags=sflags, criteria=crit)
    except cv2.error as exc:
        raise InputError(f"stereo calibration failed with {len(used)} pairs: "
                         f"{str(exc).strip().splitlines()[-1]}") from None
    rms_s, K1, D1, K2, D2, R, T = out[:7]
    cam_l = Camera(K1, np.ravel(D1)[:5], np.eye(3), np.zeros(3), size_l, None, "cam0")
    cam_r = Camera(K2, np.ravel(D2)[:5], R, np.ravel(T), size_r, None, "cam1")
    rms = {"left": rms_l, "right": rms_r, "stereo": float(rms_s)}
    return cam_l, cam_r, rms, used, skipped
