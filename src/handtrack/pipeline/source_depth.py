"""Frames from a folder of depth images (``docs/depth-folders.md``).

>>> src = DepthFolderSource("SEQ")            # doctest: +SKIP
>>> for frame in src:                          # doctest: +SKIP
...     frame.points, frame.colours            # world mm, RGB (or None)

Each ``depth/NNNNNN.png`` (16-bit) is back-projected with the intrinsics of
``sequence.yaml``'s ``depth_camera`` block
(:func:`handtrack.io.depth_images.depth_to_cloud`), coloured by
``color/NNNNNN.png`` when it exists; a missing depth image is a dropped
frame (``points`` None). The colour image, when there is one, is also the
frame's ``images["color"]`` (for display; the cloud is what is tracked).
"""

from __future__ import annotations

from handtrack.errors import InputError
from handtrack.io.depth_images import depth_to_cloud, read_depth_camera, read_depth_frame
from handtrack.pipeline.frame import Frame

__all__ = ["DepthFolderSource", "is_depth_folder"]


def is_depth_folder(seq, need_block: bool = True) -> bool:
    """True when the sequence has a ``depth/`` folder (and, with ``need_block``, a
    ``depth_camera`` block in its sequence.yaml)."""
    return (seq.path / "depth").is_dir() and (not need_block or "depth_camera" in seq.extra)


class DepthFolderSource:
    """The frames of a depth-image folder, in order.

    Parameters
    ----------
    path : path or Sequence
        The sequence folder (or its sequence.yaml, or the read sequence) with
        ``depth/`` images and a ``depth_camera`` block.
    max_mm : float, optional
        Drop points farther than this (mm along the optical axis).

    Attributes
    ----------
    kind : 'clouds'
    seq : Sequence
    camera : DepthCamera
    viewpoint : ndarray, shape (3,)
        The sensor's centre (world mm), for the tracker's visibility.
    fps : float
    frames : int
    live : bool
        False (a recording).
    cameras : dict
        Empty (the cloud is the frame's).
    side, path, hand_path, ground_truth_path, skin
        The sequence's.
    """

    live = False
    kind = "clouds"

    def __init__(self, path, max_mm: float | None = None):
        from handtrack.io.sequence import Sequence, read_sequence

        self.seq = path if isinstance(path, Sequence) else read_sequence(path)
        self.camera = read_depth_camera(self.seq)
        self.viewpoint = self.camera.center
        self.frustum = self.camera  # the tracker counts the model inside its image
        self.fps, self.frames, self.side = self.seq.fps, self.seq.frames, self.seq.side
        self.cameras, self.stereo_pairs = {}, []
        self.path, self.yaml_path = self.seq.path, self.seq.yaml_path
        self.hand_path, self.ground_truth_path, self.skin = (
            self.seq.hand_path, self.seq.ground_truth_path, self.seq.skin)
        self.max_mm = max_mm
        if not is_depth_folder(self.seq, need_block=False):
            raise InputError("has a depth_camera block but no depth/ folder", self.seq.path)

    def read_hand(self):
        """The sequence's hand (hand.yaml, else the default hand of its side)."""
        return self.seq.read_hand()

    def __len__(self) -> int:
        return self.seq.frames

    def frame(self, f: int) -> Frame:
        """Frame ``f`` read from its files (no cloud when its depth image is missing)."""
        depth, colour = read_depth_frame(self.seq.path, f, self.camera)
        if depth is None:
            return Frame(index=int(f), time_s=f / self.fps)
        points, colours = depth_to_cloud(depth, self.camera, colour, max_mm=self.max_mm)
        return Frame(index=int(f), time_s=f / self.fps, points=points, colours=colours,
                     images={} if colour is None else {"color": colour})

    def __iter__(self):
        for f in range(self.seq.frames):
            yield self.frame(f)
