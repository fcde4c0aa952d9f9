"""Tracking from images with the reconstruction limited to the predicted hand (issue 10).

Short synthetic two-camera sequences (640x480 raw Bayer): the region path
against ``full_frame``, the thread against the serial loop, and a hand that
jumps out of its region or leaves the view and comes back.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from image_sequences import image_sequence

from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.io.joints import read_joints
from handtrack.io.sequence import read_sequence
from handtrack.pipeline import track_sequence
from handtrack.pipeline.run import _SHORT
from handtrack.pipeline.sources import SequenceSource
from handtrack.stereo.sequence import SequenceReconstructor


def _errors(out, truth):
    _, joints, _ = read_joints(out / "joints.csv")
    return np.linalg.norm(joints - truth, axis=2).mean(axis=1)


@pytest.fixture(scope="module")
def steady(tmp_path_factory):
    # the first 6 frames of the 10-frame motion the bars were measured on
    return image_sequence(tmp_path_factory.mktemp("roi") / "seq", 10, keep=6)


def test_the_region_path_gives_the_full_frame_joints(steady):
    """Frame by frame from the same tracker state, the region's cloud and the whole
    view's give the same joints: measured 0.2-1.0 mm apart per frame (mean over the
    joints), 0.55 mm on average, which is what the fit's own convergence tolerance
    and its random 10,000-point subset leave between two clouds this close (a few
    hundred of their 34,000 points differ). Over whole tracks the restarts' yes-or-no
    choices (escape, re-initialisation) can turn such tenths into another track, so
    the frames are compared from the same state. After main's model changes one
    frame measured 1.47 mm, and the same whole cloud with its points reordered (so
    another random subset) 1.50 mm from it: a frame may exceed 1.3 mm only as far as
    that reordering moves the joints (+0.2 mm)."""
    seq_dir, truth = steady
    seq = read_sequence(seq_dir)
    rec = SequenceReconstructor(seq)
    src = SequenceSource(seq, "images")
    hand = seq.read_hand()
    hand.side = seq.side
    tracker = Tracker(hand, TrackerSettings(), viewpoint=next(iter(seq.cameras.values())).center)
    diff, noise, sizes = [], [], []
    rng = np.random.default_rng(1)
    for f in range(seq.frames):
        raws = rec.raws(src.frame(f).images)
        full = rec.reconstruct(raws)
        region = tracker.predicted_region(steps=1)
        if region is not None:
            crop = rec.reconstruct(raws, region)
            sizes.append((len(crop[0]), len(full[0])))
            o_crop = copy.deepcopy(tracker).step(*crop)
            p = rng.permutation(len(full[0]))
            o_perm = copy.deepcopy(tracker).step(full[0][p], full[1][p])
        o = tracker.step(*full)
        if region is not None:
            diff.append(np.linalg.norm(o_crop.joints - o.joints, axis=1).mean())
            noise.append(np.linalg.norm(o_perm.joints - o.joints, axis=1).mean())
    assert len(diff) == seq.frames - 1
    diff, noise = np.array(diff), np.array(noise)
    assert np.mean(diff) <= 0.8 and np.all(diff <= np.maximum(1.3, noise + 0.2)), (diff, noise)
    assert all(c < 0.7 * n for c, n in sizes), sizes  # the region is a part of the view


def test_track_sequence_times_its_stages_and_the_thread_changes_no_result(steady, tmp_path,
                                                                          capsys, monkeypatch):
    seq, truth = steady
    monkeypatch.setenv("HANDTRACK_LOG_EVERY_S", "0")   # a log line for every frame
    s_roi = track_sequence(seq, tmp_path / "roi", progress=True, overlap=True)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("tracking: ")]
    assert len(lines) == len(truth)
    # the last line: the stage medians over the last frames (here all of them), as summary.json
    words = lines[-1].split(" ms, conf ")[0].split()
    shown = dict(zip(words[-16::2], map(float, words[-15::2]), strict=True))
    for k, v in s_roi["stage_ms"].items():
        assert abs(shown[_SHORT[k]] - v) <= 0.5 + 1e-9, (lines[-1], s_roi["stage_ms"])
    s_serial = track_sequence(seq, tmp_path / "serial", progress=False, overlap=False)
    s_full = track_sequence(seq, tmp_path / "full", progress=False, full_frame=True)
    # the first frame is found in the whole view, the second's region is predicted
    # before the first is fitted (none yet): the others are reconstructed in a region
    assert s_full["frames_in_region"] == 0 and s_roi["frames_in_region"] == s_roi["frames"] - 2
    assert s_full["full_frame"] is True and s_roi["full_frame"] is False
    for s, out in ((s_roi, "roi"), (s_full, "full")):
        assert np.mean(_errors(tmp_path / out, truth)) < 8.0
        assert s["end_to_end_fps"] > 0 and s["cpu_ms_per_frame"] > 0
        assert set(s["stage_ms"]) == {"read", "colour", "rectify", "disparity", "cloud",
                                      "filters", "fit", "total"}
    # the region's clouds are smaller: matching costs less
    assert s_roi["stage_ms"]["disparity"] < s_full["stage_ms"]["disparity"]
    # reading and reconstructing the next frame in a thread changes no result
    _, a, _ = read_joints(tmp_path / "roi" / "joints.csv")
    _, b, _ = read_joints(tmp_path / "serial" / "joints.csv")
    np.testing.assert_array_equal(a, b)
    assert s_serial["frames_in_region"] == s_roi["frames_in_region"]


@pytest.mark.parametrize("case", ["jump", "leave"])
def test_a_hand_out_of_its_region_is_found_within_5_frames(tmp_path, case):
    k = 3                  # tracked for three frames (in regions from the second on)
    back = k if case == "jump" else k + 2
    frames = back + 6      # then five frames to find it again, and one to check
    moves = np.zeros((frames, 3))
    if case == "jump":  # 60 mm sideways at once: outside the region (25 mm margin)
        moves[k:, 0] = 60.0
    else:  # out of the view for two frames, then back where it was
        moves[k:back, 0] = 1000.0
    # the open hand (a closing fist is hard to find from scratch, region or not)
    seq, truth = image_sequence(tmp_path / "seq", frames, motion="wave" if case == "leave"
                           else "open_close", moves=moves)
    s = track_sequence(seq, tmp_path / "out", progress=False)
    err = _errors(tmp_path / "out", truth)
    assert np.all(err[:k] < 10.0), err
    assert np.all(err[back + 5:] < 10.0), err  # found again within 5 frames
    assert s["frames_in_region"] >= frames - 6
