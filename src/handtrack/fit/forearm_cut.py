"""The forearm cut: a plane across the palm that separates the hand from the forearm.

A real cloud holds the forearm behind the wrist, skin-coloured like the hand;
the model ends at the wrist, so those points would drag it back. The cut drops
the cloud points behind a plane across the palm, ``cut_mm`` in front of the
wrist (along the hand's wrist -> fingers axis, at a given pose), and the
model's own surface points behind it leave E2, so neither side of the cut
pulls the model along its axis.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def behind_wrist(points, params, cut_mm: float) -> np.ndarray:
    """Points behind the plane across the hand ``cut_mm`` in front of the wrist.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        World points (mm).
    params : ndarray
        A pose of any model: its first six parameters are the global pose.
    cut_mm : float
        Position of the plane along the hand's x axis (mm); negative puts it
        behind the wrist.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    x_axis = Rotation.from_rotvec(np.asarray(params[3:6], dtype=float)).apply([1.0, 0.0, 0.0])
    return (np.asarray(points) - np.asarray(params[0:3], dtype=float)) @ x_axis < cut_mm


def samples_in_front(samples, cut_mm: float | None):
    """The model surface points (SurfaceSamples) in front of the cut, by rest x."""
    if cut_mm is None:
        return samples
    keep = samples.local[:, 0] >= cut_mm
    return type(samples)(samples.local[keep], samples.bones[keep], samples.normals[keep])
