"""A simulated camera rig or depth camera that delivers frames in real time.

The synthesiser (:class:`handtrack.synth.synthesize.Synthesizer`) renders a
short sequence first; iterating then releases frame ``k`` at ``t0 + k /
fps`` (``t0``: when the first frame is asked for), as a camera would,
whether or not anyone keeps up. Wrapped in
:class:`handtrack.pipeline.grabber.NewestFrame`, a slow consumer sees the
frames it is too slow for dropped:

>>> sim = SimulatedSource("stereo", frames=60)           # doctest: +SKIP
>>> for frame in NewestFrame(sim): ...                   # doctest: +SKIP
>>> sim.release_times[frame.index]                       # when it was released (perf_counter s)
"""

from __future__ import annotations

import time

import numpy as np

from handtrack.pipeline.frame import Frame
from handtrack.pipeline.grabber import paced

__all__ = ["SimulatedSource", "SIMULATED_KINDS"]

SIMULATED_KINDS = ("stereo", "depth")


class SimulatedSource:
    """Frames of a synthetic hand from a simulated stereo pair or depth camera.

    Parameters
    ----------
    kind : {'stereo', 'depth'}
        Two cameras' raw Bayer images (reconstructed by stereo), or a depth
        camera's cloud.
    frames : int
        Frames rendered.
    deliver : int, optional
        Frames delivered (default ``frames``): beyond the rendered ones the
        motion goes back and forth over them (0 .. n-1, n-2 .. 0, 1 ...), a
        continuous motion; frame ``k`` is delivered as ``Frame.index == k``.
    fps : float
        Frames per second of the delivery.
    motion : str
        The synthetic motion (:data:`handtrack.synth.motion.MOTIONS`).
    seed : int
    image_size : (int, int)
        Camera images (stereo).
    depth_size : (int, int)
        Depth camera resolution.
    progress : bool, optional
        Show the rendering's progress (default: when stderr is a terminal).

    Attributes
    ----------
    kind : {'images', 'clouds'}
        What the frames hold (stereo: images; depth: clouds).
    cameras : dict of str to Camera
        The two cameras (stereo; empty for depth).
    stereo_pairs : list of (str, str)
    depth_camera : DepthCamera or None
    viewpoint : ndarray, shape (3,)
        cam0's centre (stereo) or the depth camera's.
    hand : HandMeasurements
        The synthetic hand.
    truth : ndarray, shape (deliver, 21, 3)
        The true joints (mm) of each delivered frame.
    poses : ndarray, shape (deliver, 26)
        The true poses of the synthetic hand's full model.
    release_times : list of float or None
        When each frame was released by the last iteration (perf_counter s).
    live : bool
        True: frames come in real time.
    """

    live = True

    def __init__(self, kind: str = "stereo", frames: int = 30, deliver: int | None = None,
                 fps: float = 30.0,
                 motion: str = "open_close", seed: int = 0, image_size=(640, 480),
                 depth_size=(320, 240), progress: bool | None = None):
        from handtrack.imaging.bayer import mosaic
        from handtrack.io.depth_images import cloud_to_depth
        from handtrack.progress import Progress
        from handtrack.synth.synthesize import Synthesizer, sensor_depth_camera

        if kind not in SIMULATED_KINDS:
            raise ValueError(f"kind must be one of {', '.join(SIMULATED_KINDS)}, got {kind!r}")
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.kind, self.fps = kind, float(fps)
        synth = Synthesizer(motion, frames, seed, images=kind == "stereo",
                            clouds=kind == "depth", image_size=image_size,
                            cloud_size=depth_size)
        self.hand = synth.hand
        self.side = synth.hand.side
        self.kind = "images" if kind == "stereo" else "clouds"
        self.cameras = {c.name: c for c in synth.cameras}
        self.stereo_pairs = [tuple(list(self.cameras)[:2])] if self.cameras else []
        self.depth_camera = None
        self.frustum = None
        if kind == "stereo":
            self.viewpoint = synth.cameras[0].center
        else:
            self.depth_camera = sensor_depth_camera(synth.sensor)
            self.viewpoint = self.depth_camera.center
            self.frustum = self.depth_camera
        self._frames: list[Frame] = []
        truth = []
        with Progress(synth.frames, f"rendering {kind}", enabled=progress) as bar:
            for fr in synth:
                truth.append(fr.joints)
                t = fr.index / self.fps
                if kind == "stereo":
                    images = {c.name: mosaic(fr.images[c.name], c.bayer) for c in synth.cameras}
                    self._frames.append(Frame(index=fr.index, time_s=t, images=images))
                else:
                    pts, col = fr.cloud
                    _, colour = cloud_to_depth(pts, self.depth_camera, col)
                    self._frames.append(Frame(index=fr.index, time_s=t, points=pts,
                                              colours=col, images={"color": colour}))
                bar.advance()
        n = len(self._frames)
        self.deliver = n if deliver is None else int(deliver)
        if self.deliver < 1:
            raise ValueError(f"deliver must be >= 1, got {deliver}")
        self._order = [_bounce(k, n) for k in range(self.deliver)]
        self.truth = np.array(truth)[self._order]
        self.poses = np.asarray(synth.poses)[self._order]
        self.frames = self.deliver
        self.release_times: list[float | None] = [None] * self.deliver

    def read_hand(self):
        """The synthetic hand."""
        return self.hand

    def __len__(self) -> int:
        return self.deliver

    def _delivered(self):
        for k, j in enumerate(self._order):
            fr = self._frames[j]
            yield Frame(index=k, time_s=k / self.fps, images=fr.images, points=fr.points,
                        colours=fr.colours)

    def _released(self, k: int, t: float) -> None:
        self.release_times[k] = t

    def __iter__(self):
        self.release_times = [None] * self.deliver
        return paced(self._delivered(), self.fps, clock=time.perf_counter,
                     on_release=self._released)


def _bounce(k: int, n: int) -> int:
    """The rendered frame shown at delivery ``k``: back and forth over ``0 .. n-1``."""
    if n == 1:
        return 0
    m = k % (2 * n - 2)
    return m if m < n else 2 * n - 2 - m
