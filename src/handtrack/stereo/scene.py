"""Synthetic stereo scenes with known geometry, for tests and benchmarks.

Textured planes and spheres are ray-cast into calibrated cameras with the
report's full camera model (distortion and skew), so the true surface under
every pixel is known. :func:`mosaic` (:func:`handtrack.imaging.bayer.mosaic`)
turns a colour image into the raw Bayer mosaic of a camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handtrack.camera.camera import Camera
from handtrack.camera.projection import undistort_points
from handtrack.imaging.bayer import mosaic  # noqa: F401  (re-exported for scenes)

__all__ = [
    "Plane",
    "Sphere",
    "noise_texture",
    "pixel_rays",
    "render",
    "mosaic",
    "look_at",
    "stereo_rig",
]


@dataclass
class Plane:
    """A textured plane: ``origin + s * u_axis + t * v_axis`` (mm).

    ``texture`` (h, w, 3) uint8 RGB covers ``s in [0, w * mm_per_px)`` and
    ``t in [0, h * mm_per_px)``; it repeats (mirrored) beyond.
    """

    origin: np.ndarray
    u_axis: np.ndarray
    v_axis: np.ndarray
    texture: np.ndarray
    mm_per_px: float = 1.0

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.u_axis, self.v_axis)
        return n / np.linalg.norm(n)


@dataclass
class Sphere:
    """A textured sphere (mm); the texture is wrapped in longitude/latitude."""

    centre: np.ndarray
    radius: float
    texture: np.ndarray


def noise_texture(shape: tuple[int, int], rng: np.random.Generator, scales=(1.5, 4.0, 12.0),
                  colour: tuple[float, float, float] | None = None,
                  contrast: float = 1.0) -> np.ndarray:
    """Multi-scale random texture, (h, w, 3) uint8 RGB.

    With ``colour`` (RGB 0..255) the texture is that colour modulated in
    brightness by the noise (``contrast`` 1: about +-40%); without, every
    channel is its own noise.
    """
    h, w = shape
    chans = 1 if colour is not None else 3
    acc = np.zeros((h, w, chans), np.float32)
    for s in scales:
        n = rng.standard_normal((h, w, chans)).astype(np.float32)
        n = cv2.GaussianBlur(n, (0, 0), s).reshape(h, w, chans)
        acc += n / (n.std() + 1e-9)
    acc /= acc.std() + 1e-9
    if colour is None:
        img = 128.0 + 45.0 * contrast * acc
    else:
        img = np.asarray(colour, np.float32) * (1.0 + 0.2 * contrast * acc)
    return np.clip(img, 0, 255).astype(np.uint8)


def pixel_rays(cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """World ray of every pixel centre of ``cam``.

    Returns
    -------
    origin : ndarray, shape (3,)
        The optical centre (mm).
    dirs : ndarray, shape (h, w, 3)
        Unit directions, world frame.
    """
    w, h = cam.image_size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    und = undistort_points(np.stack([u.ravel(), v.ravel()], axis=1), cam).reshape(h, w, 2)
    d = np.concatenate([und, np.ones((h, w, 1))], axis=2)
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    return cam.center, _rows_times(d, cam.R.T)  # R^T d for each pixel


# Large (N, 3) @ (3, 3) products go through einsum: OpenBLAS's threads make them
# orders of magnitude slower on a loaded machine.
def _rows_times(a: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``M @ a[..., :]`` for every row vector of ``a``."""
    return np.einsum("...j,kj->...k", a, M)


