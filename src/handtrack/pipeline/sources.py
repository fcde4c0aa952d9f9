"""Sources: where frames come from. Each is an iterable of :class:`Frame`.

* :class:`SequenceSource`: a sequence folder (``docs/formats.md``),
  its images (reconstructed by stereo) or its clouds;
* :class:`RigSource`: a calibrated camera rig whose images are given as
  arrays, pushed one frame at a time (a running camera) or as an iterable;
* :class:`CloudSource`: any iterable of ``(points, colours)``.

A source is any iterable of frames; the tracking (:func:`handtrack.pipeline.track`)
also reads these attributes when present: ``kind`` (``'images'`` or
``'clouds'``), ``cameras`` (dict name -> Camera) and ``stereo_pairs`` (for
images), ``viewpoint`` (the sensor's centre, world mm, shape (3,)), ``fps``,
``frames`` (count, or None when unknown), ``side``, ``hand_path``,
``ground_truth_path``, ``skin`` (a skin model file), ``path``.
:func:`open_source` turns a path or an iterable into a source.
"""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from handtrack.cloud.ply import read_cloud_counted
from handtrack.cloud.units import UNITS_MM, cloud_extent, looks_like_metres
from handtrack.errors import InputError
from handtrack.io.sequence import Sequence, default_stereo_pairs, read_sequence
from handtrack.pipeline.frame import Frame
from handtrack.stereo.sequence import read_image

__all__ = ["SequenceSource", "RigSource", "CloudSource", "open_source", "cloud_in_mm"]

SOURCE_KINDS = ("auto", "images", "clouds", "depth")


def _first_centre(cameras) -> np.ndarray:
    return next(iter(cameras.values())).center


def stereo_views(cameras, pairs) -> np.ndarray | None:
    """The centres of each stereo pair's two cameras, shape (K, 2, 3), world mm (None
    without pairs).

    What the tracker judges its model's visibility from: a stereo cloud holds
    only the surface both cameras of a pair saw (:class:`~handtrack.fit.tracker.Tracker`'s
    ``viewpoints``).
    """
    views = [[cameras[a].center, cameras[b].center] for a, b in pairs
             if a in cameras and b in cameras]
    if not views:
        return None
    return np.array(views, dtype=float)


def _check_unit(unit: str) -> str:
    if unit not in UNITS_MM:
        raise InputError(f"unknown unit {unit!r}: expected {' or '.join(UNITS_MM)}",
                         field="--unit")
    return unit


def cloud_in_mm(points: np.ndarray, unit: str, where) -> np.ndarray:
    """A cloud written in ``unit``, in mm; a cloud in "mm" that looks like metres is refused.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
    unit : {'mm', 'cm', 'm'}
        The unit the cloud is written in.
    where : str or path
        The file (or item) named in the error.

    Raises
    ------
    InputError
        ``unit == 'mm'`` and the cloud spans less than 5 units
        (:func:`handtrack.cloud.units.looks_like_metres`): a hand in mm is
        100-200 units across.
    """
    if unit == "mm":
        if looks_like_metres(points):
            raise InputError(f"coordinates look like metres (the cloud is "
                             f"{cloud_extent(points):.3g} units across; a hand is 100-200 mm): "
                             "use --unit m (unit='m')", where)
        return points
    return points * UNITS_MM[unit]


