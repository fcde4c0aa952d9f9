"""Rectification of a calibrated stereo pair (report 2.1).

After rectification both images look along the same direction with the same
intrinsics, and their x axes lie along the baseline: a 3D point appears on the
same row in both images, at columns ``x_left`` and ``x_right = x_left - d``
with the disparity ``d = f * baseline / Z`` (Z the depth in the rectified
left camera, mm).

OpenCV's :func:`cv2.stereoRectify` chooses the rectifying rotations (they
depend only on the relative pose) and the common rectified intrinsics. Its
undistortion ignores the skew term ``K[0, 1]`` of the report's camera model, so
the pixel maps are computed here with the full model instead (distortion then
``u = fx xd + skew yd + cx``); with skew 0 they equal
:func:`cv2.initUndistortRectifyMap`'s. The skew only reaches OpenCV through the
choice of the rectified field of view (``alpha``), which stays a valid choice.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from handtrack.camera.camera import Camera
from handtrack.camera.projection import distort, undistort_points
from handtrack.errors import InputError

__all__ = [
    "RectifiedPair",
    "rectify_pair",
    "cached_rectify_pair",
    "rectify_images",
    "rectify_points",
]


@dataclass(frozen=True, eq=False)
class RectifiedPair:
    """The rectification of one stereo pair, computed once per rig.

    Attributes
    ----------
    map_left, map_right : ndarray, shape (H, W, 2), float32
        For each rectified pixel (x, y), the raw image position (u, v) to
        sample (``cv2.remap`` convention: ``map[..., 0]`` is u).
    fixed_left, fixed_right : tuple of ndarray
        The same maps in OpenCV's fixed-point form (``cv2.convertMaps`` to
        CV_16SC2), about twice as fast to remap with.
    K : ndarray, shape (3, 3)
        Intrinsics of both rectified cameras (no skew, no distortion).
    P1, P2 : ndarray, shape (3, 4)
        Projection matrices of the rectified left and right cameras in the
        rectified left camera's frame; ``P2[0, 3] = -f * baseline_mm``.
    R1, R2 : ndarray, shape (3, 3)
        Rotations from each raw camera's frame to its rectified frame
        (``X_rect = R1 @ X_cam_left``).
    Q : ndarray, shape (4, 4)
        Disparity-to-depth matrix: ``Q @ [x, y, d, 1]`` is the homogeneous
        point in the rectified left camera's frame (mm).
    baseline_mm : float
        Distance between the optical centres (mm).
    size : tuple of int
        ``(width, height)`` of the rectified images (pixels).
    cam_left, cam_right : Camera
        The raw cameras, for going back to the world frame.
    """

    map_left: np.ndarray
    map_right: np.ndarray
    fixed_left: tuple
    fixed_right: tuple
    K: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    Q: np.ndarray
    baseline_mm: float
    size: tuple[int, int]
    cam_left: Camera
    cam_right: Camera

    @property
    def focal_px(self) -> float:
        """Rectified focal length (pixels)."""
        return float(self.K[0, 0])

    def disparity_for_depth(self, depth_mm):
        """Disparity (pixels) of a point at rectified depth ``depth_mm``."""
        return self.focal_px * self.baseline_mm / np.asarray(depth_mm, dtype=float)

    def world_from_rectified(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Rw, tw)`` with ``X_world = Rw @ X_rect + tw`` (mm)."""
        cam = self.cam_left
        Rw = cam.R.T @ self.R1.T
        tw = -cam.R.T @ cam.T
        return Rw, tw


