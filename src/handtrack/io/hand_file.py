"""hand.yaml: a hand's measurements (``shared/spec/formats.md``)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import yaml

from handtrack.errors import InputError
from handtrack.model.hand import JOINT_NAMES, HandMeasurements


def read_hand(path) -> HandMeasurements:
    """Read a ``hand.yaml`` file.

    Raises
    ------
    InputError
        When the file is missing or malformed (one line naming the field).
    """
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", path) from None
    joints = np.array([data["rest_joints"][n] for n in JOINT_NAMES], dtype=float)
    return HandMeasurements(
        rest_joints=joints,
        segment_radius={k: float(v) for k, v in data["segment_radius"].items()},
        palm_thickness=float(data["palm_thickness"]),
        side=data.get("side", "right"),
    )


def default_hand(side: str = "right") -> HandMeasurements:
    """The default adult hand shipped with the package (a right hand).

    ``side='left'`` gives the same measurements for a left hand: in the hand
    frame of the spec (+y toward the thumb) they are identical; the model
    mirrors the frame.
    """
    ref = resources.files("handtrack") / "data" / "default_hand.yaml"
    with resources.as_file(ref) as p:
        hand = read_hand(p)
    hand.side = side
    return hand
