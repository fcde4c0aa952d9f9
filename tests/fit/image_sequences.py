"""Synthetic two-camera raw Bayer sequences (640x480) written to disk, with their truth."""

from __future__ import annotations

import numpy as np

from handtrack.imaging.bayer import mosaic
from handtrack.io.hand_file import write_hand
from handtrack.io.joints import write_joints
from handtrack.io.sequence import write_sequence
from handtrack.synth.synthesize import FPS, Synthesizer, _write_png

SIZE = (640, 480)


def image_sequence(path, frames, motion="open_close", moves=None, keep=None, seed=0,
                   first=0):
    """A synthetic sequence of ``motion`` (``frames`` long, ``seed``), written from its
    frame ``first`` on, renumbered from 0, and only ``keep`` frames of it when given
    (the motion's speed is that of ``frames``); its wrist moved by ``moves[f]`` (mm) at
    frame f. Returns ``(path, truth (n, 21, 3))``."""
    synth = Synthesizer(motion, frames, seed, images=True, n_cameras=2, image_size=SIZE)
    n = (frames - first) if keep is None else keep
    if moves is not None:
        synth.poses[:, :3] += np.asarray(moves, dtype=float)
    path.mkdir(parents=True)
    write_hand(synth.hand, path / "hand.yaml")
    truth = np.empty((n, 21, 3))
    for fr in synth:  # every frame rendered in order: the images' noise is one stream
        if fr.index >= first + n:
            break
        if fr.index < first:
            continue
        truth[fr.index - first] = fr.joints
        for cam, rgb in fr.images.items():
            _write_png(path / cam / f"{fr.index - first:06d}.png", mosaic(rgb, "RGGB"))
    write_joints(path / "ground_truth.csv", np.arange(n), truth)
    write_sequence({"fps": FPS, "frames": n, "side": synth.hand.side,
                    "cameras": synth.cameras}, path)
    return path, truth
