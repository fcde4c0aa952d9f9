"""Tracking a hand whose geometry is not the model's: capsules, 10% larger than the default."""

from __future__ import annotations

import numpy as np
from capsule_hand import capsule_cloud
from tracking_clouds import smooth_motion

from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.io.hand_file import default_hand, read_hand, write_hand
from handtrack.model.hand_model import HandModel


def test_capsule_hand_10_percent_larger_tracks_within_8mm(tmp_path):
    big = default_hand().scaled(1.1)
    write_hand(big, tmp_path / "hand.yaml")
    hand = read_hand(tmp_path / "hand.yaml")  # the tracker gets the hand from its file
    truth_model = HandModel.full(big)
    poses = smooth_motion(truth_model, 30, seed=4)
    tracker = Tracker(hand, TrackerSettings())
    errors = []
    for f, a in enumerate(poses):
        J = truth_model.joints(a)
        out = tracker.step(capsule_cloud(big, J, n=10000, seed=f))
        assert out.fitted
        errors.append(np.linalg.norm(out.joints - J, axis=1).mean())
    assert np.mean(errors) <= 8.0, f"mean joint error {np.mean(errors):.2f} mm"
