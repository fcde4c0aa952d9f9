"""Frames from an Intel RealSense camera or recording, through ``pyrealsense2``.

An optional extra: ``pip install handtrack[realsense]`` (the wheel needs the
system's libusb: ``apt-get install libusb-1.0-0``).

>>> src = RealSenseSource("session.db3")        # a recording (.db3 or .bag)   # doctest: +SKIP
>>> src = RealSenseSource()                     # the first camera plugged in  # doctest: +SKIP
>>> for frame in src:                           # doctest: +SKIP
...     frame.points, frame.colours              # the sensor's frame, mm

Each depth frame is back-projected with its stream's intrinsics and the
device's depth unit (:func:`handtrack.io.depth_images.depth_to_cloud`); the
colour stream, when there is one, is registered to the depth pixels (each
depth pixel's point projected into the colour image with the streams'
intrinsics and extrinsics; the colour image itself when it already is). The world frame
is the depth sensor's (OpenCV axes: x right, y down, z forward) unless a
pose is given.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from handtrack.errors import InputError
from handtrack.io.depth_images import DepthCamera, depth_to_cloud
from handtrack.pipeline.frame import Frame

__all__ = ["RealSenseSource", "import_realsense", "RECORDING_SUFFIXES"]

#: Recordings pyrealsense2 reads: ROS1 bags of older SDKs, ROS2 (sqlite) bags of 2.57+.
RECORDING_SUFFIXES = (".bag", ".db3")


def import_realsense():
    """The ``pyrealsense2`` module.

    Raises
    ------
    InputError
        When it is not installed or cannot load (the message says how to fix it).
    """
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        hint = ("apt-get install libusb-1.0-0" if "libusb" in str(exc)
                else "pip install 'handtrack[realsense]'")
        raise InputError(f"RealSense needs pyrealsense2, which does not import ({exc}); "
                         f"{hint}", None, "--depth") from None
    return rs


def _colour_of(frame, rs) -> np.ndarray:
    """A colour frame's RGB array (a copy)."""
    img = np.asanyarray(frame.get_data())
    fmt = frame.get_profile().format()
    if fmt in (rs.format.bgr8, rs.format.bgra8):
        img = img[:, :, 2::-1]
    return np.ascontiguousarray(img[:, :, :3])


class _Registration:
    """Colour images seen from the depth camera: each depth pixel's colour is the colour
    image's pixel where its point projects (the colour camera's intrinsics, no
    distortion, and the depth -> colour extrinsics). Identity extrinsics with the same
    intrinsics: the colour image itself."""

    def __init__(self, dprof, cprof):
        self.di = dprof.as_video_stream_profile().get_intrinsics()
        self.ci = cprof.as_video_stream_profile().get_intrinsics()
        try:
            ext = dprof.get_extrinsics_to(cprof)
            self.R = np.array(ext.rotation, float).reshape(3, 3).T   # column-major
            self.t = np.array(ext.translation, float) * 1000.0       # m -> mm
        except RuntimeError:
            self.R, self.t = np.eye(3), np.zeros(3)
        same = all(getattr(self.di, k) == getattr(self.ci, k) for k in
                   ("width", "height", "fx", "fy", "ppx", "ppy"))
        self.identity = same and np.allclose(self.R, np.eye(3)) and not np.any(self.t)

    def __call__(self, depth: np.ndarray, colour: np.ndarray, scale_mm: float) -> np.ndarray:
        if self.identity:
            return colour
        di, ci = self.di, self.ci
        v, u = np.nonzero(depth)
        z = depth[v, u] * scale_mm
        X = np.column_stack([(u - di.ppx) / di.fx * z, (v - di.ppy) / di.fy * z, z])
        Xc = X @ self.R.T + self.t
        ok = Xc[:, 2] > 0
        uc = np.full(len(X), -1)
        vc = np.full(len(X), -1)
        uc[ok] = np.rint(ci.fx * Xc[ok, 0] / Xc[ok, 2] + ci.ppx).astype(int)
        vc[ok] = np.rint(ci.fy * Xc[ok, 1] / Xc[ok, 2] + ci.ppy).astype(int)
        ok &= (uc >= 0) & (uc < ci.width) & (vc >= 0) & (vc < ci.height)
        out = np.zeros((*depth.shape, 3), np.uint8)
        out[v[ok], u[ok]] = colour[vc[ok], uc[ok]]
        return out


