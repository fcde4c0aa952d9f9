"""The camera of the report (Bouguet's model, report 2.1).

A :class:`Camera` holds the intrinsics K (fx, skew, cx, fy, cy), the five
distortion terms in OpenCV order (k1, k2, p1, p2, k3 = Bouguet's kc(1..5)),
and the world -> camera pose ``X_cam = R @ X_world + T`` (mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BAYER_PATTERNS = ("RGGB", "BGGR", "GRBG", "GBRG")


@dataclass
class Camera:
    """One calibrated camera.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
    dist : ndarray, shape (5,)
        ``[k1, k2, p1, p2, k3]``.
    R : ndarray, shape (3, 3)
        World -> camera rotation.
    T : ndarray, shape (3,)
        World -> camera translation (mm).
    image_size : tuple of int
        ``(width, height)`` in pixels.
    bayer : str or None
        One of :data:`BAYER_PATTERNS`, or None for colour images.
    name : str
        The camera's name in ``sequence.yaml`` (``cam0``).
    """

    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    T: np.ndarray
    image_size: tuple[int, int]
    bayer: str | None = None
    name: str = "cam0"

    def __post_init__(self):
        self.K = np.asarray(self.K, dtype=float).reshape(3, 3)
        self.dist = np.asarray(self.dist, dtype=float).reshape(5)
        self.R = np.asarray(self.R, dtype=float).reshape(3, 3)
        self.T = np.asarray(self.T, dtype=float).reshape(3)
        self.image_size = (int(self.image_size[0]), int(self.image_size[1]))

    @property
    def center(self) -> np.ndarray:
        """Optical centre in the world frame, shape (3,) (mm)."""
        return -self.R.T @ self.T

    def project(self, points, jacobian: bool = False):
        """Pixels of world points; see :func:`handtrack.camera.projection.project`."""
        from handtrack.camera.projection import project

        return project(points, self, jacobian=jacobian)
