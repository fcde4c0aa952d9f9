"""The pose hold (TrackerSettings.hold, hold_support, hold_digits) on a thumb the cameras
stop seeing.

In the capsule hand's ``mixed`` motion (seed 14) the thumb's last phalanx goes
behind the palm from the stereo rig's view: from frame 27 no reconstructed
point lies within 10 mm of it. Its IP angle is then free in the fit, which
drifts it toward the points of other parts; the hold (on by default, 0.1, the
thumb's angles) keeps the flexions whose data support fell (the IP's falls to 1-10 %
of what it was).
Tracked from the images through ``handtrack track``'s path, frames 20-36 of
the motion.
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


def _tracked_joints(seq, out, settings):
    track_sequence(seq, out, settings=settings, progress=False)
    return read_joints(out / "joints.csv")[1]


def test_a_hidden_thumb_is_held_where_it_was_seen(hidden_thumb, tmp_path):
    seq, truth = hidden_thumb
    tip = {}
    for name, settings in (("off", TrackerSettings(hold=0.0)),
                           ("held", TrackerSettings()),
                           ("every digit", TrackerSettings(hold_digits=None))):
        joints = _tracked_joints(seq, tmp_path / name, settings)
        tip[name] = np.linalg.norm(joints[:, 4] - truth[:, 4], axis=1)[HIDDEN]
    # measured: the worst 20.4 mm with the default hold (mean 14.0), 36.2 without
    # (mean 25.8); every digit's flexions held 19.2 (10.7), every angle (hold_support
    # None) 19.3 (10.6). Where the hidden IP goes is the coin of the cloud's last
    # points along it
    assert TrackerSettings().hold == HOLD
    for name in ("held", "every digit"):
        assert tip[name].max() <= 23.0, tip
        assert tip[name].mean() < 0.6 * tip["off"].mean(), tip


def test_fast_fingers_are_not_held():
    """Fingers that close and open by up to 40 degrees a frame around a dropped frame
    (tests/fit/test_track_command.py's clouds, two of the motions where holding every
    angle cost most): their angles keep their data support, so the hold holds none of
    them, even with every digit's flexions holdable (``hold_digits=None``), while holding
    every angle (the hold's first form) lags them."""
    from tracking_clouds import SkinnedSurface, smooth_motion

    from handtrack.fit.tracker import Tracker
    from handtrack.io.hand_file import default_hand
    from handtrack.model.hand_model import HandModel

    hand = default_hand()
    model = HandModel.full(hand)
    surf = SkinnedSurface(model, spacing_mm=2.0)
    err = {}
    for name, kw in (("off", dict(hold=0.0)), ("every digit", dict(hold_digits=None)),
                     ("every angle", dict(hold_support=None))):
        e = []
        for seed in (10, 11):
            poses = smooth_motion(model, 6, seed=seed)
            tracker = Tracker(hand, TrackerSettings(max_points=4000, online_size=False, **kw),
                              viewpoint=(0, 0, 0))
            for f, a in enumerate(poses):
                if f == 3:
                    tracker.step(np.zeros((0, 3)))
                    continue
                out = tracker.step(surf.cloud(a, n=4000, seed=f))
                e.append(np.linalg.norm(out.joints - model.joints(a), axis=1).mean())
        err[name] = float(np.mean(e))
    # measured: 1.87 (off), 1.87 (every digit's flexions: the same fits), 3.14 mm
    # (every angle)
    assert err["every digit"] <= err["off"] + 0.05, err
    assert err["every angle"] >= err["off"] + 1.0, err


@pytest.mark.parametrize("band", [(0.5, 0.2), (0.3, 0.3), (-0.1, 0.5), (0.2,)])
def test_a_bad_support_band_is_refused(band):
    from handtrack.fit.tracker import Tracker
    from handtrack.io.hand_file import default_hand

    with pytest.raises(ValueError, match="hold_support"):
        Tracker(default_hand(), TrackerSettings(hold=HOLD, hold_support=band))


def test_only_the_named_digits_flexions_are_held():
    """With every angle's support fallen to nothing, the default holds the thumb's
    three flexions fully and nothing else; ``hold_digits=None`` every flexion, no
    abduction."""
    from handtrack.fit.tracker import Tracker
    from handtrack.io.hand_file import default_hand

    for digits, expect in ((("thumb",), {"thumb_cmc_flex", "thumb_mcp_flex", "thumb_ip_flex"}),
                           (("index", "little"), {f"{f}_{j}_flex" for f in ("index", "little")
                                                  for j in ("mcp", "pip", "dip")}),
                           (None, None)):
        tracker = Tracker(default_hand(), TrackerSettings(hold_digits=digits))
        names = tracker.variant.model.param_names
        tracker._support_ratio = np.zeros(len(names))
        w = tracker._hold_weights()
        held = {n for n, x in zip(names[6:], w, strict=True) if x > 0}
        if expect is None:
            expect = {n for n in names[6:] if "flex" in n}
            assert len(expect) == 15 and not any("abd" in n for n in held)
        assert held == expect
        assert np.all(w[w > 0] == 1.0)


@pytest.mark.parametrize("digits", ["thumb", ("wrist",), ("thumb", "toe"), 3])
def test_bad_hold_digits_are_refused(digits):
    from handtrack.fit.tracker import Tracker
    from handtrack.io.hand_file import default_hand

    with pytest.raises(ValueError, match="hold_digits"):
        Tracker(default_hand(), TrackerSettings(hold_digits=digits))


def test_frames_with_held_angles_are_not_offered_to_the_sizer():
    """The online sizing refits the frames it is given from their tracked poses: a frame
    whose thumb the hold kept (its data gone) is left out of it. Clouds of an open hand
    whose thumb's last phalanx leaves them (every point within 12 mm of it) at frame 5."""
    from tracking_clouds import SkinnedSurface, facing_pose

    from handtrack.fit.tracker import Tracker
    from handtrack.io.hand_file import default_hand
    from handtrack.model.hand import JOINT_INDEX
    from handtrack.model.hand_model import HandModel
    from handtrack.model.names import PARAM_INDEX

    hand = default_hand()
    model = HandModel.full(hand)
    surf = SkinnedSurface(model, spacing_mm=2.0)
    a = facing_pose(model)
    a[PARAM_INDEX["thumb_ip_flex"]], a[PARAM_INDEX["thumb_mcp_flex"]] = 0.5, 0.3
    j = model.joints(a)
    ip, tip = j[JOINT_INDEX["thumb_ip"]], j[JOINT_INDEX["thumb_tip"]]

    class Sizer:  # records the frames offered
        done = False
        settings = TrackerSettings().sizing

        def __init__(self):
            self.offered = []

        def offer(self, points, pose, confidence):
            self.offered.append(frame)

    tracker = Tracker(hand, TrackerSettings(max_points=4000), viewpoint=(0, 0, 0))
    tracker.sizer = Sizer()
    held = []
    for frame in range(10):
        cloud = surf.cloud(a, n=4000, seed=frame)
        if frame >= 5:
            u = np.clip((cloud - ip) @ (tip - ip) / np.sum((tip - ip) ** 2), 0, 1)
            cloud = cloud[np.linalg.norm(cloud - (ip + u[:, None] * (tip - ip)), axis=1) >= 12]
        weights = tracker._hold_weights()  # what this frame's fit holds
        out = tracker.step(cloud)
        assert out.status in ("init", "tracked") and out.confidence > 0.95
        held.append(bool(np.any(weights > 0)))
    # measured: the thumb IP's support ratio 0.23 at frame 5, its weight 0.84-1.0 after
    assert held == [False] * 6 + [True] * 4
    assert tracker.sizer.offered == list(range(6))