class SequenceSource:
    """The frames of a sequence folder: its images, or its clouds.

    Parameters
    ----------
    seq : str, os.PathLike or Sequence
        The sequence folder (or its sequence.yaml), or a read sequence.
    source : {'auto', 'images', 'clouds', 'depth'}
        ``'auto'``: the images when the sequence has them, else the clouds,
        else its depth images (a depth-image folder, docs/depth-folders.md).
    start : int
        The first frame given (a resumed run); the frames before it are skipped.
    unit : {'mm', 'cm', 'm'}
        The unit the clouds are written in (converted to mm); with ``'mm'`` a
        cloud a few units across is refused as one in metres
        (:func:`cloud_in_mm`). Images are measured by their calibration.

    Attributes
    ----------
    seq : Sequence
    kind : {'images', 'clouds'}
    cameras : dict of str to Camera
        The sequence's cameras (empty for clouds); the images of those in a
        stereo pair are read.
    stereo_pairs : list of (str, str)
    viewpoint : ndarray, shape (3,)
        Where the hand is seen from: the first camera's centre for images
        (and for clouds of a sequence with cameras and no viewpoint), else the
        sequence's viewpoint (the depth sensor's).
    viewpoints : ndarray, shape (K, 2, 3), or None
        The centres of each stereo pair's cameras, for images; for clouds the
        ``stereo_views`` a reconstruction wrote (``handtrack reconstruct``);
        else None.
    frustum : DepthCamera or None
        For clouds, the depth sensor that made them (a ``depth_camera:``
        block, docs/formats.md; a depth folder's own): the tracker counts only
        the model's surface inside its image. None when unknown.

    Notes
    -----
    A missing file is a dropped frame: its image is None (images), or its
    frame has no cloud (clouds).
    """

    def __init__(self, seq, source: str = "auto", start: int = 0, unit: str = "mm"):
        self.seq = seq if isinstance(seq, Sequence) else read_sequence(seq)
        seq = self.seq
        from handtrack.pipeline.source_depth import DepthFolderSource, is_depth_folder

        if source not in SOURCE_KINDS:
            raise InputError(f"unknown source {source!r}: expected auto, images, clouds or "
                             "depth", field="--source")
        if source == "auto":
            source = ("images" if seq.has_images else "clouds" if seq.has_clouds
                      else "depth" if is_depth_folder(seq) else "clouds")
        if source == "images" and not seq.has_images:
            raise InputError("has no images to track", seq.yaml_path, "cameras")
        if source == "clouds" and not seq.has_clouds:
            raise InputError("has neither images nor clouds nor depth images to track",
                             seq.yaml_path)
        # a depth-image folder (docs/depth-folders.md): its frames back-projected
        self._depth = DepthFolderSource(seq) if source == "depth" else None
        self.kind = source
        self.unit = _check_unit(unit)
        if source in ("images", "depth") and unit != "mm":
            raise InputError("applies to clouds; images are measured by their calibration, "
                             "depth images by their depth_camera block", field="--unit")
        self.start = int(start)
        self.cameras = dict(seq.cameras) if source == "images" else {}
        in_pairs = {n for p in seq.stereo_pairs for n in p}
        self._read = [c for n, c in self.cameras.items() if n in in_pairs]
        self.stereo_pairs = list(seq.stereo_pairs)
        if self._depth is not None:
            self.viewpoint = self._depth.viewpoint
        elif source == "images" or (seq.cameras and seq.viewpoint.is_default()):
            self.viewpoint = _first_centre(seq.cameras)
        else:
            self.viewpoint = np.asarray(seq.viewpoint.position, dtype=float)
        self.viewpoints = None
        # the depth sensor whose image made the clouds (its depth_camera block), if known
        self.frustum = None
        if self._depth is not None:
            self.frustum = self._depth.frustum
        elif source == "clouds" and (seq.extra or {}).get("depth_camera") is not None:
            from handtrack.io.depth_images import read_depth_camera

            self.frustum = read_depth_camera(seq)
        if source == "images":
            self.viewpoints = stereo_views(self.cameras, self.stereo_pairs)
        elif source == "clouds" and (seq.extra or {}).get("stereo_views") is not None:
            try:
                views = np.asarray(seq.extra["stereo_views"], dtype=float)
            except (TypeError, ValueError):
                views = np.zeros(0)
            if views.ndim != 3 or views.shape[1:] != (2, 3) or len(views) == 0:
                raise InputError("stereo_views must list each stereo pair's two camera "
                                 "centres, [[[x, y, z], [x, y, z]], ...] (mm)",
                                 seq.yaml_path, "stereo_views")
            self.viewpoints = views
        self.fps, self.frames, self.side = seq.fps, seq.frames, seq.side
        self.path, self.yaml_path = seq.path, seq.yaml_path
        self.hand_path, self.ground_truth_path, self.skin = (
            seq.hand_path, seq.ground_truth_path, seq.skin)

    def read_hand(self):
        """The sequence's hand (hand.yaml, else the default hand of its side)."""
        return self.seq.read_hand()

    def __len__(self) -> int:
        return self.frames

    def frame(self, index: int) -> Frame:
        """Frame ``index`` read from its files."""
        if self._depth is not None:
            return self._depth.frame(index)
        fr = Frame(int(index), index / self.fps)
        if self.kind == "images":
            fr.images = {}
            for c in self._read:
                path = self.seq.image_path(c, index)
                img = read_image(path, c.bayer)
                fr.images[c.name] = None if img is None else _checked_image(img, c, path)
        else:
            p = self.seq.cloud_path(index)
            if p.exists():
                c = read_cloud_counted(p)
                fr.points, fr.colours = cloud_in_mm(c.points, self.unit, p), c.colors
                fr.n_nonfinite = c.n_nonfinite
        return fr

    def __iter__(self):
        for f in range(self.start, self.frames):
            yield self.frame(f)