def _dot(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...j,j->...", a, np.asarray(v, dtype=float))


def _sample(tex: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return cv2.remap(tex, x.astype(np.float32), y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT_101)


def render(cam: Camera, objects, background: int = 0,
           supersample: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast textured objects into a camera.

    Parameters
    ----------
    cam : Camera
    objects : sequence of Plane or Sphere
    background : int
        Grey level where no object is hit.
    supersample : int
        Rays per pixel side (2: 4 rays per pixel, averaged).

    Returns
    -------
    image : ndarray, shape (h, w, 3), uint8 RGB
    depth : ndarray, shape (h, w), float64
        Ray length to the nearest surface (mm, from the pixel centre's ray),
        inf where nothing is hit.
    """
    if supersample > 1:
        s = int(supersample)
        K = cam.K.copy()
        K[:2] *= s
        K[0, 2] = (cam.K[0, 2] + 0.5) * s - 0.5
        K[1, 2] = (cam.K[1, 2] + 0.5) * s - 0.5
        big = Camera(K=K, dist=cam.dist, R=cam.R, T=cam.T,
                     image_size=(cam.image_size[0] * s, cam.image_size[1] * s))
        img, _ = render(big, objects, background, 1)
        img = cv2.resize(img, cam.image_size, interpolation=cv2.INTER_AREA)
        _, depth = render(cam, objects, background, 1)
        return img, depth
    origin, dirs = pixel_rays(cam)
    h, w = dirs.shape[:2]
    best = np.full((h, w), np.inf)
    image = np.full((h, w, 3), background, np.uint8)
    for obj in objects:
        if isinstance(obj, Plane):
            n = obj.normal
            denom = _dot(dirs, n)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((np.asarray(obj.origin) - origin) @ n) / denom
            hit = np.isfinite(t) & (t > 0) & (t < best)
            p = origin + t[..., None] * dirs - obj.origin
            uu = np.asarray(obj.u_axis, float)
            vv = np.asarray(obj.v_axis, float)
            s_ = _dot(p, uu / np.linalg.norm(uu)) / obj.mm_per_px
            t_ = _dot(p, vv / np.linalg.norm(vv)) / obj.mm_per_px
            col = _sample(obj.texture, np.where(hit, s_, 0), np.where(hit, t_, 0))
        elif isinstance(obj, Sphere):
            oc = origin - np.asarray(obj.centre, float)
            b = _dot(dirs, oc)
            c = oc @ oc - obj.radius ** 2
            disc = b * b - c
            with np.errstate(invalid="ignore"):
                t = -b - np.sqrt(disc)
            hit = (disc > 0) & (t > 0) & (t < best)
            p = oc + np.where(hit, t, 0)[..., None] * dirs
            lon = np.arctan2(p[..., 0], p[..., 2])
            lat = np.arcsin(np.clip(p[..., 1] / obj.radius, -1, 1))
            th, tw = obj.texture.shape[:2]
            col = _sample(obj.texture, (lon / (2 * np.pi) + 0.5) * tw, (lat / np.pi + 0.5) * th)
        else:  # pragma: no cover - programming error
            raise TypeError(f"unknown object {type(obj).__name__}")
        image[hit] = col[hit]
        best = np.where(hit, t, best)
    return image, best


def look_at(centre, target, up=(0.0, -1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """World -> camera ``(R, T)`` of a camera at ``centre`` looking at ``target``.

    OpenCV axes: +z forward, +y down (``up`` is the world's up direction).
    """
    c = np.asarray(centre, float)
    z = np.asarray(target, float) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def stereo_rig(size=(640, 480), focal_px=600.0, baseline_mm=60.0, vergence_deg=0.0,
               dist=(0.0, 0.0, 0.0, 0.0, 0.0), skew=0.0,
               bayer: str | None = None, centre=(0.0, 0.0, 0.0)) -> tuple[Camera, Camera]:
    """Two cameras ``baseline_mm`` apart along world x, looking along world +z.

    With ``vergence_deg`` 0 the optical axes are parallel to world +z;
    otherwise each camera turns inward by that angle. The world origin is at
    ``centre`` between the two.
    """
    w, h = size
    K = np.array([[focal_px, skew, (w - 1) / 2.0], [0, focal_px * 1.0, (h - 1) / 2.0],
                  [0, 0, 1]])
    cams = []
    for sign, name in ((-1, "cam0"), (1, "cam1")):
        c = np.asarray(centre, float) + np.array([sign * baseline_mm / 2.0, 0.0, 0.0])
        ahead = c + np.array([0.0, 0.0, 1.0])
        if vergence_deg:
            a = np.deg2rad(vergence_deg) * -sign
            ahead = c + np.array([np.sin(a), 0.0, np.cos(a)])
        R, T = look_at(c, ahead, up=(0.0, -1.0, 0.0))
        cams.append(Camera(K=K, dist=np.asarray(dist, float), R=R, T=T, image_size=(w, h),
                           bayer=bayer, name=name))
    return cams[0], cams[1]