def _raw_map(cam: Camera, R_rect: np.ndarray, K_rect: np.ndarray,
             size: tuple[int, int]) -> np.ndarray:
    """Raw pixel position of every rectified pixel, shape (H, W, 2) float32."""
    w, h = size
    # ray of rectified pixel p in the raw camera frame: R_rect^T K_rect^-1 p
    M = R_rect.T @ np.linalg.inv(K_rect)
    u = np.arange(w, dtype=np.float64)
    v = np.arange(h, dtype=np.float64)[:, None]
    X = M[0, 0] * u + M[0, 1] * v + M[0, 2]
    Y = M[1, 0] * u + M[1, 1] * v + M[1, 2]
    Z = M[2, 0] * u + M[2, 1] * v + M[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = X / Z
        y = Y / Z
    xyd = distort(np.stack([x.ravel(), y.ravel()], axis=1), cam.dist)
    xd = xyd[:, 0].reshape(h, w)
    yd = xyd[:, 1].reshape(h, w)
    K = cam.K
    out = np.empty((h, w, 2), dtype=np.float32)
    out[..., 0] = K[0, 0] * xd + K[0, 1] * yd + K[0, 2]
    out[..., 1] = K[1, 1] * yd + K[1, 2]
    # behind the camera or non-finite: sample outside the image
    bad = ~(Z > 0) | ~np.isfinite(out[..., 0]) | ~np.isfinite(out[..., 1])
    out[bad] = -1e6
    return out


def _check_camera(cam, which: str) -> None:
    if not isinstance(cam, Camera):
        raise InputError(f"expected a handtrack Camera, got {type(cam).__name__}",
                         field=which)
    for name in ("K", "dist", "R", "T"):
        if not np.all(np.isfinite(getattr(cam, name))):
            raise InputError(f"{cam.name}.{name} has non-finite values", field=which)
    if cam.K[0, 0] <= 0 or cam.K[1, 1] <= 0:
        raise InputError(f"{cam.name}.K: focal lengths must be positive", field=which)
    if not np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-6) or np.linalg.det(cam.R) < 0:
        raise InputError(f"{cam.name}.R is not a rotation", field=which)


def rectify_pair(cam_left: Camera, cam_right: Camera, alpha: float = -1.0,
                 size: tuple[int, int] | None = None) -> RectifiedPair:
    """Compute the rectification of a horizontal stereo pair.

    Parameters
    ----------
    cam_left, cam_right : Camera
        The two calibrated cameras (world -> camera poses, mm). ``cam_right``
        must lie to the right of ``cam_left`` (along the left camera's +x,
        roughly), so that disparities are positive.
    alpha : float
        OpenCV's free scaling: 0 keeps only valid pixels in the rectified
        images, 1 keeps every raw pixel (with black borders), -1 (the
        default) OpenCV's own scaling. 0 cost the verging synthetic rig the
        image's borders (where a waving hand goes: 8.1 mm tracking error
        against 5.2 with -1) and, for its diagonal third pair, zoomed 57x.
    size : (int, int), optional
        ``(width, height)`` of the rectified images; default the raw size.

    Returns
    -------
    RectifiedPair

    Raises
    ------
    InputError
        Different image sizes, coincident centres, a vertical rig, or a
        right camera that lies to the left.
    """
    _check_camera(cam_left, "cam_left")
    _check_camera(cam_right, "cam_right")
    if tuple(cam_left.image_size) != tuple(cam_right.image_size):
        raise InputError(
            f"image sizes differ: {cam_left.name} {cam_left.image_size}, "
            f"{cam_right.name} {cam_right.image_size}", field="image_size")
    img_size = tuple(cam_left.image_size)
    out_size = img_size if size is None else (int(size[0]), int(size[1]))

    # relative pose: X_right = R X_left + T
    R = cam_right.R @ cam_left.R.T
    T = cam_right.T - R @ cam_left.T
    baseline = float(np.linalg.norm(T))
    if baseline < 1e-9:
        raise InputError(f"{cam_left.name} and {cam_right.name} have the same optical centre",
                         field="T")
    # OpenCV's rectification has no skew term: it only picks the field of view
    K1 = cam_left.K.copy()
    K1[0, 1] = 0.0
    K2 = cam_right.K.copy()
    K2[0, 1] = 0.0
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        K1, cam_left.dist, K2, cam_right.dist, img_size, R, T.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY, alpha=float(alpha), newImageSize=out_size)
    if abs(P2[1, 3]) > abs(P2[0, 3]):
        raise InputError(
            f"{cam_left.name}-{cam_right.name} is a vertical rig: only horizontal pairs "
            "are supported (rotate the images)", field="stereo_pairs")
    if P2[0, 3] > 0:
        raise InputError(
            f"{cam_right.name} lies to the left of {cam_left.name}: swap the pair",
            field="stereo_pairs")
    K_rect = P1[:3, :3].copy()
    map_l = _raw_map(cam_left, R1, K_rect, out_size)
    map_r = _raw_map(cam_right, R2, P2[:3, :3], out_size)
    fixed_l = cv2.convertMaps(map_l, None, cv2.CV_16SC2)
    fixed_r = cv2.convertMaps(map_r, None, cv2.CV_16SC2)
    return RectifiedPair(
        map_left=map_l, map_right=map_r, fixed_left=fixed_l, fixed_right=fixed_r,
        K=K_rect, P1=P1, P2=P2, R1=R1, R2=R2, Q=Q,
        baseline_mm=float(-P2[0, 3] / P2[0, 0]), size=out_size,
        cam_left=cam_left, cam_right=cam_right)