_END = object()


def _checked_image(img: np.ndarray, cam, path=None) -> np.ndarray:
    """``img`` if it fits the camera (size, channels), else InputError naming
    ``path`` (the image's file), or the camera when the image was given as an array."""
    where = {"path": path} if path is not None else {"field": f"camera {cam.name}"}
    w, h = cam.image_size
    if img.shape[:2] != (h, w):
        size = f"{img.shape[1] if img.ndim > 1 else '?'}x{img.shape[0]}"
        if path is not None:
            raise InputError(f"image is {size}, the camera {cam.name} is {w}x{h}", path)
        raise InputError(f"image is {size} but the calibration says {w}x{h}", **where)
    if cam.bayer is not None and img.ndim != 2:
        raise InputError(f"a Bayer {cam.bayer} camera gives one channel "
                         f"(the raw mosaic), got shape {img.shape}", **where)
    if img.ndim == 3 and img.shape[2] != 3:
        raise InputError(f"expected RGB (h, w, 3), got shape {img.shape}", **where)
    return img


class RigSource:
    """A calibrated camera rig whose frames are given as image arrays.

    Parameters
    ----------
    calibration : str, os.PathLike, Sequence, mapping or sequence of Camera
        The cameras: a sequence folder or sequence.yaml, the YAML that
        ``handtrack calibrate`` writes (:func:`handtrack.io.opencv_yaml.read_cameras`),
        a read :class:`~handtrack.io.sequence.Sequence`, or the cameras
        themselves (dict name -> Camera, or a list; for OpenCV's
        intrinsics/extrinsics pair use
        :func:`handtrack.io.opencv_yaml.read_stereo_calib`).
    stereo_pairs : list of (str, str), optional
        Default: the calibration's, else each camera with the next.
    frames : iterable, optional
        The frames' images: each a dict camera name -> image, or a tuple in
        the cameras' order. Without it, frames are given with :meth:`push`
        and the iteration ends at :meth:`close`.
    fps : float
        Frame rate, for the frames' times when none is given.
    side : {'right', 'left'}

    Examples
    --------
    >>> rig = RigSource("rig.yaml")                    # doctest: +SKIP
    >>> rig.push({"cam0": left, "cam1": right}); rig.close()  # doctest: +SKIP
    >>> for r in track(rig): ...                       # doctest: +SKIP
    """

    kind = "images"

    def __init__(self, calibration, stereo_pairs=None, frames: Iterable | None = None,
                 fps: float = 30.0, side: str = "right"):
        pairs = None
        if isinstance(calibration, Sequence):
            cams, pairs = dict(calibration.cameras), list(calibration.stereo_pairs)
            side = calibration.side
        elif isinstance(calibration, (str, os.PathLike)):
            from handtrack.io.opencv_yaml import read_cameras

            cams, pairs = read_cameras(calibration)
            self.path = Path(calibration)
        elif isinstance(calibration, Mapping):
            cams = dict(calibration)
        else:
            cams = {c.name: c for c in calibration}
        if not cams:
            raise InputError("a rig needs cameras")
        for name, c in cams.items():
            c.name = name
        self.cameras = cams
        self.stereo_pairs = [tuple(p) for p in (stereo_pairs or pairs
                                                 or default_stereo_pairs(cams))]
        self.viewpoint = _first_centre(cams)
        self.viewpoints = stereo_views(cams, self.stereo_pairs)
        self.fps = float(fps)
        self.side = side
        self._frames = frames
        self.frames = len(frames) if hasattr(frames, "__len__") else None
        self._queue: queue.Queue = queue.Queue()
        self._pushed = 0
        self._t0 = None

    def images(self, item) -> dict:
        """One frame's images as a dict by camera name (from a dict or a tuple)."""
        if isinstance(item, Mapping):
            unknown = set(item) - set(self.cameras)
            if unknown:
                raise InputError(f"no camera {sorted(unknown)[0]!r} in the rig "
                                 f"(cameras: {', '.join(self.cameras)})")
            images = {n: item.get(n) for n in self.cameras}
        else:
            item = tuple(item)
            if len(item) != len(self.cameras):
                raise InputError(f"{len(item)} images for a rig of {len(self.cameras)} cameras")
            images = dict(zip(self.cameras, item, strict=True))
        for name, img in images.items():
            if img is not None:
                images[name] = _checked_image(np.asarray(img), self.cameras[name])
        return images

    def push(self, images, time_s: float | None = None) -> None:
        """Give the next frame: its images (dict by camera name, or a tuple).

        ``time_s``: when it was taken (default: its arrival, from the first push).
        """
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now
        t = now - self._t0 if time_s is None else float(time_s)
        self._queue.put(Frame(self._pushed, t, images=self.images(images)))
        self._pushed += 1

    def close(self) -> None:
        """No more frames: the iteration ends after the ones pushed."""
        self._queue.put(_END)

    def __iter__(self):
        if self._frames is not None:
            for i, item in enumerate(self._frames):
                yield Frame(i, i / self.fps, images=self.images(item))
            return
        while True:
            fr = self._queue.get()
            if fr is _END:
                return
            yield fr


