"""Synthetic cameras and depth sensor, and what they see of a :class:`Scene`.

>>> cams = make_rig(2, (640, 480))                  # doctest: +SKIP
>>> view = CameraView(cams[0])                      # rays computed once
>>> rgb, mask, depth = view.render(scene, rng)      # doctest: +SKIP
"""

from __future__ import annotations

import cv2
import numpy as np

from handtrack.camera.camera import Camera
from handtrack.synth.scene import make_tiles
from handtrack.synth.trace import MAT_HAND, MAT_NONE

__all__ = ["CameraView", "DepthSensor", "look_at", "make_rig", "RIG_TARGET"]

#: Where the cameras verge (world mm): in front of the rig, where the hand is.
RIG_TARGET = (0.0, 0.0, 450.0)


def look_at(center, target, up=(0.0, -1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """World -> camera ``R, T`` of a camera at ``center`` looking at ``target``.

    OpenCV axes: z along the view, y down (``up`` is the world's up, -y).
    """
    c = np.asarray(center, float)
    z = np.asarray(target, float) - c
    z /= np.linalg.norm(z)
    y = -np.asarray(up, float)
    y = y - (y @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    R = np.vstack([x, y, z])
    return R, -R @ c


def make_rig(n_cameras: int = 2, image_size=(640, 480), baseline: float = 80.0,
             target=RIG_TARGET, bayer: str | None = "RGGB") -> list[Camera]:
    """Calibrated cameras of a small verging rig.

    Parameters
    ----------
    n_cameras : {2, 3}
        Two cameras side by side ``baseline`` apart (cam0 on the left, at
        ``x = -baseline / 2``); a third one above their middle.
    image_size : (width, height)
    baseline : float
        Distance between cam0 and cam1 (mm).
    target : (3,)
        The point all cameras look at.
    bayer : str or None
        Pattern of the raw images.

    Returns
    -------
    list of Camera
        Focal length about 1.1 image widths (700 px at 640), principal point a
        few pixels off centre, small barrel distortion, slightly different per
        camera.
    """
    if n_cameras not in (2, 3):
        raise ValueError(f"n_cameras must be 2 or 3, got {n_cameras}")
    w, h = int(image_size[0]), int(image_size[1])
    s = w / 640.0
    centers = [(-baseline / 2, 0.0, 0.0), (baseline / 2, 0.0, 0.0),
               (0.0, -0.75 * baseline, 10.0)][:n_cameras]
    specs = [(700.0, 702.0, 3.0, -2.0, (-0.06, 0.03, 0.0004, -0.0003, 0.0)),
             (705.0, 704.0, -4.0, 3.0, (-0.05, 0.02, -0.0003, 0.0002, 0.0)),
             (698.0, 699.0, 2.0, 4.0, (-0.055, 0.025, 0.0002, 0.0004, 0.0))]
    cams = []
    for i, (c, (fx, fy, dx, dy, dist)) in enumerate(zip(centers, specs, strict=False)):
        K = np.array([[fx * s, 0.0, (w - 1) / 2 + dx * s], [0.0, fy * s, (h - 1) / 2 + dy * s],
                      [0.0, 0.0, 1.0]])
        R, T = look_at(c, target)
        cams.append(Camera(K=K, dist=np.array(dist), R=R, T=T, image_size=(w, h),
                           bayer=bayer, name=f"cam{i}"))
    return cams


def _see_wall(wall, origin, dirs):
    """The background of a fixed view: (t, rgb, normal) for :meth:`Scene.trace`."""
    if wall is None:
        return (np.full(len(dirs), np.inf), np.zeros((len(dirs), 3), np.float32), np.zeros(3))
    t, rgb = wall.see(origin, dirs)
    return t, rgb, wall.normal


def _pixel_grid(w: int, h: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return np.column_stack([u.ravel(), v.ravel()])


def _to_8bit(lin: np.ndarray) -> np.ndarray:
    """Linear intensity to 8-bit levels with a gamma of 2 (float32)."""
    return 255.0 * np.sqrt(np.clip(lin, 0.0, 1.0))


class CameraView:
    """A camera's pixel rays, computed once, and rendering through them.

    Parameters
    ----------
    cam : Camera
    wall : Wall, optional
        The wall behind the hand (seen once, as the camera does not move).
    gain : float
        Exposure of this camera (a small difference between cameras is real).
    noise : float
        Standard deviation of the sensor noise (8-bit levels).
    blur : float
        Standard deviation (pixels) of the lens blur applied before sampling.
    """

    def __init__(self, cam: Camera, wall=None, gain: float = 1.0, noise: float = 1.5,
                 blur: float = 0.6):
        from handtrack.camera.projection import rays

        self.cam = cam
        w, h = cam.image_size
        _, self.dirs = rays(_pixel_grid(w, h), cam)
        bad = ~np.isfinite(self.dirs).all(axis=1)
        self.dirs[bad] = cam.R[2]  # outside the distortion's domain: look straight
        self.origin = cam.center
        self.tiles = make_tiles(self.dirs, (w, h))
        self.axis_cos = self.dirs @ cam.R[2]  # depth = t * axis_cos
        self.background = _see_wall(wall, self.origin, self.dirs)
        self._noise_bank = None
        self.eps_rel = 0.3 / cam.K[0, 0]
        self.gain, self.noise, self.blur = float(gain), float(noise), float(blur)

    def render(self, scene, rng: np.random.Generator | None = None, depth: bool = False):
        """Render ``scene``.

        Parameters
        ----------
        scene : Scene
        rng : numpy.random.Generator, optional
            Source of the sensor noise; without it the image has none.
        depth : bool
            Also return the depth map.

        Returns
        -------
        rgb : ndarray, shape (H, W, 3), uint8
            The colour image (lens blur, and sensor noise when ``rng`` is
            given).
        mask : ndarray, shape (H, W), bool
            Pixels seeing the hand (not the sleeve or the wall).
        depth : ndarray, shape (H, W), float32
            Only with ``depth=True``: camera-frame z of what each pixel sees
            (mm), inf for nothing.
        """
        w, h = self.cam.image_size
        geo, lin = scene.trace(self.origin, self.dirs, self.eps_rel, self.tiles, self.background)
        mat = geo[:, 1]
        img = lin.reshape(h, w, 3)
        if self.gain != 1.0:
            img *= np.float32(self.gain)
        if self.blur > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur)
        img = _to_8bit(img)
        if rng is not None and self.noise > 0:
            img += self._noise(rng)
        rgb = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        mask = (mat == MAT_HAND).reshape(h, w)
        if not depth:
            return rgb, mask
        z = np.where(mat != MAT_NONE, geo[:, 0] * self.axis_cos, np.inf)
        return rgb, mask, z.reshape(h, w).astype(np.float32)

    def _noise(self, rng: np.random.Generator) -> np.ndarray:
        """Sensor noise for one frame: a random window of a noise field made once."""
        w, h = self.cam.image_size
        m = 32
        if self._noise_bank is None:
            self._noise_bank = np.float32(self.noise) * rng.standard_normal(
                (h + m, w + m, 3), dtype=np.float32)
        i, j = rng.integers(0, m, 2)
        return self._noise_bank[i:i + h, j:j + w]


class DepthSensor:
    """A depth camera: a pinhole grid of rays from a viewpoint.

    Parameters
    ----------
    position : (3,)
        Optical centre (world mm).
    target : (3,)
        The point it looks at.
    size : (width, height)
    fov_deg : float
        Horizontal field of view.
    wall : Wall, optional
        The wall behind the hand.
    """

    def __init__(self, position=(0.0, -60.0, -20.0), target=RIG_TARGET, size=(320, 240),
                 fov_deg: float = 58.0, wall=None):
        w, h = int(size[0]), int(size[1])
        R, T = look_at(position, target)
        f = 0.5 * w / np.tan(np.radians(fov_deg) / 2)
        self.K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
        self.R, self.T, self.size = R, T, (w, h)
        self.position = np.asarray(position, float)
        self.direction = R[2].copy()
        uv = _pixel_grid(w, h)
        d = np.column_stack([(uv[:, 0] - self.K[0, 2]) / f, (uv[:, 1] - self.K[1, 2]) / f,
                             np.ones(len(uv))])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        self.dirs = d @ R
        self.tiles = make_tiles(self.dirs, (w, h))
        self.axis_cos = self.dirs @ R[2]
        self.eps_rel = 0.3 / f
        self.background = _see_wall(wall, self.position, self.dirs)

    def capture(self, scene, rng: np.random.Generator, sigma_400: float = 1.0,
                drop: float = 0.03, holes: int = 6, grazing: float = 0.15,
                max_range: float = 1500.0):
        """A noisy, holey coloured point cloud of ``scene``.

        Parameters
        ----------
        sigma_400 : float
            Depth noise (mm, standard deviation of the depth, the point moving
            along its ray) at 400 mm; it grows with the square of the depth.
        drop : float
            Fraction of pixels dropped at random.
        holes : int
            Mean number of dropped patches (discs of 2-8 pixels radius).
        grazing : float
            Pixels whose surface is seen at ``|cos| < grazing`` are dropped.
        max_range : float
            Farther points are dropped (mm).

        Returns
        -------
        points : ndarray, shape (N, 3)
            World points (mm).
        colors : ndarray, shape (N, 3), uint8
        material : ndarray, shape (N,), int8
            What each point is on (hand, sleeve, wall).
        true_points : ndarray, shape (N, 3)
            The points before noise.
        """
        w, h = self.size
        geo, lin = scene.trace(self.position, self.dirs, self.eps_rel, self.tiles,
                               self.background)
        t = geo[:, 0].astype(float)
        mat = geo[:, 1].astype(np.int8)
        normals = geo[:, 2:5].astype(float)
        z = t * self.axis_cos
        cosv = -np.einsum("ij,ij->i", normals, self.dirs)
        keep = (mat != MAT_NONE) & (z < max_range) & (np.abs(cosv) >= grazing)
        keep &= rng.random(len(t)) >= drop
        hole = np.zeros((h, w), np.uint8)
        for _ in range(rng.poisson(holes)):
            cv2.circle(hole, (int(rng.integers(0, w)), int(rng.integers(0, h))),
                       int(rng.integers(2, 9)), 1, -1)
        keep &= hole.ravel() == 0
        sigma = sigma_400 * (z[keep] / 400.0) ** 2
        tn = t[keep] + rng.normal(0.0, 1.0, keep.sum()) * sigma / self.axis_cos[keep]
        true_pts = self.position + t[keep, None] * self.dirs[keep]
        pts = self.position + tn[:, None] * self.dirs[keep]
        col = np.clip(np.rint(_to_8bit(lin[keep])), 0, 255).astype(np.uint8)
        return pts, col, mat[keep], true_pts
