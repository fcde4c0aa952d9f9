"""A three-camera rig: its vertical pair is matched on turned images and merged."""

from __future__ import annotations

import numpy as np

from handtrack.io.joints import read_joints
from handtrack.io.sequence import read_sequence
from handtrack.stereo.sequence import SequenceReconstructor, read_image
from handtrack.synth.synthesize import synthesize


def test_the_vertical_pair_adds_points_on_the_hand(tmp_path):
    seq_dir = synthesize(tmp_path / "seq", motion="count", frames=1, seed=0, images=True,
                         clouds=False, masks=False, n_cameras=3, image_size=(320, 240),
                         progress=False)
    seq = read_sequence(seq_dir)
    rec = SequenceReconstructor(seq, method="sgbm", depth_range_mm=(300.0, 800.0))
    images = {n: read_image(seq.image_path(c, 0), c.bayer) for n, c in seq.cameras.items()}
    assert [turn for *_, turn in rec.pairs] == [False, True]
    # several pairs search their whole views at their region's row step
    assert rec.search_row_step == rec.region_row_step
    _, gt, _ = read_joints(seq_dir / "ground_truth.csv")
    near = []
    for cl, cr, pair, turn in rec.pairs:  # each pair alone
        single = SequenceReconstructor.__new__(SequenceReconstructor)
        single.__dict__.update(rec.__dict__, pairs=[(cl, cr, pair, turn)])
        P, _ = single.cloud(images)
        d = np.linalg.norm(P[:, None, :] - gt[0][None, :, :], axis=2).min(axis=1)
        near.append(int((d < 12.0).sum()))
    assert min(near) > 500  # the turned pair reconstructs the hand too
    P, _ = rec.cloud(images)
    d = np.linalg.norm(P[:, None, :] - gt[0][None, :, :], axis=2).min(axis=1)
    assert (d < 12.0).sum() >= max(near)  # merged: at least as dense as the better pair


def test_the_pairs_in_threads_give_the_serial_cloud(tmp_path):
    import pickle

    seq_dir = synthesize(tmp_path / "seq", motion="open_close", frames=1, seed=2, images=True,
                         clouds=False, masks=False, n_cameras=3, image_size=(320, 240),
                         progress=False)
    seq = read_sequence(seq_dir)
    images = {n: read_image(seq.image_path(c, 0), c.bayer) for n, c in seq.cameras.items()}
    out = {}
    for threads in (False, True):
        rec = SequenceReconstructor(seq, method="sgbm", depth_range_mm=(300.0, 800.0),
                                    pair_threads=threads)
        tm = {}
        out[threads] = (*rec.cloud(images, timings=tm), tm)
        assert (rec._pool is not None) == threads
    (p0, c0, t0), (p1, c1, t1) = out[False], out[True]
    assert len(p0) > 1000
    np.testing.assert_array_equal(p0, p1)
    np.testing.assert_array_equal(c0, c1)
    # every stage of both pairs timed in both ways
    assert set(t0) == set(t1) and all(t1[k] > 0 for k in ("colour", "rectify", "disparity"))
    # a reconstructor travels (batch workers) without its threads
    assert pickle.loads(pickle.dumps(rec))._pool is None