def _camera_key(cam: Camera) -> tuple:
    return (cam.K.tobytes(), cam.dist.tobytes(), cam.R.tobytes(), cam.T.tobytes(),
            tuple(cam.image_size), cam.bayer, cam.name)


@functools.lru_cache(maxsize=8)
def _cached(key_l, key_r, alpha, size, cams):
    return rectify_pair(cams[0], cams[1], alpha=alpha, size=size)


class _Same:
    """Carries the cameras through lru_cache without taking part in the key."""

    __slots__ = ("cams",)

    def __init__(self, cams):
        self.cams = cams

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, _Same)

    def __getitem__(self, i):
        return self.cams[i]


def cached_rectify_pair(cam_left: Camera, cam_right: Camera, alpha: float = -1.0,
                        size: tuple[int, int] | None = None) -> RectifiedPair:
    """:func:`rectify_pair`, memoised on the cameras' parameters.

    A rig rectifies once: later calls with equal cameras (same K, dist, R, T,
    image size, Bayer pattern and name) return the same
    :class:`RectifiedPair` (8 rigs are kept).
    """
    size = None if size is None else (int(size[0]), int(size[1]))
    return _cached(_camera_key(cam_left), _camera_key(cam_right), float(alpha), size,
                   _Same((cam_left, cam_right)))


def rectify_images(pair: RectifiedPair, left: np.ndarray, right: np.ndarray,
                   interpolation: int = cv2.INTER_LINEAR) -> tuple[np.ndarray, np.ndarray]:
    """Resample a raw image pair into the rectified frames.

    Parameters
    ----------
    pair : RectifiedPair
    left, right : ndarray, shape (h, w) or (h, w, C)
        Raw (already demosaiced) images of the pair's cameras.
    interpolation : int
        OpenCV interpolation flag (``cv2.INTER_LINEAR``; ``cv2.INTER_NEAREST``
        for masks).

    Returns
    -------
    left_rect, right_rect : ndarray, shape (H, W[, C])
        Same dtype as the inputs; pixels that fall outside the raw image are 0.
    """
    w, h = pair.cam_left.image_size
    for name, img in (("left", left), ("right", right)):
        if img.shape[0] != h or img.shape[1] != w:
            raise InputError(f"image is {img.shape[1]}x{img.shape[0]}, the camera is {w}x{h}",
                             field=name)
    out = []
    for img, fixed in ((left, pair.fixed_left), (right, pair.fixed_right)):
        src = img.view(np.uint8) if img.dtype == bool else img
        res = cv2.remap(src, fixed[0], fixed[1], interpolation,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        out.append(res.astype(bool) if img.dtype == bool else res)
    return out[0], out[1]


def rectify_points(pair: RectifiedPair, points_px: np.ndarray, side: str = "left"
                   ) -> np.ndarray:
    """Map raw pixel positions to rectified pixel positions.

    Parameters
    ----------
    pair : RectifiedPair
    points_px : ndarray, shape (N, 2)
        Raw (distorted) pixel positions (u, v) in the ``side`` camera.
    side : {'left', 'right'}

    Returns
    -------
    ndarray, shape (N, 2)
        Positions (x, y) in the rectified image of that side; NaN where the
        distortion has no inverse (far outside the calibrated image).
    """
    if side not in ("left", "right"):
        raise ValueError("side must be 'left' or 'right'")
    cam = pair.cam_left if side == "left" else pair.cam_right
    R_rect, P = (pair.R1, pair.P1) if side == "left" else (pair.R2, pair.P2)
    xy = undistort_points(np.asarray(points_px, dtype=np.float64).reshape(-1, 2), cam)
    # rotate the rays into the rectified frame, then the rectified K (no BLAS call)
    M = P[:3, :3] @ R_rect
    ray = np.stack([xy[:, 0], xy[:, 1], np.ones(len(xy))], axis=1)
    p = np.einsum("nj,kj->nk", ray, M)
    with np.errstate(divide="ignore", invalid="ignore"):
        return p[:, :2] / p[:, 2:]
