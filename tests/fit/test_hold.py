"""The pose hold (TrackerSettings.hold, off by default) on a thumb the cameras stop seeing.

In the capsule hand's ``mixed`` motion (seed 14) the thumb's last phalanx goes
behind the palm from the stereo rig's view: from frame 27 no reconstructed
point lies within 10 mm of it. Its IP angle is then free in the fit, which
drifts it toward the points of other parts. Tracked from the images through
``handtrack track``'s path, frames 20-36 of the motion.
"""

from __future__ import annotations

import numpy as np
import pytest
from image_sequences import image_sequence

from handtrack.fit.tracker import TrackerSettings
from handtrack.io.joints import read_joints
from handtrack.pipeline import track_sequence

HIDDEN = slice(7, None)  # frames 27-36 of the motion
HOLD = 0.1


@pytest.fixture(scope="module")
def hidden_thumb(tmp_path_factory):
    return image_sequence(tmp_path_factory.mktemp("hold") / "seq", 37, motion="mixed",
                          seed=14, first=20)


def _tracked_joints(seq, out, hold):
    track_sequence(seq, out, settings=TrackerSettings(hold=hold), progress=False)
    return read_joints(out / "joints.csv")[1]


def test_a_hidden_thumb_is_held_where_it_was_seen(hidden_thumb, tmp_path):
    seq, truth = hidden_thumb
    tip = {}
    for hold in (0.0, HOLD):
        joints = _tracked_joints(seq, tmp_path / f"hold{hold}", hold)
        tip[hold] = np.linalg.norm(joints[:, 4] - truth[:, 4], axis=1)[HIDDEN]
    held = tip[HOLD]
    # measured: the worst 27.7 mm with the hold (mean 16.4), 36.2 without (mean 25.8);
    # 18 (13.3) and 40 (24) when the rig demosaiced with anisotropic_hq: where the hidden
    # IP goes is the coin of the cloud's last points along it
    assert held.max() <= 30.0, tip
    assert held.mean() < 0.7 * tip[0.0].mean(), tip
