"""The read-ahead of :class:`handtrack.stereo.prefetch.Prefetcher`: each frame read once,
never past the last, the same reconstructions as without threads."""

import threading

import numpy as np
import pytest

from handtrack.stereo.prefetch import Prefetcher


class _Rec:
    """A reconstructor whose cloud is a function of the frame's image and region."""

    def raws(self, images):
        return [images.get("a")]

    def reconstruct(self, raws, region, timings):
        timings["disparity"] = 1.0
        img = raws[0]
        pts = np.full((3, 3), float(img[0]) + (0.0 if region is None else region))
        return pts, np.zeros((3, 3), np.uint8)


def _reader(log, fail_at=None):
    def read(f):
        log.append((f, threading.current_thread().name))
        if f == fail_at:
            raise OSError(f"frame {f} is unreadable")
        return {"a": np.array([f * 10])}
    return read


@pytest.mark.parametrize("read_ahead", [0, 1, 3])
def test_frames_are_read_once_each_in_order_and_never_past_the_last(read_ahead):
    n = 6
    log_t, log_s = [], []
    got = {}
    for threaded, log in ((True, log_t), (False, log_s)):
        with Prefetcher(_Rec(), _reader(log), threaded=threaded, read_ahead=read_ahead,
                        frames=n) as pre:
            pre.submit(0, None)
            out = []
            for f in range(n):
                if f + 1 < n:
                    pre.submit(f + 1, 0.5 * f)
                job = pre.result(f)
                out.append((job.points[0, 0], job.timings["read"] >= 0, job.frame))
        got[threaded] = out
    assert got[True] == got[False]
    assert [f for f, _ in log_t] == list(range(n)) == [f for f, _ in log_s]
    names = {name for _, name in log_t}
    if read_ahead:
        assert names == {"handtrack-read_0"}       # the reader's own thread
    else:
        assert all(name.startswith("handtrack-stereo") for name in names)


def test_a_frame_that_cannot_be_read_raises_in_the_caller_at_its_turn():
    log = []
    with Prefetcher(_Rec(), _reader(log, fail_at=2), read_ahead=2, frames=5) as pre:
        pre.submit(0, None)
        for f in range(2):
            pre.submit(f + 1, None)
            assert pre.result(f).points[0, 0] == f * 10
        pre.submit(3, None)
        with pytest.raises(OSError, match="frame 2"):
            pre.result(2)


def test_whole_views_are_searched_at_the_search_row_step():
    from handtrack.stereo.prefetch import reconstruct_in

    class Rec:
        region_row_step = 2

        def reconstruct(self, raws, region, timings, row_step=None):
            return row_step, region

    rec = Rec()
    assert reconstruct_in(rec, [], "R", {}) == (2, "R")
    assert reconstruct_in(rec, [], None, {}) == (2, None)   # no other step: the region's
    rec.search_row_step = 4
    assert reconstruct_in(rec, [], "R", {}) == (2, "R")
    assert reconstruct_in(rec, [], None, {}) == (4, None)


def test_opencv_runs_one_thread_while_the_reconstruction_thread_runs_and_is_set_back():
    import cv2

    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        seen = []

        class _Counting(_Rec):
            def reconstruct(self, raws, region, timings):
                seen.append(cv2.getNumThreads())
                return super().reconstruct(raws, region, timings)

        with Prefetcher(_Counting(), _reader([]), threaded=True, frames=2) as pre:
            pre.submit(0)
            pre.submit(1)
            pre.result(0), pre.result(1)
        assert seen == [1, 1] and cv2.getNumThreads() == 2
        with Prefetcher(_Counting(), _reader([]), threaded=False, frames=1) as pre:
            pre.submit(0)
            pre.result(0)
        assert seen[-1] == 2 and cv2.getNumThreads() == 2
        # two runs in one process, closed in the order they were opened: set back last
        a = Prefetcher(_Counting(), _reader([]), threaded=True, frames=1)
        b = Prefetcher(_Counting(), _reader([]), threaded=True, frames=1)
        a.close()
        assert cv2.getNumThreads() == 1
        b.close()
        b.close()  # closing twice changes nothing
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(before)
