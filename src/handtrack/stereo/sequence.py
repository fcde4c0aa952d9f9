"""A camera rig's images to one merged world cloud per frame (report 2.1).

:class:`SequenceReconstructor` rectifies each stereo pair of a rig (a
sequence's cameras) once, then, frame by frame, takes the cameras' images as
arrays, computes each pair's cloud
(:func:`handtrack.stereo.pipeline.pair_to_cloud`) and merges them
(:func:`handtrack.stereo.triangulate.merge_clouds`). Reading a sequence's
images by frame number is the sequence source's job
(:class:`handtrack.pipeline.sources.SequenceSource`, with :func:`read_image`).

The reconstruction can be limited to a region where the hand can be (spheres
from the tracker's prediction, :mod:`handtrack.stereo.roi`): each pair then
works on its window and disparity band only (:meth:`SequenceReconstructor.cloud`
with ``region``; :meth:`~SequenceReconstructor.raws` and
:meth:`~SequenceReconstructor.reconstruct` as two steps).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from handtrack.camera.camera import rotated_camera
from handtrack.errors import InputError
from handtrack.imaging.bayer import METHODS as DEMOSAIC_METHODS
from handtrack.io.png import read_png
from handtrack.stereo.pipeline import DEFAULT_DEMOSAIC, ColourFilter, pair_to_cloud
from handtrack.stereo.rectify import cached_rectify_pair
from handtrack.stereo.roi import PairWindow, pair_window, whole_window
from handtrack.stereo.triangulate import merge_clouds

#: The stages of a frame's reconstruction, as :meth:`SequenceReconstructor.reconstruct`
#: and the frame sources time them (milliseconds): PNG reading and decoding, demosaicing,
#: rectification (resampling and grey), matching, and the cloud
#: (triangulation, colour test, merging the pairs).
STAGES = ("read", "colour", "rectify", "disparity", "cloud")

#: SGBM's mode for a rig's frames: OpenCV's 3-way mode. On the tracking benchmarks
#: (bench_pipeline.py --sgbm-modes, 8 sequences of 60 frames and the 8-sequence
#: harness) it matched the hand as well as the 5-direction mode or better (harness
#: 3.46 against 3.76 mm mean) in 60 % of its time (2 cameras: 12.1 against 20.3 ms a
#: frame in the region).
RIG_SGBM_MODE = "3way"

#: SGBM's block size for a rig's frames (pixels; its smoothness penalties P1, P2
#: scale with its square). 3 rather than disparity_sgbm's 5: on the tracking
#: benchmarks (in-process A/B, the 4 sequences of 60 frames and the harness's,
#: each rig) the mean joint error went 3.73 -> 3.48 mm (2 cameras, 60 frames),
#: 3.57 -> 3.39 (the harness's 2-camera sequences), 3.32 -> 3.24 and 3.26 -> 3.23
#: (3 cameras), in 5-10 % less CPU a frame; on the real Middlebury 2003 pairs,
#: 3-way, 64 disparities, pixels more than 2 off: teddy 6.4 -> 5.5 %, cones 5.1 ->
#: 4.9 % (1 pixel: no better than 3, 7: worse).
RIG_SGBM_WINDOW = 3

#: The demosaicing of a rig's frames matched by SGBM: OpenCV's bilinear
#: (:mod:`handtrack.imaging.bayer`), rather than the pipeline's default
#: ``anisotropic_hq`` (:data:`handtrack.stereo.pipeline.DEFAULT_DEMOSAIC`, which
#: NCC keeps: it measured better for NCC). On the tracking benchmarks (in-process
#: A/B, bench_pipeline's code) the 8-sequence harness went 3.31 -> 3.22 mm and the
#: 4 sequences of 60 frames (2 cameras) 3.48 -> 3.44, while the colour stage went
#: 3.2-3.6 -> 0.3-0.4 ms a frame with 2 cameras and 12-15 -> 1.0-1.6 with 3; on
#: planes textured with Kodak photographs (bench_stereo's, SGBM 3-way, block 3)
#: the median distance to the plane is the same (0.87-0.92 against 0.85-0.93 mm),
#: the 90th percentile 3-6 % larger.
RIG_SGBM_DEMOSAIC = "opencv_bilinear"

#: The region's row step of a rig of one pair, and of more pairs, when
#: :class:`SequenceReconstructor` is given ``region_row_step=None``. The tracker fits
#: at most 10,000 points: one pair's window at 1 row in 2 gives it 12,000-19,000
#: (1 in 3 cost 0.5 mm on the 2-camera harness), the 3-camera rig's two windows at 1
#: in 2 24,000-39,000, of which it dropped 60 %. At 1 in 3 (in-process A/B on the
#: 4 benchmark sequences of 60 frames, 3 cameras, bench_pipeline's code): 102 -> 80
#: ms of CPU a frame, 17.2 -> 21.9 frames/s, mean error 3.42 -> 3.47 mm.
ONE_PAIR_ROW_STEP = 2
MANY_PAIRS_ROW_STEP = 3

#: How many times sparser than its region a rig of one pair reconstructs the whole
#: view that the tracking-driven loop looks for the hand in (the first frame, a lost
#: hand, a re-initialisation): the initialisation fits 3,000 of its points and the
#: frame's fit 10,000 of the hand's, so it needs no more; the whole view (SGBM over
#: the whole image and depth range) was 60-120 ms of the first two frames. In-process
#: A/B, the 4 benchmark sequences of 60 frames x 2, 2 cameras: 31.4 -> 33.9 frames/s,
#: 56.7 -> 51.2 ms of CPU a frame; mean error 3.70 -> 3.73 mm there, 3.60 -> 3.57 on
#: the harness's 2-camera sequences. A rig of several pairs keeps its region's step
#: (1 in 6 rows cost it 0.1 mm on both sets for 0.7 frames/s).
ONE_PAIR_SEARCH_FACTOR = 2

__all__ = ["SequenceReconstructor", "read_image", "STAGES", "RIG_SGBM_MODE", "RIG_SGBM_WINDOW",
           "RIG_SGBM_DEMOSAIC",
           "ONE_PAIR_ROW_STEP", "MANY_PAIRS_ROW_STEP", "ONE_PAIR_SEARCH_FACTOR",
           "region_row_step_for"]


def region_row_step_for(n_pairs: int) -> int:
    """The default region row step of a rig of ``n_pairs`` stereo pairs
    (:data:`ONE_PAIR_ROW_STEP`, :data:`MANY_PAIRS_ROW_STEP`)."""
    return ONE_PAIR_ROW_STEP if int(n_pairs) == 1 else MANY_PAIRS_ROW_STEP


def read_image(path, bayer: str | None) -> np.ndarray | None:
    """A sequence image: the raw mosaic (h, w) with ``bayer``, else RGB or grey.

    Returns None when the file does not exist (a dropped frame).

    Raises
    ------
    InputError
        The file is not an image, or has colour channels for a Bayer camera.
    """
    img = read_png(path)
    if img is None:
        return None
    if img.ndim == 3:
        if bayer is not None:
            raise InputError(f"has {img.shape[2]} channels but the camera is Bayer {bayer} "
                             "(one channel)", path)
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    return img


class SequenceReconstructor:
    """Clouds of a rig's frames from its cameras' images.

    Parameters
    ----------
    seq : handtrack.io.sequence.Sequence, or any object with ``cameras``
        The rig: ``cameras`` (dict of name -> Camera) and ``stereo_pairs``
        (list of (name, name)), as a sequence, a
        :class:`handtrack.pipeline.sources.RigSource` or a sequence source
        has them; ``yaml_path``, when it has one, is named in errors.
    method : {'ncc', 'sgbm'}
        Disparity backend.
    depth_range_mm : (float, float)
        Depths searched (mm from each pair's left camera).
    colour_filter : ColourFilter, optional
        Keeps the points whose colours it accepts (a skin ellipse).
    merge_voxel_mm : float, optional
        Merge the pairs' clouds to one point per voxel of this side (mm);
        None: concatenate.
    disparity_options : dict, optional
        Extra keyword arguments of the disparity backend. For SGBM the mode
        defaults to ``'3way'`` (:data:`RIG_SGBM_MODE`; ``{'mode': 'sgbm'}``
        gives OpenCV's 5-direction mode) and the block size to 3 pixels
        (:data:`RIG_SGBM_WINDOW`).
    demosaic : str, optional
        Demosaicing of Bayer cameras (:data:`handtrack.imaging.bayer.METHODS`);
        default :data:`RIG_SGBM_DEMOSAIC` for SGBM, the pipeline's
        (:data:`handtrack.stereo.pipeline.DEFAULT_DEMOSAIC`) for NCC.
    region_row_step : int or None
        In a region (:meth:`reconstruct` with ``region``), reconstruct every
        ``region_row_step``-th rectified row only
        (:attr:`handtrack.stereo.roi.PairWindow.row_step`); the whole view
        uses every row unless :meth:`reconstruct` is given a ``row_step``. None:
        by the rig's pairs (:func:`region_row_step_for`: 2 for one pair, 3 for
        more). The tracking-driven loop searches its whole views at
        :attr:`search_row_step`: twice that for one pair
        (:data:`ONE_PAIR_SEARCH_FACTOR`), the same for more.
    keep_behind : bool
        False: in a region, the points behind its farthest depth are not
        kept (:func:`handtrack.stereo.roi.pair_window`).
    pair_threads : bool
        With several pairs (the 3-camera rig), each pair after the first is
        reconstructed in a thread of its own while the first is in the
        caller's (the same clouds; OpenCV's matching and the compiled kernels
        release the GIL).

    Notes
    -----
    A pair listed right-to-left (its second camera on the left) is swapped.
    """

    def __init__(self, seq, method: str = "sgbm",
                 depth_range_mm: tuple[float, float] = (250.0, 1000.0),
                 colour_filter: ColourFilter | None = None,
                 merge_voxel_mm: float | None = None, disparity_options: dict | None = None,
                 region_row_step: int | None = 1, keep_behind: bool = True,
                 pair_threads: bool = True, demosaic: str | None = None):
        self.seq = seq
        self.pair_threads = bool(pair_threads)
        self._pool = None  # the threads of the pairs after the first (made on first use)
        self.method = method
        self.depth_range_mm = depth_range_mm
        self.colour_filter = colour_filter
        self.merge_voxel_mm = merge_voxel_mm
        if method == "sgbm":
            disparity_options = {"mode": RIG_SGBM_MODE, "window": RIG_SGBM_WINDOW,
                                 **(disparity_options or {})}
        self.disparity_options = disparity_options
        if demosaic is None:
            demosaic = RIG_SGBM_DEMOSAIC if method == "sgbm" else DEFAULT_DEMOSAIC
        if demosaic not in DEMOSAIC_METHODS:
            raise ValueError(f"demosaic must be one of {', '.join(DEMOSAIC_METHODS)}, "
                             f"got {demosaic!r}")
        self.demosaic = demosaic
        self.keep_behind = bool(keep_behind)
        where = getattr(seq, "yaml_path", None)
        if not seq.cameras:
            raise InputError("the sequence has no cameras to reconstruct from", where, "cameras")
        self.pairs = []
        for a, b in seq.stereo_pairs:
            ca, cb = seq.cameras[a], seq.cameras[b]
            base = ca.R @ (cb.center - ca.center)
            # a vertical pair (one camera above the other) is matched on its images
            # turned 90 degrees, where it is a horizontal one
            turn = abs(base[1]) > abs(base[0])
            if turn:
                ca, cb = rotated_camera(ca), rotated_camera(cb)
                base = ca.R @ (cb.center - ca.center)
            # the second camera's centre, seen from the first: on its left?
            if base[0] < 0:
                ca, cb = cb, ca
            self.pairs.append((ca, cb, cached_rectify_pair(ca, cb), turn))
        if not self.pairs:
            raise InputError("needs at least one stereo pair of cameras", where, "stereo_pairs")
        self.region_row_step = region_row_step_for(len(self.pairs)) \
            if region_row_step is None else int(region_row_step)
        # the whole views the tracking-driven loop searches (:data:`ONE_PAIR_SEARCH_FACTOR`)
        self.search_row_step = self.region_row_step * (
            ONE_PAIR_SEARCH_FACTOR if len(self.pairs) == 1 else 1)

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_pool"] = None  # threads are not pickled: made again on first use
        return state

    @property
    def camera_names(self) -> list[str]:
        """The cameras whose images :meth:`cloud` uses, in pair order."""
        names = []
        for cl, cr, _, _ in self.pairs:
            names += [n for n in (cl.name, cr.name) if n not in names]
        return names

    def cloud(self, images, region=None, timings: dict | None = None
              ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The merged cloud of one frame: ``(points (N, 3) mm, colours (N, 3) uint8)``.

        Parameters
        ----------
        images : mapping of str to ndarray or None
            Each camera's image by name, as :func:`read_image` gives it: the
            raw mosaic (h, w) for a Bayer camera, else RGB (h, w, 3) or grey;
            None (or absent) for a missing image.
        region, timings
            As in :meth:`reconstruct`.

        Returns
        -------
        (points, colours)
            ``(None, None)`` when no pair has both of its images (a dropped
            frame); a pair missing an image is left out.
        """
        return self.reconstruct(self.raws(images), region, timings)

    def raws(self, images) -> list:
        """One frame's images per pair: ``[(raw_left, raw_right) or None, ...]``.

        ``images`` as in :meth:`cloud`; a turned pair's images are turned; None
        for a pair missing an image (a dropped frame).
        """
        raws = []
        for cl, cr, _, turn in self.pairs:
            # the turned cameras keep their names: the images as recorded
            raw_l, raw_r = images.get(cl.name), images.get(cr.name)
            if raw_l is None or raw_r is None:
                raws.append(None)
                continue
            if turn:
                raw_l = np.ascontiguousarray(np.rot90(raw_l, -1))
                raw_r = np.ascontiguousarray(np.rot90(raw_r, -1))
            raws.append((raw_l, raw_r))
        return raws

    def windows(self, region, row_step: int | None = None) -> list[PairWindow | None]:
        """Each pair's window and disparity band for a region (None: the whole pair).

        Parameters
        ----------
        region : (centres (M, 3), radii (M,)) or None
            Spheres (world, mm) the hand lies in.
        row_step : int, optional
            The windows' row step; default :attr:`region_row_step`.
        """
        if region is None:
            return [None] * len(self.pairs)
        centres, radii = region
        block = (self.disparity_options or {}).get("window", 5 if self.method == "sgbm" else 9)
        return [pair_window(pair, centres, radii, self.method, block, self.depth_range_mm,
                            row_step=self.region_row_step if row_step is None else row_step,
                            keep_behind=self.keep_behind)
                for _, _, pair, _ in self.pairs]

    def reconstruct(self, raws: list, region=None, timings: dict | None = None,
                    row_step: int | None = None
                    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The merged cloud of one frame's images per pair (from :meth:`raws`).

        Parameters
        ----------
        raws : list
            :meth:`raws`' output.
        region : (centres (M, 3), radii (M,)) or None
            Where the hand can be (world, mm): each pair reconstructs only its
            window of it, over the disparities of its depths
            (:func:`handtrack.stereo.roi.pair_window`; a pair whose window
            would be most of the image, or that cannot see the region, does
            the whole image). None: the whole images and depth range.
        timings : dict, optional
            Adds each stage's milliseconds (:data:`STAGES`).
        row_step : int, optional
            Points of every ``row_step``-th rectified row only; default
            :attr:`region_row_step` in a region and 1 for the whole view. The
            tracking-driven loop gives its whole views :attr:`search_row_step`
            (the region's step, or twice it for one pair), so that the whole
            views it looks for the hand in are no denser than its regions (a
            cloud with far fewer points than the last reads as a hand that
            moved away).

        Returns
        -------
        points : ndarray, shape (N, 3) or None
        colours : ndarray, shape (N, 3), uint8, or None
            ``(None, None)`` when no pair has both images.
        """
        clouds = []
        step = int(row_step) if row_step is not None else \
            (self.region_row_step if region is not None else 1)
        windows = self.windows(region, step)
        if step > 1:  # a pair's whole view is matched on those rows only, too
            windows = [whole_window(p[2], self.method, self.depth_range_mm, step)
                       if w is None else w for w, p in zip(windows, self.pairs, strict=True)]
        jobs = [(cl, cr, pair, raw, roi) for (cl, cr, pair, _), raw, roi
                in zip(self.pairs, raws, windows, strict=True) if raw is not None]

        def one(job, tm):
            cl, cr, pair, raw, roi = job
            return pair_to_cloud(
                raw[0], raw[1], cl, cr, method=self.method, depth_range_mm=self.depth_range_mm,
                colour_filter=self.colour_filter, pair=pair,
                disparity_options=self.disparity_options, demosaic_method=self.demosaic,
                roi=roi, timings=tm,
                row_step=step)

        # each pair's stages in its own thread (OpenCV's and the kernels' work releases the
        # GIL): the same clouds, merged in pair order; each pair's times are summed
        tms = [{} for _ in jobs]
        if self.pair_threads and len(jobs) > 1:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=len(self.pairs) - 1,
                                                thread_name_prefix="handtrack-pair")
            futures = [self._pool.submit(one, j, t) for j, t in zip(jobs[1:], tms[1:],
                                                                    strict=True)]
            clouds = [one(jobs[0], tms[0])] + [f.result() for f in futures]
        else:
            clouds = [one(j, t) for j, t in zip(jobs, tms, strict=True)]
        if timings is not None:
            for tm in tms:
                for k, v in tm.items():
                    timings[k] = timings.get(k, 0.0) + v
        if not clouds:
            return None, None
        t0 = time.perf_counter()
        out = merge_clouds(clouds, voxel_mm=self.merge_voxel_mm)
        if timings is not None:
            timings["cloud"] = timings.get("cloud", 0.0) + (time.perf_counter() - t0) * 1e3
        return out
