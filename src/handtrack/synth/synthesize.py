"""Synthetic sequences with ground truth: ``handtrack synth``.

>>> synthesize("SEQ", "count", frames=60, seed=0, images=True, clouds=True)  # doctest: +SKIP

writes a sequence folder of ``docs/formats.md``::

    SEQ/sequence.yaml       fps 30, the cameras (images) and the depth sensor's viewpoint (clouds)
    SEQ/hand.yaml           the hand used
    SEQ/ground_truth.csv    the 21 true joints of every frame (mm, world frame)
    SEQ/cam0/000000.png     raw Bayer (RGGB, one channel), one per camera and frame
    SEQ/masks/cam0/000000.png   the hand's pixels (255) in that image
    SEQ/clouds/000000.ply   a depth camera's coloured, noisy, holey cloud
    SEQ/depth/000000.png    (depth_images) the same depth camera's 16-bit depth image (mm),
    SEQ/color/000000.png    and its colour image (docs/depth-folders.md)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from handtrack.errors import InputError
from handtrack.synth.family import (
    FAMILIES,
    family_hand,
    family_kinematics,
    family_scene,
    family_shape,
)
from handtrack.synth.motion import MOTIONS, make_motion
from handtrack.synth.scene import Scene, Wall
from handtrack.synth.views import CameraView, DepthSensor, make_rig

__all__ = ["FPS", "SynthFrame", "Synthesizer", "sensor_depth_camera", "synthesize"]

#: Frame rate written in sequence.yaml.
FPS = 30
#: Exposure of each camera relative to cam0 (real rigs differ a little).
_GAINS = (1.0, 0.96, 1.03)


def _write_png(path: Path, img: np.ndarray) -> None:
    from handtrack.io.atomic import atomic_write_bytes

    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:  # pragma: no cover - OpenCV cannot fail on a uint8 image
        raise OSError(f"could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def _load_hand(hand):
    from handtrack.io.hand_file import default_hand, read_hand
    from handtrack.model.hand import HandMeasurements

    if hand is None:
        return default_hand()
    if isinstance(hand, HandMeasurements):
        return hand
    return read_hand(hand)


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", out)


@dataclass
class SynthFrame:
    """One synthetic frame.

    Attributes
    ----------
    index : int
    pose : ndarray, shape (26,)
    joints : ndarray, shape (21, 3)
        The true joints (mm, world frame).
    images : dict of str to ndarray, shape (H, W, 3), uint8
        Each camera's colour image (before the Bayer mosaic).
    masks : dict of str to ndarray, shape (H, W), bool
        Each camera's hand pixels.
    cloud : (ndarray (N, 3), ndarray (N, 3) uint8) or None
        The depth camera's points (mm) and colours.
    """

    index: int
    pose: np.ndarray
    joints: np.ndarray
    images: dict = field(default_factory=dict)
    masks: dict = field(default_factory=dict)
    cloud: tuple | None = None


class Synthesizer:
    """The scene, cameras and motion of a synthetic sequence; frames on demand.

    Parameters are those of :func:`synthesize`. Frames are made in order by
    iterating (the noise and the holes come from one random stream, so the
    same arguments give the same frames).

    Attributes
    ----------
    hand : HandMeasurements
    model : HandModel
        The full model of ``hand``.
    kinematics : HandModel or PronatedHand
        What places the joints: ``model`` for the ``capsule`` family, the
        family's own skeleton for ``pronated``.
    family : str
    poses : ndarray, shape (frames, 26)
        The family's pose vectors.
    cameras : list of Camera
        Empty without images.
    sensor : DepthSensor or None
    """

    def __init__(self, motion: str = "open_close", frames: int = 30, seed: int = 0,
                 images: bool = True, clouds: bool = False, hand=None, n_cameras: int = 2,
                 image_size=(640, 480), cloud_size=(320, 240), family: str = "capsule"):
        from handtrack.model.hand_model import HandModel

        if motion not in MOTIONS:
            raise ValueError(f"unknown motion {motion!r}; one of {', '.join(MOTIONS)}")
        frames = int(frames)
        if frames < 1:
            raise ValueError(f"frames must be >= 1, got {frames}")
        if family not in FAMILIES:
            raise ValueError(f"unknown hand family {family!r}; one of {', '.join(FAMILIES)}")
        if n_cameras not in (2, 3):
            raise ValueError(f"n_cameras must be 2 or 3, got {n_cameras}")
        self.motion, self.frames, self.seed = motion, frames, int(seed)
        self.hand = _load_hand(hand)
        self.family = family
        self.model = HandModel.full(self.hand)
        self.kinematics = (self.model if family == "capsule"
                           else family_kinematics(family, self.hand))
        self.shape = family_shape(family, self.hand, self.kinematics)
        self.poses = make_motion(motion, frames, seed=seed, model=self.kinematics)
        self.rng = np.random.default_rng(seed)
        wall = Wall(seed)
        self.cameras = make_rig(n_cameras, image_size) if images else []
        self.views = [CameraView(c, wall, gain=_GAINS[i]) for i, c in enumerate(self.cameras)]
        self.sensor = DepthSensor(size=cloud_size, wall=wall) if clouds else None

    def scene(self, f: int) -> Scene:
        """The scene at frame ``f``."""
        return family_scene(self.family, self.shape, self.kinematics, self.poses[f],
                            seed=self.seed)

    def __iter__(self):
        for f in range(self.frames):
            scene = self.scene(f)
            fr = SynthFrame(f, self.poses[f], scene.joints)
            for view in self.views:
                fr.images[view.cam.name], fr.masks[view.cam.name] = view.render(scene, self.rng)
            if self.sensor is not None:
                pts, col, _, _ = self.sensor.capture(scene, self.rng)
                fr.cloud = (pts, col)
            yield fr


def sensor_depth_camera(sensor: DepthSensor, depth_scale_mm: float = 1.0):
    """The :class:`~handtrack.io.depth_images.DepthCamera` of a synthetic depth sensor
    (depth in units of ``depth_scale_mm``)."""
    from handtrack.io.depth_images import DepthCamera

    K = sensor.K
    return DepthCamera(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width=sensor.size[0],
                       height=sensor.size[1], depth_scale_mm=depth_scale_mm, R=sensor.R,
                       T=sensor.T)


def synthesize(out, motion: str = "open_close", frames: int = 30, seed: int = 0,
               images: bool = True, clouds: bool = False, hand=None, n_cameras: int = 2,
               image_size=(640, 480), masks: bool = True, cloud_size=(320, 240),
               progress: bool | None = None, depth_images: bool = False,
               depth_scale_mm: float = 1.0, family: str = "capsule") -> Path:
    """Write a synthetic sequence with its ground truth.

    Parameters
    ----------
    out : str or os.PathLike
        The sequence folder (created if needed). Files of the same names are
        replaced; nothing else in it is touched.
    motion : str
        One of :data:`handtrack.synth.motion.MOTIONS`; see
        :func:`handtrack.synth.motion.make_motion`.
    frames : int
        Number of frames (>= 1), at :data:`FPS` frames per second.
    seed : int
        Seed of everything random (motion drift, textures, noise, holes).
    images : bool
        Write raw Bayer images of ``n_cameras`` cameras.
    clouds : bool
        Write a depth camera's point clouds.
    hand : HandMeasurements, str or os.PathLike, optional
        The hand (a ``hand.yaml``); default the default hand. Its shape sets
        the synthetic hand's joints and thicknesses.
    n_cameras : {2, 3}
    image_size : (width, height)
        Size of the camera images (pixels).
    masks : bool
        Also write ``masks/camK/NNNNNN.png``: 255 where the image sees the hand.
    cloud_size : (width, height)
        Resolution of the depth camera.
    progress : bool, optional
        Show progress on stderr; default: when stderr is a terminal.
    depth_images : bool
        Write the depth camera's frames as a depth folder: ``depth/NNNNNN.png``
        (16-bit, mm), ``color/NNNNNN.png`` and a ``depth_camera`` block in
        sequence.yaml (``docs/depth-folders.md``); the depths are the clouds'
        rounded to ``depth_scale_mm``.
    depth_scale_mm : float
        Millimetres per unit of the depth images (1: in mm).
    family : {'capsule', 'pronated', 'capsule_flat'}
        The synthetic hand: ``capsule`` (tapered capsules posed by the
        tracker's own model kinematics), ``pronated`` (another shape on a
        skeleton of its own: a saddle thumb CMC, a pronated thumb column,
        converging fingers, a palm that cups; :mod:`handtrack.synth.family`)
        or ``capsule_flat`` (the capsule hand with the report's finger-like
        thumb, the project's synthetic hand before the model's thumb was
        pronated).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    InputError
        When ``hand`` is a bad file, or ``out`` is a file.
    ValueError
        For an unknown motion or a bad number (frames < 1, n_cameras not 2 or 3).
    """
    from handtrack.cloud.ply import write_cloud
    from handtrack.imaging.bayer import mosaic
    from handtrack.io.hand_file import write_hand
    from handtrack.io.joints import write_joints
    from handtrack.io.sequence import Viewpoint, write_sequence
    from handtrack.progress import Progress, log_every

    out = Path(out)
    synth = Synthesizer(motion, frames, seed, images=images, clouds=clouds or depth_images,
                        hand=hand, n_cameras=n_cameras, image_size=image_size,
                        cloud_size=cloud_size, family=family)
    _check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    fields = {"fps": FPS, "frames": synth.frames, "side": synth.hand.side,
              "cameras": synth.cameras,
              "extra": {"synthetic": {"generator": "handtrack synth", "motion": motion,
                                      "seed": int(seed), "family": family}}}
    if synth.sensor is not None:
        from handtrack.io.depth_images import depth_camera_dict

        fields["viewpoint"] = Viewpoint(synth.sensor.position, synth.sensor.direction)
        # the sensor that made the clouds (the tracker counts the model inside its image)
        fields["extra"]["depth_camera"] = depth_camera_dict(
            sensor_depth_camera(synth.sensor, depth_scale_mm))
    depth_cam = None
    if depth_images:
        from handtrack.io.depth_images import cloud_to_depth, write_depth_frame

        depth_cam = sensor_depth_camera(synth.sensor, depth_scale_mm)
    # the hand as the tracker's model describes it (the pronated family's cupping)
    write_hand(family_hand(family, synth.hand), out / "hand.yaml")
    bayer = {c.name: c.bayer for c in synth.cameras}

    truth = np.empty((synth.frames, 21, 3))
    with Progress(synth.frames, f"synth {motion}", enabled=progress,
                  log_every=log_every()) as bar:
        for fr in synth:
            truth[fr.index] = fr.joints
            name = f"{fr.index:06d}.png"
            for cam, rgb in fr.images.items():
                _write_png(out / cam / name, mosaic(rgb, bayer[cam]))
                if masks:
                    _write_png(out / "masks" / cam / name,
                               fr.masks[cam].astype(np.uint8) * np.uint8(255))
            if fr.cloud is not None and clouds:
                write_cloud(out / "clouds" / f"{fr.index:06d}.ply", *fr.cloud)
            if depth_cam is not None:
                pts, col = fr.cloud
                write_depth_frame(out, fr.index, *cloud_to_depth(pts, depth_cam, col))
            bar.advance()
    write_joints(out / "ground_truth.csv", np.arange(synth.frames), truth)
    # sequence.yaml last: a folder with it is a complete sequence
    write_sequence(fields, out)
    return out