class RealSenseSource:
    """Depth (and colour) frames of a RealSense device or recording.

    Parameters
    ----------
    spec : str or path, optional
        A recording (``.bag`` / ``.db3``), a device's serial number, or None
        for the first device.
    size : (int, int)
        Depth and colour stream size asked of a device (a recording has its own).
    fps : int
        Frame rate asked of a device.
    R, T : array_like, optional
        The sensor's pose, world -> sensor (default: the sensor's frame is the world).
    max_mm : float, optional
        Drop points farther than this (mm along the optical axis).
    timeout_s : float
        How long to wait for a frame before a device counts as stopped.

    Attributes
    ----------
    kind : 'clouds'
    camera : DepthCamera
        The depth stream's intrinsics and unit.
    live : bool
        True for a device, False for a recording (frames read in order, none
        skipped).
    fps : float
    frames : None
        Unknown.
    viewpoint : ndarray, shape (3,)
    """

    kind = "clouds"
    frames = None
    side = "right"

    def __init__(self, spec=None, size=(640, 480), fps: int = 30, R=None, T=None,
                 max_mm: float | None = None, timeout_s: float = 5.0):
        rs = import_realsense()
        self._rs = rs
        self.max_mm = max_mm
        self.timeout_s = float(timeout_s)
        self.path = None
        if spec is not None and Path(str(spec)).suffix.lower() in RECORDING_SUFFIXES:
            self.path = Path(spec)
            if not self.path.is_file():
                raise InputError("no such RealSense recording", self.path)
        self.live = self.path is None
        self._pipe = self._sensors = None
        self._queues = []
        what = self.path if self.path is not None else "--depth"
        try:
            if self.live:
                dev, profiles = self._start_device(spec, size, fps)
            else:
                dev, profiles = self._start_recording()
        except RuntimeError as exc:
            self.close()
            raise InputError(f"RealSense cannot start: {exc}", what) from None
        if rs.stream.depth not in profiles:
            self.close()
            raise InputError("has no depth stream", what)
        dprof = profiles[rs.stream.depth].as_video_stream_profile()
        intr = dprof.get_intrinsics()
        scale_m = dev.first_depth_sensor().get_depth_scale()
        self.camera = DepthCamera(fx=intr.fx, fy=intr.fy, cx=intr.ppx, cy=intr.ppy,
                                  width=intr.width, height=intr.height,
                                  depth_scale_mm=float(scale_m) * 1000.0,
                                  R=np.eye(3) if R is None else R,
                                  T=np.zeros(3) if T is None else T)
        self.fps = float(dprof.fps())
        self.viewpoint = self.camera.center
        self.frustum = self.camera  # the tracker counts the model inside its image
        self.cameras, self.stereo_pairs = {}, []
        self._register = (_Registration(dprof, profiles[rs.stream.color])
                          if rs.stream.color in profiles else None)

    def _start_device(self, spec, size, fps):
        rs = self._rs
        cfg = rs.config()
        if spec is not None and spec != "realsense":
            cfg.enable_device(str(spec))
        w, h = int(size[0]), int(size[1])
        cfg.enable_stream(rs.stream.depth, w, h, rs.format.z16, int(fps))
        cfg.enable_stream(rs.stream.color, w, h, rs.format.rgb8, int(fps))
        self._pipe = rs.pipeline()
        profile = self._pipe.start(cfg)
        return profile.get_device(), {p.stream_type(): p for p in profile.get_streams()}

    def _start_recording(self):
        # the playback device's sensors, told not to keep time before they start (a
        # pipeline starts the playback first, and may let its first frames go), paused
        # while they start (the first started would take frames the others miss), each
        # into its own queue of one frame (the playback then waits for the reader)
        rs = self._rs
        dev = rs.context().load_device(str(self.path))
        self._playback = dev.as_playback()
        self._playback.set_real_time(False)
        self._playback.pause()
        profiles = {}
        self._sensors, self._queues = [], []
        for sensor in dev.query_sensors():
            ps = sensor.get_stream_profiles()
            if not ps:
                continue
            queue = rs.syncer(1)
            sensor.open(ps)
            sensor.start(queue)
            self._sensors.append(sensor)
            self._queues.append(queue)
            profiles.update({p.stream_type(): p for p in ps})
        self._playback.resume()
        return dev, profiles

    def close(self) -> None:
        """Stop the device or the playback."""
        if self._pipe is not None:
            pipe, self._pipe = self._pipe, None
            pipe.stop()
        if self._sensors:
            sensors, self._sensors = self._sensors, None
            for sensor in sensors:
                sensor.stop()
                sensor.close()

    def _device_frames(self):
        """(depth, colour or None, time ms) of a device's framesets."""
        rs = self._rs
        while self._pipe is not None:
            ok, fs = self._pipe.try_wait_for_frames(int(self.timeout_s * 1000))
            if not ok:
                return  # the device stopped
            d = fs.get_depth_frame()
            if not d:
                continue
            c = fs.get_color_frame() if self._register is not None else None
            yield (np.asanyarray(d.get_data()).copy(), _colour_of(c, rs) if c else None,
                   fs.get_timestamp())

    def _recording_frames(self):
        """(depth, colour or None, time ms) of a recording, every depth frame in order,
        each with the colour frame of its time (within half a frame) when there is one."""
        rs = self._rs
        half = 500.0 / self.fps
        depths, colours = [], []   # (time ms, number, array), in arrival order
        last, idle_until = -1, None
        while self._sensors:
            got = [fs for fs in (q.try_wait_for_frames(50) for q in self._queues) if fs[0]]
            if got:
                idle_until = None
                for f in (f for _, fs in got for f in fs):
                    t, n = f.get_timestamp(), f.get_frame_number()
                    st = f.get_profile().stream_type()
                    if st == rs.stream.depth and n > last:
                        last = n
                        depths.append((t, np.asanyarray(f.get_data()).copy()))
                    elif st == rs.stream.color and self._register is not None:
                        colours.append((t, _colour_of(f, rs)))
            else:
                stopped = self._playback.current_status() == rs.playback_status.stopped
                now = time.perf_counter()
                if idle_until is None:
                    idle_until = now + (1.0 if stopped else self.timeout_s)
                if now > idle_until:
                    break
            # hand out the depth frames whose colour has come (or never will)
            while depths:
                t, d = depths[0]
                if self._register is None:
                    match = None
                else:
                    near = [c for c in colours if abs(c[0] - t) <= half]
                    if not near and not any(c[0] > t + half for c in colours):
                        break   # its colour may still come
                    match = near[0][1] if near else None
                    colours = [c for c in colours if c[0] > t + half]
                depths.pop(0)
                yield d, match, t
        for t, d in depths:  # the recording's end: the last ones without colour
            yield d, None, t

    def __iter__(self):
        k = 0
        t_first = None
        frames = self._device_frames() if self.live else self._recording_frames()
        try:
            for depth, colour, t_ms in frames:
                t_first = t_ms if t_first is None else t_first
                if colour is not None:
                    colour = self._register(depth, colour, self.camera.depth_scale_mm)
                points, colours = depth_to_cloud(depth, self.camera, colour, max_mm=self.max_mm)
                t = (t_ms - t_first) / 1e3 if not self.live else time.perf_counter()
                yield Frame(index=k, time_s=t, points=points, colours=colours,
                            images={} if colour is None else {"color": colour})
                k += 1
        finally:
            self.close()