def _cloud_item(item, where: str):
    """``(points, colours)`` of one item of a cloud iterable."""
    if item is None:
        return None, None
    if isinstance(item, np.ndarray):
        points, colours = item, None
    else:
        item = tuple(item)
        if not 1 <= len(item) <= 2:
            raise InputError(f"{where}: expected (points, colours) or points, "
                             f"got {len(item)} items")
        points, colours = item[0], item[1] if len(item) == 2 else None
    if points is None:
        return None, None
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"{where}: points must have shape (N, 3), got {points.shape}")
    if colours is not None:
        colours = np.asarray(colours)
        if colours.shape != points.shape:
            raise InputError(f"{where}: colours must have the points' shape {points.shape}, "
                             f"got {colours.shape}")
    return points, colours


class CloudSource:
    """Any iterable of clouds: ``(points, colours)``, ``points`` alone, or None (dropped).

    Parameters
    ----------
    clouds : iterable
        Each item ``(points (N, 3) mm, colours (N, 3) uint8 or None)``, or
        ``points``, or None for a dropped frame.
    viewpoint : array_like, shape (3,)
        The sensor's centre (world mm).
    fps : float
        Frame rate, for the frames' times.
    side : {'right', 'left'}
    unit : {'mm', 'cm', 'm'}
        The clouds' unit (converted to mm; see :func:`cloud_in_mm`).
    viewpoints : array_like, shape (K, 2, 3), optional
        For stereo clouds: each stereo pair's two camera centres (world mm,
        :func:`stereo_views`), what the tracker judges visibility from.
    frustum : Camera or DepthCamera, optional
        The depth sensor whose image made the clouds: the tracker counts
        only the model's surface inside that image.
    """

    kind = "clouds"

    def __init__(self, clouds: Iterable, viewpoint=(0.0, 0.0, 0.0), fps: float = 30.0,
                 side: str = "right", unit: str = "mm", viewpoints=None, frustum=None):
        self.unit = _check_unit(unit)
        self._clouds = clouds
        self.viewpoint = np.asarray(viewpoint, dtype=float).reshape(3)
        self.viewpoints = None if viewpoints is None else np.asarray(viewpoints, dtype=float)
        self.frustum = frustum
        self.fps = float(fps)
        self.side = side
        self.cameras = {}
        self.frames = len(clouds) if hasattr(clouds, "__len__") else None

    def __iter__(self):
        for i, item in enumerate(self._clouds):
            points, colours = _cloud_item(item, f"cloud {i}")
            if points is not None:
                points = cloud_in_mm(points, self.unit, f"cloud {i}")
            yield Frame(i, i / self.fps, points=points, colours=colours)


def open_source(source, kind: str = "auto", unit: str = "mm"):
    """A source from what the user gives.

    Parameters
    ----------
    source : path, Sequence, a source, or an iterable of clouds
        A sequence folder (or sequence.yaml) or a read sequence gives a
        :class:`SequenceSource`; a source (anything with ``viewpoint``) is
        used as is; any other iterable is a :class:`CloudSource`.
    kind : {'auto', 'images', 'clouds'}
        For a sequence: which of its data.
    unit : {'mm', 'cm', 'm'}
        The unit of the clouds of a sequence or an iterable (a source given
        as is keeps its own).
    """
    if isinstance(source, (str, os.PathLike, Sequence)):
        return SequenceSource(source, kind, unit=unit)
    if hasattr(source, "viewpoint") and hasattr(source, "__iter__"):
        return source
    if hasattr(source, "__iter__"):
        return CloudSource(source, unit=unit)
    raise TypeError(f"not a source: {type(source).__name__} (give a sequence folder, a "
                    "RigSource, a CloudSource or an iterable of (points, colours))")
