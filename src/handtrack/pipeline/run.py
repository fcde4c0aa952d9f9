"""The run loop: source -> reconstruction -> tracker, one :class:`FrameResult` a frame.

>>> import handtrack as ht                                     # doctest: +SKIP
>>> for r in ht.track("SEQ"):                                  # doctest: +SKIP
...     r.frame, r.status, r.joints[ht.JOINT_NAMES.index("index_tip")]

:func:`track` is the one place where the stages meet: the source gives frames,
:func:`handtrack.pipeline.reconstruct.with_clouds` gives them clouds, the
:class:`~handtrack.fit.tracker.Tracker` fits them. Sinks
(:mod:`handtrack.pipeline.sinks`) write the results; :func:`track_sequence`
(``handtrack track``) is the loop with the results writer.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from handtrack.fit.frame import FitSettings
from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.io.hand_file import default_hand, read_hand
from handtrack.model.hand import HandMeasurements
from handtrack.pipeline.frame import Frame
from handtrack.pipeline.reconstruct import stereo_reconstructor, with_clouds
from handtrack.pipeline.sinks import STAGE_NAMES
from handtrack.pipeline.sources import SequenceSource, open_source, stereo_views

__all__ = ["STATUSES", "STAGE_NAMES", "FrameResult", "Tracking", "track", "track_sequence",
           "make_settings"]

_SHORT = {"read": "rd", "colour": "col", "rectify": "rect", "disparity": "disp", "cloud": "cld",
          "filters": "filt", "fit": "fit", "total": "tot"}

#: The statuses of a :class:`FrameResult`.
STATUSES = ("tracked", "recovered", "lost", "empty")
#: The tracker's own statuses (``FrameResult.detail``) -> :data:`STATUSES`.
_STATUS = {"tracked": "tracked", "sized": "tracked",
           "init": "recovered", "reinit": "recovered", "escaped": "recovered",
           "lost": "lost", "empty": "empty", "dropped": "empty"}
_MIN_POINTS = 50   # the tracker's: fewer points than this is an empty frame
#: A sequence's frames read (PNGs decoded) ahead of the one being reconstructed, in
#: a thread of their own (:class:`handtrack.stereo.prefetch.Prefetcher`).
READ_AHEAD = 2


@dataclass
class FrameResult:
    """What the pipeline found in one frame.

    Attributes
    ----------
    frame : int
        Frame number.
    time_s : float
        The frame's time (s).
    joints : ndarray, shape (21, 3)
        The 21 joints (world mm) in the order of :data:`handtrack.JOINT_NAMES`;
        NaN when not fitted.
    pose : ndarray, shape (26,)
        The full model's parameters (:data:`handtrack.model.names.PARAM_NAMES`:
        mm and radians); NaN when not fitted.
    confidence : float
        In [0, 1]: the fraction of cloud points on the model times the
        fraction of the model's visible surface on the cloud.
    status : {'tracked', 'recovered', 'lost', 'empty'}
        ``tracked``: followed from the last frame; ``recovered``: found afresh
        (first frame, after a loss, or relaunched from shifted fingers);
        ``lost``: a cloud but no hand fitted with confidence; ``empty``: no
        cloud to fit (a dropped frame, or fewer than 50 points).
    detail : str
        The tracker's own status: 'tracked', 'init', 'escaped', 'reinit',
        'sized', 'lost', 'empty', or 'dropped' (no data for the frame).
    fitted : bool
        The frame has a pose.
    n_points : int
        Cloud points fitted (after filtering and subsampling).
    timings : dict of str to float
        Milliseconds per stage: ``read``, ``reconstruct`` (the stereo's
        whole time; its parts ``colour``, ``rectify``, ``disparity``,
        ``cloud`` for the rig's stereo, ``reconstruct.<stage>`` for another
        reconstructor that reports them), ``filters`` (the tracker's point
        filters), ``fit`` (the tracker's step without its filters),
        ``total`` (the frame end to end, read-ahead wait included).
    energy : float
    iterations : int
    model : str
        The fitted variant ('26', '21', '18', '9', '6').
    free : ndarray
        The variant's free parameters.
    free_names : tuple of str
        Their names.
    hand : HandMeasurements
        The hand fitted (the sized one once the size is calibrated).
    input : Frame or None
        The frame as the source gave it, with its cloud (None when the run
        does not keep inputs).
    n_nonfinite : int
        Points of the frame's cloud dropped for a NaN or infinite coordinate
        (by the source's reader or by the tracker).
    in_region : bool
        The frame's images were reconstructed only in the region the tracker
        predicted (issue 10), not the whole view.
    """

    frame: int
    time_s: float
    joints: np.ndarray
    pose: np.ndarray
    confidence: float
    status: str
    detail: str
    fitted: bool
    n_points: int
    timings: dict = field(default_factory=dict)
    energy: float = float("nan")
    iterations: int = 0
    model: str = "26"
    free: np.ndarray | None = None
    free_names: tuple = ()
    hand: HandMeasurements | None = None
    input: Frame | None = None
    n_nonfinite: int = 0
    in_region: bool = False


def _stage_medians(rows) -> dict:
    """Median of each of :data:`STAGE_NAMES` over the frames' timings (ms); a stage
    a frame did not run counts 0; stages no frame ran are left out."""
    rows = list(rows)
    return {k: round(float(np.median([r.get(k, 0.0) for r in rows])), 2) for k in STAGE_NAMES
            if any(k in r for r in rows)}


def _progress_note(recent, confidence, note) -> str:
    """The progress line's end: the last frames' stage medians, the confidence and
    ``on_frame``'s note (when it gave a str)."""
    med = _stage_medians(recent)
    return (" ".join(f"{_SHORT[k]} {v:.0f}" for k, v in med.items())
            + f" ms, conf {confidence:.2f}" + (f" {note}" if isinstance(note, str) else ""))


def make_settings(settings: TrackerSettings | None = None, **changes) -> TrackerSettings:
    """Tracker settings with some fields changed.

    Keyword arguments name fields of :class:`~handtrack.fit.tracker.TrackerSettings`
    (``d_max``, ``model``, ``max_points``...) or of its
    :class:`~handtrack.fit.frame.FitSettings` (``K``, ``max_iter``, ``robust``...).

    Raises
    ------
    TypeError
        For a name that is neither.
    """
    settings = settings or TrackerSettings()
    if not changes:
        return settings
    tracker_fields = {f.name for f in dataclasses.fields(TrackerSettings)}
    fit_fields = {f.name for f in dataclasses.fields(FitSettings)}
    top = {k: v for k, v in changes.items() if k in tracker_fields}
    fit = {k: v for k, v in changes.items() if k not in tracker_fields and k in fit_fields}
    unknown = set(changes) - set(top) - set(fit)
    if unknown:
        raise TypeError(f"unknown tracker setting {sorted(unknown)[0]!r}")
    if fit:
        top["fit"] = dataclasses.replace(top.get("fit", settings.fit), **fit)
    return dataclasses.replace(settings, **top)


def _hand(hand, source):
    """(the hand, what to call it in the summary)."""
    side = getattr(source, "side", None)
    if isinstance(hand, HandMeasurements):
        return hand, "given"
    if hand is not None:
        h = read_hand(hand)
        if side in ("right", "left"):
            h.side = side
        return h, str(hand)
    if hasattr(source, "read_hand"):
        hp = getattr(source, "hand_path", None)
        return source.read_hand(), str(hp) if hp else "default"
    return default_hand(side if side in ("right", "left") else "right"), "default"


def _rig_views(source):
    """Where the source's clouds were seen from, for the tracker's visibility: the
    source's own ``viewpoints``, else, for a source of images, its stereo pairs' camera
    centres (every image source: a camera, a video or a user's own, the same as
    ``handtrack track`` on its files); None for a single sensor."""
    views = getattr(source, "viewpoints", None)
    if views is None and getattr(source, "kind", None) == "images":
        views = stereo_views(getattr(source, "cameras", None) or {},
                             getattr(source, "stereo_pairs", None) or [])
    return views


class Tracking:
    """One tracking run over a source; iterate it (once) for :class:`FrameResult`.

    Made by :func:`track` (see there for the parameters).

    Attributes
    ----------
    source
        The source (from :func:`~handtrack.pipeline.sources.open_source`).
    hand : HandMeasurements
        The hand the run starts with.
    settings : TrackerSettings
    tracker : Tracker
    reconstructor : SequenceReconstructor or None
        The stereo of a source of images (or the one given).
    frames_in_region : int
        Frames so far reconstructed only in the predicted region.
    """

    def __init__(self, source, hand=None, settings: TrackerSettings | None = None, *,
                 kind: str = "auto", stereo_method: str = "sgbm",
                 depth_range_mm: tuple[float, float] = (250.0, 1000.0), skin=None,
                 viewpoint=None, keep_input: bool = True, reconstructor=None,
                 unit: str = "mm", full_frame: bool = False, overlap: bool = True,
                 roi_margin_mm: float = 25.0, disparity_options: dict | None = None,
                 roi_row_step: int | None = None, **settings_kw):
        self.source = open_source(source, kind, unit)
        self.settings = make_settings(settings, **settings_kw)
        self.hand, self.hand_name = _hand(hand, self.source)
        if self.settings.online_size is None:
            # a sequence folder without any hand.yaml: the tracker sizes the default hand
            # itself (fit/online_size.py); other sources (live ones: a sizing round takes
            # seconds in the tracker's thread) only when asked (online_size=True)
            online = (hand is None and isinstance(self.source, SequenceSource)
                      and self.source.hand_path is None)
            self.settings = dataclasses.replace(self.settings, online_size=online)
        if self.settings.online_size and self.hand_name == "default":
            self.hand_name = "default, sized online"
        if skin is None and getattr(self.source, "skin", None) is not None:
            from handtrack.cloud.skin import read_skin

            skin = read_skin(self.source.skin)
        self.skin = skin
        self.stereo_method = stereo_method
        self.reconstructor = reconstructor if reconstructor is not None else \
            stereo_reconstructor(self.source, stereo_method, depth_range_mm,
                                 disparity_options=disparity_options,
                                 region_row_step=roi_row_step, keep_behind=False)
        self.full_frame = bool(full_frame)
        self.overlap = bool(overlap)
        self.roi_margin_mm = float(roi_margin_mm)
        self.frames_in_region = 0
        vp = viewpoint if viewpoint is not None else getattr(self.source, "viewpoint", None)
        self.viewpoint = np.zeros(3) if vp is None else np.asarray(vp, dtype=float).reshape(3)
        self.tracker = Tracker(self.hand, self.settings, viewpoint=self.viewpoint, skin=skin,
                               viewpoints=_rig_views(self.source),
                               frustum=getattr(self.source, "frustum", None))
        self.keep_input = keep_input
        self._started = False

    @property
    def region_path(self) -> bool:
        """Images are reconstructed in the tracker's predicted region (issue 10):
        a source of images with the rig's stereo, and not ``full_frame``."""
        rec = self.reconstructor
        return (not self.full_frame and getattr(self.source, "kind", None) == "images"
                and rec is not None and hasattr(rec, "raws") and hasattr(rec, "reconstruct"))

    def info(self) -> dict:
        """What the run is, for a summary: sequence, fps, source, stereo_method, hand,
        unit (of the source's clouds), settings."""
        path = getattr(self.source, "path", None)
        kind = getattr(self.source, "kind", "clouds")
        return {"sequence": None if path is None else str(path),
                "fps": getattr(self.source, "fps", None),
                "source": kind,
                "stereo_method": self.stereo_method if kind == "images" else None,
                "hand": self.hand_name,
                "unit": getattr(self.source, "unit", "mm"),
                "full_frame": (not self.region_path) if kind == "images" else None,
                "settings": self.settings.as_dict()}

    def size_info(self) -> dict:
        """The calibrated size (``hand_scale``, ``finger_scales``), once estimated."""
        est = self.tracker.size_estimate
        if est is None:
            return {}
        sizer = self.tracker.sizer
        return {"hand_scale": est.scale, "finger_scales": est.finger_scales,
                "palm_scales": {"width": est.palm_width, "length": est.palm_length},
                "sizing": sizer.history if sizer is not None else []}

    def __iter__(self):
        if self._started:
            raise RuntimeError("a tracking run is iterated once; call track() again")
        self._started = True
        if not self.region_path:
            yield from self._whole_views()
        elif callable(getattr(self.source, "frame", None)) and hasattr(self.source, "frames"):
            yield from self._regions_read_ahead()
        else:
            yield from self._regions_in_order()

    def _whole_views(self):
        """Every frame's whole cloud (:func:`with_clouds`), fitted."""
        tracker = self.tracker
        frames = with_clouds(self.source, self.reconstructor)
        while True:
            t0 = time.perf_counter()
            try:
                fr = next(frames)
            except StopIteration:
                return
            if fr.points is None:
                o = tracker.step(np.zeros((0, 3)))
                o.status = "dropped"
            else:
                o = tracker.step(fr.points, fr.colours)
            yield self._result(fr, o, dict(fr.timings), t0)

    # -- issue 10 (realtime): tracking-driven stereo -------------------------------
    def _step_job(self, job):
        """Fit a frame reconstructed in ``job.region`` (None: the whole view); the
        tracker asks for the whole view (``search``) when it looks for the hand."""
        if job.points is None:
            o = self.tracker.step(np.zeros((0, 3)))
            o.status = "dropped"
            return o
        search = None if job.region is None else (lambda: job.whole_view(self.reconstructor))
        return self.tracker.step(job.points, job.colours, search=search, region=job.region)

    def _job_result(self, job, o, t0):
        fr = job.input if isinstance(job.input, Frame) else Frame(job.frame, 0.0)
        fr.points, fr.colours = job.points, job.colours
        timings = dict(fr.timings)
        timings.update(job.timings)
        timings["reconstruct"] = sum(v for k, v in job.timings.items() if k != "read")
        self.frames_in_region += job.region is not None
        return self._result(fr, o, timings, t0, in_region=job.region is not None)

    def _regions_read_ahead(self):
        """A source read by frame number (a sequence): frame f + 1 is read and
        reconstructed in a thread (``overlap``) while f is fitted, in the region
        predicted from the fits up to f - 1 (``steps=2``: the result does not
        depend on the thread); after the hand is found afresh the next frame's
        region is stale and that frame is redone around the new hand. Frame
        f + 2 is submitted as soon as f is fitted, before f's result is handed
        on (written, shown), so that the reconstruction thread does not wait
        for the writers."""
        from handtrack.stereo.prefetch import Prefetcher

        src, tracker, margin = self.source, self.tracker, self.roi_margin_mm
        start, n = int(getattr(src, "start", 0)), int(src.frames)
        in_region = set()                  # the frames submitted with a region
        with Prefetcher(self.reconstructor, src.frame, threaded=self.overlap,
                        read_ahead=READ_AHEAD, frames=n) as pre:

            def submit(f, region):
                if f < n:
                    if region is not None:
                        in_region.add(f)
                    pre.submit(f, region)

            # the first frame (or the first after a resume) in the whole view
            submit(start, None)
            submit(start + 1, tracker.predicted_region(steps=2, margin_mm=margin))
            for f in range(start, n):
                t0 = time.perf_counter()
                job = pre.result(f)
                in_region.discard(f)
                o = self._step_job(job)
                if f + 1 in in_region and o.status in ("init", "reinit", "sized"):
                    pre.redo(f + 1, tracker.predicted_region(steps=1, margin_mm=margin))
                submit(f + 2, tracker.predicted_region(steps=2, margin_mm=margin))
                yield self._job_result(job, o, t0)

    def _regions_in_order(self):
        """A source that is only an iterator (a live rig: its next frame cannot be
        read ahead): each frame reconstructed in the caller's thread, after the
        fit of the one before, in the region :meth:`_regions_read_ahead` gives
        it (predicted before that fit, ``steps=2``; ``steps=1`` after the hand
        was found afresh): the same regions, so the same joints, without the
        overlap."""
        from handtrack.stereo.prefetch import FrameJob, reconstruct_in

        rec, tracker, margin = self.reconstructor, self.tracker, self.roi_margin_mm
        it = iter(self.source)
        region = None                       # the first frame in the whole view
        while True:
            t0 = time.perf_counter()
            try:
                fr = next(it)
            except StopIteration:
                return
            job = FrameJob(fr.index, region if fr.points is None else None, input=fr)
            job.timings["read"] = (time.perf_counter() - t0) * 1e3
            if fr.points is None:
                job.raws = rec.raws(fr.images or {})
                job.points, job.colours = reconstruct_in(rec, job.raws, job.region,
                                                         job.timings)
            else:
                job.points, job.colours = fr.points, fr.colours
            region = tracker.predicted_region(steps=2, margin_mm=margin)
            o = self._step_job(job)
            if region is not None and o.status in ("init", "reinit", "sized"):
                region = tracker.predicted_region(steps=1, margin_mm=margin)
            yield self._job_result(job, o, t0)

    def _result(self, fr, o, timings, t0, in_region: bool = False) -> FrameResult:
        """The FrameResult of a frame ``fr`` fitted by the tracker's step ``o``;
        ``t0``: when the frame's work began (perf_counter)."""
        tracker = self.tracker
        detail = o.status
        status = _STATUS.get(detail, "tracked" if o.fitted else "lost")
        if status == "empty" and fr.points is not None and len(fr.points) >= _MIN_POINTS:
            status = "lost"          # a cloud, but no hand found in it
        filters = float(getattr(o, "filter_ms", 0.0))
        timings["filters"] = filters
        timings["fit"] = max(o.time_ms - filters, 0.0)
        timings["total"] = (time.perf_counter() - t0) * 1e3
        v = tracker.variant
        return FrameResult(
            frame=fr.index, time_s=fr.time_s, joints=o.joints, pose=o.params,
            confidence=float(o.confidence), status=status, detail=detail,
            fitted=o.fitted, n_points=o.n_points, timings=timings, energy=o.energy,
            iterations=o.iterations, model=v.name, free=o.free,
            free_names=tuple(v.free_names), hand=tracker.hand,
            input=fr if self.keep_input else None,
            n_nonfinite=int(fr.n_nonfinite) + int(getattr(o, "n_nonfinite", 0)),
            in_region=in_region)


def track(source, hand=None, settings: TrackerSettings | None = None, **kwargs) -> Tracking:
    """Track a hand through a source, frame by frame.

    Parameters
    ----------
    source : path, Sequence, source, or iterable of (points, colours)
        A sequence folder (its images, else its clouds), a
        :class:`~handtrack.pipeline.sources.RigSource` (image arrays of a
        calibrated rig), a :class:`~handtrack.pipeline.sources.CloudSource`,
        or any iterable of ``(points (N, 3) mm, colours (N, 3) uint8)``
        (colours optional; viewpoint at the origin).
    hand : HandMeasurements or path, optional
        The hand (a hand.yaml); default the sequence's, else the default hand.
    settings : TrackerSettings, optional
    kind : {'auto', 'images', 'clouds'}
        For a sequence folder: which of its data (keyword).
    stereo_method : {'sgbm', 'ncc'}
        Disparity backend for images (keyword).
    depth_range_mm : (float, float)
        Depths the stereo searches (keyword).
    skin : SkinEllipse, optional
        Skin colour for the initialisation; default the sequence's skin file.
    viewpoint : array_like, shape (3,), optional
        The sensor's centre (world mm); default the source's.
    keep_input : bool
        Keep each frame's input (images, cloud) in ``FrameResult.input``
        (needed by the video sink; default True).
    reconstructor : optional
        What turns a frame's images into its cloud: anything with
        ``cloud(images) -> (points, colours)`` (default: the stereo of the
        source's rig, :func:`~handtrack.pipeline.reconstruct.stereo_reconstructor`).
    unit : {'mm', 'cm', 'm'}
        The unit of the clouds of a sequence folder or an iterable (keyword;
        converted to mm; with 'mm' a cloud a few units across is refused as
        metres: :func:`~handtrack.pipeline.sources.cloud_in_mm`).
    full_frame : bool
        Images: reconstruct every frame over the whole images and depth range
        (keyword). Default (False): once the hand is tracked, each frame is
        reconstructed only where it can be (the tracker's
        :meth:`~handtrack.fit.tracker.Tracker.predicted_region` grown by
        ``roi_margin_mm``, :mod:`handtrack.stereo.roi`), the whole view only
        to find it (first frame, lost hand, re-initialisation).
    overlap : bool
        Images of a sequence: read and reconstruct frame k + 1 in a thread
        while frame k is fitted (keyword; same results as False). A source
        that is only an iterator (a live rig) is never read ahead: its frames
        are reconstructed in order, each in the region predicted from the
        fits up to the frame before.
    roi_margin_mm : float
        Margin around the predicted hand's surface (mm), on top of its motion.
    disparity_options : dict, optional
        Extra keyword arguments of the disparity backend (SGBM ``mode``...).
    roi_row_step : int or None
        Images, out of ``full_frame``: keep the points of every
        ``roi_row_step``-th rectified row (keyword; None: 2 for a rig of one
        pair, 3 for more, :func:`handtrack.stereo.sequence.region_row_step_for`).
        The region is matched on those rows only (half the matching for 2);
        the whole views the loop looks for the hand in are matched on the same
        rows, or one in twice as many for a rig of one pair
        (:data:`handtrack.stereo.sequence.ONE_PAIR_SEARCH_FACTOR`). Measured
        from the same states on the 8-sequence stereo harness (an earlier
        version, every rig at one step):
        1 row in 1 4.60 mm and 201 ms of CPU a frame (stereo and fit), 1 in 2
        4.73 mm and 137 ms, 1 in 3 5.24 mm and 111 ms. The points behind the
        region's farthest depth are not kept either.
    **settings_kw
        Fields of TrackerSettings or FitSettings to change (``d_max=80``, ``K=0.5``).

    Returns
    -------
    Tracking
        An iterable of :class:`FrameResult`, one per frame, in order.
    """
    return Tracking(source, hand, settings, **kwargs)


def track_sequence(seq_path, out, hand_path=None, settings: TrackerSettings | None = None,
                   source: str = "auto", stereo_method: str = "sgbm", skin=None,
                   progress: bool | None = None, sinks=(), resume: bool = False,
                   unit: str = "mm", on_frame=None, full_frame: bool = False,
                   overlap: bool = True, roi_margin_mm: float = 25.0,
                   disparity_options: dict | None = None,
                   roi_row_step: int | None = None) -> dict:
    """Track every frame of a sequence and write the results into ``out``.

    Writes ``joints.csv``, ``poses.csv``, ``summary.json`` and ``hand.yaml``
    (:class:`~handtrack.pipeline.sinks.ResultsWriter`: each frame's rows
    appended and flushed as it is tracked, summary.json at the start with
    ``complete: false`` and at the end), and after the first frame and then
    at most every half second the tracker's state (``tracker_state.pkl``,
    :mod:`handtrack.pipeline.resume`): a run stopped in any way (an error,
    Ctrl-C, SIGKILL) keeps every finished frame on disk, and ``resume=True``
    goes on from the frame after the last saved state (the frames after it
    are tracked again) with the results an uninterrupted run gives.

    Parameters
    ----------
    seq_path : path
        The sequence folder (or its sequence.yaml).
    out : path
        Output folder (created); neither the sequence folder nor inside it.
    hand_path : path, optional
        A hand.yaml; default the sequence's own, else the default hand.
    settings : TrackerSettings, optional
    source : {'auto', 'images', 'clouds'}
    stereo_method : {'ncc', 'sgbm'}
    skin : SkinEllipse, optional
        Skin model for the initialisation; default the sequence's ``skin``
        file, else the default ellipse.
    progress : bool, optional
        Show progress (default: a redrawn line on a terminal, a line every few
        seconds otherwise: :class:`handtrack.progress.Progress`).
    sinks : sequence of sinks, optional
        More sinks given every result (with its input); closed by the caller.
    resume : bool
        Go on with the stopped run in ``out`` (same sequence and settings).
    unit : {'mm', 'cm', 'm'}
        The unit the sequence's clouds are written in (see
        :func:`handtrack.pipeline.sources.cloud_in_mm`).
    on_frame : callable, optional
        Called as ``on_frame(frame, result)`` after each frame is tracked
        (``result`` a :class:`FrameResult`); what it returns, when a string, is
        shown in the progress line. ``handtrack track --gestures`` labels the
        postures with it (an online recogniser's update).
    full_frame, overlap, roi_margin_mm, disparity_options, roi_row_step
        Images: as in :func:`track` (the tracking-driven stereo of issue 10).
        A resumed run reconstructs its first frame over the whole view.

    Returns
    -------
    dict
        The summary (also written to ``out/summary.json``), with (the
        writer's) ``stage_ms`` (per-stage medians, :data:`STAGE_NAMES`),
        ``end_to_end_fps`` (frames / wall time of the loop),
        ``cpu_ms_per_frame`` (all threads) and
        ``main_thread_cpu_ms_per_frame``, ``frames_in_region``, ``full_frame``.
    """
    from handtrack.pipeline.outputs import check_output_folder
    from handtrack.pipeline.resume import STATE_FILE, Checkpoints, prepare_resume
    from handtrack.pipeline.sinks import ResultsWriter
    from handtrack.pipeline.sources import SequenceSource
    from handtrack.progress import Progress, log_every

    src = SequenceSource(seq_path, source, unit=unit)
    check_output_folder(out, src.path)
    run = track(src, hand=hand_path, settings=settings,
                stereo_method=stereo_method, skin=skin, keep_input=bool(sinks),
                full_frame=full_frame, overlap=overlap, roi_margin_mm=roi_margin_mm,
                disparity_options=disparity_options, roi_row_step=roi_row_step)
    info = run.info()
    if resume:
        res = prepare_resume(out, info)
        if res.complete:
            return res.summary
        src.start = res.start
        if res.tracker is not None:
            run.tracker = res.tracker
        info["resumed_from"] = res.start
    with ResultsWriter(out, hand=run.hand, info=info, resume=resume) as writer:
        recent = []                       # the last frames' stage times, for the progress line
        checkpoints = Checkpoints(out)
        with Progress(src.frames, "tracking", enabled=progress, done=src.start,
                      log_every=log_every()) as prog:
            try:
                for r in run:
                    writer.write(r)
                    checkpoints.after(r.frame, run.tracker)
                    for sink in sinks:
                        sink.write(r)
                    recent = (recent + [r.timings])[-30:]
                    note = on_frame(r.frame, r) if on_frame is not None else None
                    # the medians only when a line is written (0.3 ms a frame otherwise)
                    prog.advance(note=partial(_progress_note, recent, r.confidence, note))
            finally:
                writer.info.update(run.size_info())
    (Path(out) / STATE_FILE).unlink(missing_ok=True)   # complete: nothing to resume
    return writer.summary
