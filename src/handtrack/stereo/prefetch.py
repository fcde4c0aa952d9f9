"""Reconstruct the next frame while this one is fitted (issue 10: two cores).

:class:`Prefetcher` reads a frame's images (a callable the frame source
gives, e.g. :meth:`handtrack.pipeline.sources.SequenceSource.frame`) and runs
:meth:`SequenceReconstructor.reconstruct` of it in one worker thread
while the caller fits the previous frame; OpenCV's matcher and the numba
kernels release the GIL, so the two run on two cores. While it runs threaded,
OpenCV's own thread pool is set to one thread (OpenCV has one such setting
for the whole process: it is set back when the last threaded prefetcher
closes): the loop's threads already fill the cores, and the
pool's workers waiting for work cost CPU (bench_pipeline's 2-camera
sequences, 5 interleaved pairs of runs: medians 53.7 -> 47.1 ms of CPU a
frame and 31.9 -> 35.0 frames/s, the gain largest when the machine is busy;
3 cameras, 3 pairs: no difference, 26.4 and 26.3 frames/s; the same joints).
It changes no result:
each frame is reconstructed from the region the caller gave when it asked
for it (which must therefore not depend on the fit that runs meanwhile, see
:func:`handtrack.fit.region.predicted_region`'s ``steps``), and
``threaded=False`` runs the same calls in order, in the caller's thread.

>>> pre = Prefetcher(rec, read)                  # doctest: +SKIP
>>> pre.submit(0, None)
>>> for f in range(n):
...     if f + 1 < n:
...         pre.submit(f + 1, region_for_next)   # known before frame f is fitted
...     job = pre.result(f)                      # job.points, job.colours, job.timings
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = ["FrameJob", "Prefetcher"]


@dataclass
class FrameJob:
    """One frame's reconstruction.

    Attributes
    ----------
    frame : int
    region : (centres, radii) or None
        The region it was reconstructed in (None: the whole view).
    raws : list
        The images per pair (:meth:`SequenceReconstructor.raws`), kept
        so that the whole view can be reconstructed from them on demand.
    points, colours : ndarray or None
        The merged cloud (None for a dropped frame).
    timings : dict
        Milliseconds per stage (:data:`handtrack.stereo.sequence.STAGES`).
    input : object
        What ``read`` gave for the frame.
    """

    frame: int
    region: object
    raws: list | None = None
    points: np.ndarray | None = None
    colours: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    input: object = None

    @property
    def dropped(self) -> bool:
        return self.points is None

    def whole_view(self, rec):
        """The whole view of this frame from its raw images: ``(points, colours)``;
        its stage times are added to :attr:`timings`."""
        if self.region is None and self.points is not None:
            return self.points, self.colours
        P, C = reconstruct_in(rec, self.raws, None, self.timings)
        if P is None:
            return np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
        return P, C


def reconstruct_in(rec, raws, region, timings):
    """``rec.reconstruct(raws, region, timings)`` as the tracking-driven loop asks it:
    a region at ``rec.region_row_step``, whole views (``region`` None) at
    ``rec.search_row_step`` (the region's step when it has no other): clouds of
    about one density whatever the hand's distance, the whole views' no denser."""
    step = getattr(rec, "region_row_step", None)
    if step is None:
        return rec.reconstruct(raws, region, timings)
    if region is None:
        step = getattr(rec, "search_row_step", step)
    return rec.reconstruct(raws, region, timings, step)


class _OneOpenCVThread:
    """OpenCV's thread count (one setting for the whole process) held at 1 while any
    threaded :class:`Prefetcher` runs, and set back to what it was when the last one
    closes (two runs in threads of one process close in any order)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._users = 0
        self._saved = None

    def acquire(self) -> None:
        with self._lock:
            if self._users == 0:
                self._saved = cv2.getNumThreads()
                cv2.setNumThreads(1)
            self._users += 1

    def release(self) -> None:
        with self._lock:
            self._users -= 1
            if self._users == 0:
                cv2.setNumThreads(self._saved)


_OPENCV_THREADS = _OneOpenCVThread()


class Prefetcher:
    """Reconstructs frames one ahead, in a worker thread.

    Parameters
    ----------
    rec : SequenceReconstructor
    read : callable
        ``read(frame)``: the frame's images by camera name (a mapping, None
        for a missing image) as :meth:`SequenceReconstructor.cloud` takes
        them, or an object with them as ``images`` (a
        :class:`handtrack.pipeline.frame.Frame`, kept as the job's ``input``);
        its time is the
        ``read`` stage. It is called in the worker thread, so it must read by
        frame number (a sequence on disk), not from a live stream.
    threaded : bool
        False: :meth:`result` does the work itself, in order (same results),
        and OpenCV keeps its threads.
    read_ahead : int
        Threaded: frames read (files decoded) ahead of the one being
        reconstructed, in a thread of their own, so that decoding, the
        stereo and the caller's fits share the cores (reading needs no
        region). 0: each frame is read by the reconstruction's thread.
    frames : int, optional
        The frames there are (``0 .. frames - 1``): none is read ahead past
        the last.
    """

    def __init__(self, rec, read, threaded: bool = True, read_ahead: int = 2,
                 frames: int | None = None):
        self.rec = rec
        self.read = read
        self.threaded = threaded
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="handtrack-stereo") \
            if threaded else None
        self.read_ahead = int(read_ahead) if threaded else 0
        self.frames = frames
        self._reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="handtrack-read") \
            if self.read_ahead > 0 else None
        self._reads = {}           # frame -> future of (input, ms)
        self._next_read = None     # the next frame to read ahead
        self._jobs = {}
        self._one_cv_thread = bool(threaded)  # released by close()
        if self._one_cv_thread:
            _OPENCV_THREADS.acquire()

    def _timed_read(self, frame):
        t0 = time.perf_counter()
        out = self.read(frame)
        return out, (time.perf_counter() - t0) * 1e3

    def _queue_reads(self, frame: int) -> None:
        """Read ``frame`` and the ``read_ahead`` after it in the reader thread."""
        if self._reader is None:
            return
        nxt = frame if self._next_read is None else max(self._next_read, frame)
        last = frame + self.read_ahead
        if self.frames is not None:
            last = min(last, int(self.frames) - 1)
        while nxt <= last:
            if nxt not in self._reads:
                self._reads[nxt] = self._reader.submit(self._timed_read, nxt)
            nxt += 1
        self._next_read = nxt

    def _run(self, frame, region) -> FrameJob:
        job = FrameJob(frame, region)
        fut = self._reads.pop(frame, None)
        if fut is not None:
            job.input, job.timings["read"] = fut.result()
        else:
            job.input, job.timings["read"] = self._timed_read(frame)
        images = getattr(job.input, "images", job.input)
        job.raws = self.rec.raws(images or {})
        job.points, job.colours = reconstruct_in(self.rec, job.raws, region, job.timings)
        return job

    def submit(self, frame: int, region=None) -> None:
        """Start reconstructing ``frame`` in ``region`` (None: the whole view)."""
        if self._pool is not None:
            self._queue_reads(frame)
            self._jobs[frame] = self._pool.submit(self._run, frame, region)
        else:
            self._jobs[frame] = (frame, region)

    def result(self, frame: int) -> FrameJob:
        """The submitted ``frame``'s reconstruction (waits for it)."""
        job = self._jobs.pop(frame)
        if isinstance(job, _Done):
            return job.job
        if self._pool is not None:
            return job.result()
        return self._run(*job)

    def redo(self, frame: int, region=None) -> None:
        """Reconstruct the submitted ``frame`` again, in ``region``, in the caller's
        thread (its images are not read again): for a region that became stale."""
        job = self.result(frame)
        new = FrameJob(frame, region, raws=job.raws, input=job.input)
        new.timings = dict(job.timings)
        new.points, new.colours = reconstruct_in(self.rec, job.raws, region, new.timings)
        self._jobs[frame] = _Done(new)

    def close(self) -> None:
        """Drop the pending work and end the thread."""
        for job in self._jobs.values():
            if self._pool is not None and not isinstance(job, _Done):
                job.cancel()
        self._jobs.clear()
        for fut in self._reads.values():
            fut.cancel()
        self._reads.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        if self._reader is not None:
            self._reader.shutdown(wait=True)
        if self._one_cv_thread:
            _OPENCV_THREADS.release()
            self._one_cv_thread = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


@dataclass
class _Done:
    """A frame already reconstructed (by :meth:`Prefetcher.redo`)."""

    job: FrameJob
