"""One stereo pair's raw images to a coloured world cloud (report 2.1-2.2).

raw Bayer mosaics -> colour (demosaic) -> rectified colour and grey images
-> disparity (NCC or SGBM) -> keep the pixels that pass the mask and colour
hooks -> triangulate into the world frame. The rectification is computed once
per rig (:func:`handtrack.stereo.rectify.cached_rectify_pair`) and reused for
every frame.
"""

from __future__ import annotations

import time
from typing import Protocol

import cv2
import numpy as np

from handtrack.camera.camera import BAYER_PATTERNS, Camera
from handtrack.errors import InputError
from handtrack.imaging.bayer import demosaic, remap_bayer
from handtrack.stereo.disparity import compute_disparity
from handtrack.stereo.rectify import RectifiedPair, cached_rectify_pair
from handtrack.stereo.roi import PairWindow, crop_maps, crop_raw, sgbm_pad
from handtrack.stereo.triangulate import disparity_to_cloud

__all__ = [
    "DEFAULT_DEMOSAIC",
    "ColourFilter",
    "to_colour",
    "rectify_raw",
    "disparity_range",
    "pair_to_cloud",
]

#: Demosaicing of the pipeline (:mod:`handtrack.imaging.bayer`). Measured on
#: planes textured with Kodak photographs (kodim08, 13, 19) at 500 mm, 640x480,
#: NCC: median distance to the plane 0.33-0.44 mm with ``anisotropic_hq``,
#: 0.46-0.55 mm with bilinear, 0.50-0.55 mm with ``anisotropic``, and 7% more
#: points kept; sampling the mosaic at the maps' real positions (``one_step``)
#: changed nothing measurable (``benchmarks/bench_stereo.py`` prints this).
DEFAULT_DEMOSAIC = "anisotropic_hq"


class ColourFilter(Protocol):
    """Anything that says which colours to keep (a skin model, say).

    Called with the RGB colours (N, 3) uint8 of the candidate points, returns
    a bool mask (N,).
    """

    def __call__(self, colours: np.ndarray) -> np.ndarray: ...


def _mosaic_pattern(img: np.ndarray, bayer: str, name: str) -> str:
    """The checked pattern of a raw mosaic."""
    pattern = str(bayer).upper()
    if pattern not in BAYER_PATTERNS:
        raise InputError(f"unknown Bayer pattern {bayer!r} (one of {BAYER_PATTERNS})",
                         field="bayer")
    if img.ndim != 2:
        raise InputError(f"a Bayer image must have one channel, got shape {img.shape}",
                         field=name)
    return pattern


def to_colour(image: np.ndarray, bayer: str | None, name: str = "image",
              demosaic_method: str = DEFAULT_DEMOSAIC) -> np.ndarray:
    """A camera's image as RGB (h, w, 3) uint8.

    Parameters
    ----------
    image : ndarray
        ``(h, w)`` raw mosaic when ``bayer`` is set; else ``(h, w, 3)`` RGB or
        ``(h, w)`` grey.
    bayer : str or None
        The camera's pattern (:data:`handtrack.camera.camera.BAYER_PATTERNS`).
    name : str
        Names the image in error messages.
    demosaic_method : str
        A method of :func:`handtrack.imaging.bayer.demosaic`.
    """
    img = np.asarray(image)
    if bayer is not None:
        pattern = _mosaic_pattern(img, bayer, name)
        img = demosaic(np.ascontiguousarray(img), pattern, demosaic_method)
    elif img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.ndim != 3 or img.shape[2] not in (3, 4):
        raise InputError(f"expected an RGB or grey image, got shape {img.shape}", field=name)
    if img.dtype != np.uint8:
        if img.dtype == np.uint16:
            img = (img >> 8).astype(np.uint8)
        else:
            img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img[:, :, :3])


def rectify_raw(pair: RectifiedPair, raw_left: np.ndarray, raw_right: np.ndarray,
                demosaic_method: str = DEFAULT_DEMOSAIC, one_step: bool = False,
                roi: PairWindow | None = None, timings: dict | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Demosaic and rectify one frame of a pair.

    Parameters
    ----------
    pair : RectifiedPair
    raw_left, raw_right : ndarray
        The images as recorded (see :func:`pair_to_cloud`).
    demosaic_method : str
        A method of :func:`handtrack.imaging.bayer.demosaic`.
    one_step : bool
        For Bayer cameras, sample the mosaic directly at the rectification
        map's real-valued positions (:func:`handtrack.imaging.bayer.remap_bayer`,
        the report's way, about 10x slower) instead of demosaicing the pixel
        grid and then resampling (``cv2.remap``, bilinear).
    roi : PairWindow, optional
        Only this window of the rectified images (:mod:`handtrack.stereo.roi`):
        only the raw crops it names are demosaiced, and the maps' window,
        shifted into the crops, resamples them (the full images' values
        there). The right images are the right window (``roi.rect_right``).
    timings : dict, optional
        Adds the milliseconds spent to its ``'colour'`` (demosaicing) and
        ``'rectify'`` (resampling, grey) entries.

    Returns
    -------
    left_rgb : ndarray, shape (H, W, 3), uint8
        Rectified left colour image (or its window).
    left_grey, right_grey : ndarray, shape (H, W), uint8
        Rectified grey images (0.299 R + 0.587 G + 0.114 B, report 2.2).
    """
    cl, cr = pair.cam_left, pair.cam_right
    w, h = cl.image_size
    for name, img in (("raw_left", raw_left), ("raw_right", raw_right)):
        img = np.asarray(img)
        if img.shape[0] != h or img.shape[1] != w:
            raise InputError(f"image is {img.shape[1]}x{img.shape[0]}, the camera is {w}x{h}",
                             field=name)
    out = []
    t_col = t_rect = 0.0
    for name, raw, cam, fixed, fmap, box, rect in (
            ("raw_left", raw_left, cl, pair.fixed_left, pair.map_left,
             None if roi is None else roi.raw_left,
             None if roi is None else roi.rect),
            ("raw_right", raw_right, cr, pair.fixed_right, pair.map_right,
             None if roi is None else roi.raw_right,
             None if roi is None else roi.rect_right)):
        t0 = time.perf_counter()
        if box is not None:
            raw = crop_raw(np.asarray(raw), box)
        if one_step and cam.bayer is not None:
            raw = np.asarray(raw)
            mx, my = fmap[..., 0], fmap[..., 1]
            if box is not None:
                x0, y0, x1, y1 = rect
                a = max(x0, 0)
                st = roi.row_step
                mx = np.pad(mx[y0:y1:st, a:x1] - box[0], ((0, 0), (a - x0, 0)), mode="edge")
                my = np.pad(my[y0:y1:st, a:x1] - box[1], ((0, 0), (a - x0, 0)), mode="edge")
            rgb = remap_bayer(raw, _mosaic_pattern(raw, cam.bayer, name), mx, my,
                              method=demosaic_method)
            t1 = time.perf_counter()
        else:
            colour = to_colour(raw, cam.bayer, name, demosaic_method)
            t1 = time.perf_counter()
            maps = fixed if box is None else crop_maps(fixed, rect, box, roi.row_step)
            rgb = cv2.remap(colour, maps[0], maps[1], cv2.INTER_LINEAR)
        out.append(rgb)
        t_col += t1 - t0
        t_rect += time.perf_counter() - t1
    t0 = time.perf_counter()
    left_rgb, right_rgb = out
    left_grey = cv2.cvtColor(left_rgb, cv2.COLOR_RGB2GRAY)
    right_grey = cv2.cvtColor(right_rgb, cv2.COLOR_RGB2GRAY)
    t_rect += time.perf_counter() - t0
    if timings is not None:
        timings["colour"] = timings.get("colour", 0.0) + t_col * 1e3
        timings["rectify"] = timings.get("rectify", 0.0) + t_rect * 1e3
    return left_rgb, left_grey, right_grey


def disparity_range(pair: RectifiedPair, depth_range_mm: tuple[float, float],
                    multiple: int = 1) -> tuple[int, int]:
    """``(min_disp, num_disp)`` covering depths ``near .. far`` (mm), with a
    pixel to spare at each end; ``num_disp`` rounded up to ``multiple``."""
    near, far = (float(v) for v in depth_range_mm)
    if not 0 < near < far:
        raise InputError(f"depth range must be 0 < near < far, got {depth_range_mm}",
                         field="depth_range_mm")
    d_far = pair.focal_px * pair.baseline_mm / far
    d_near = pair.focal_px * pair.baseline_mm / near
    lo = max(int(np.floor(d_far)) - 1, 0)
    num = int(np.ceil(d_near)) + 2 - lo
    num = -(-num // multiple) * multiple
    return lo, num


def pair_to_cloud(raw_left: np.ndarray, raw_right: np.ndarray, cam_left: Camera,
                  cam_right: Camera, method: str = "ncc",
                  depth_range_mm: tuple[float, float] = (250.0, 1000.0),
                  min_disp: int | None = None, num_disp: int | None = None,
                  mask: np.ndarray | None = None, colour_filter: ColourFilter | None = None,
                  pair: RectifiedPair | None = None, disparity_options: dict | None = None,
                  demosaic_method: str = DEFAULT_DEMOSAIC, one_step: bool = False,
                  roi: PairWindow | None = None, timings: dict | None = None,
                  row_step: int = 1,
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Coloured world cloud of one stereo frame.

    Parameters
    ----------
    raw_left, raw_right : ndarray
        The cameras' images as recorded: one-channel Bayer mosaics when the
        camera's ``bayer`` is set, else RGB (h, w, 3) or grey (h, w).
    cam_left, cam_right : Camera
        The calibrated pair (``cam_right`` to the right of ``cam_left``).
    method : {'ncc', 'sgbm'}
        Disparity backend (:func:`handtrack.stereo.disparity.compute_disparity`).
    depth_range_mm : (float, float)
        Depths (mm, in the rectified left camera) searched; sets the
        disparity range unless ``min_disp``/``num_disp`` are given.
    min_disp, num_disp : int, optional
        Explicit disparity range (pixels).
    mask : ndarray of bool, shape (h, w), optional
        Pixels of the raw left image to keep (a hand's region, say).
    colour_filter : ColourFilter, optional
        Keeps the points whose colour it accepts (e.g. a
        :class:`handtrack.cloud.skin.SkinEllipse`).
    pair : RectifiedPair, optional
        A precomputed rectification; default the cached one of these cameras.
    disparity_options : dict, optional
        Extra keyword arguments of the backend (``window``, ...).
    demosaic_method, one_step : str, bool
        Colour reconstruction of Bayer images (see :func:`rectify_raw`).
    roi : PairWindow, optional
        Reconstruct only this window of the rectified pair, over its
        disparity band (:func:`handtrack.stereo.roi.pair_window`: where the
        tracked hand can be); ``depth_range_mm``, ``min_disp`` and
        ``num_disp`` are then not used. Default: the whole images.
    timings : dict, optional
        Adds the milliseconds of each stage to its entries ``'colour'``,
        ``'rectify'``, ``'disparity'`` and ``'cloud'`` (triangulation and
        the mask and colour tests).
    row_step : int
        Without ``roi``: keep the points of every ``row_step``-th rectified
        row only (the density a window with that ``row_step`` gives; the
        whole images are still matched). With ``roi``, its own row step
        is used.

    Returns
    -------
    points : ndarray, shape (N, 3), float64
        World positions (mm).
    colours : ndarray, shape (N, 3), uint8
        RGB of each point, from the rectified left image.
    """
    if pair is None:
        pair = cached_rectify_pair(cam_left, cam_right)
    left_rgb, left_grey, right_grey = rectify_raw(pair, raw_left, raw_right, demosaic_method,
                                                  one_step, roi=roi, timings=timings)
    t0 = time.perf_counter()
    opts = dict(disparity_options or {})
    if roi is not None:
        min_disp, num_disp, shift = 0, roi.num_disp, roi.shift
    else:
        shift = 0
        if min_disp is None or num_disp is None:
            lo, num = disparity_range(pair, depth_range_mm, 16 if method == "sgbm" else 1)
            min_disp = lo if min_disp is None else min_disp
            num_disp = num if num_disp is None else num_disp
    if roi is not None and method == "sgbm":
        # the window's first columns serve the search only: a few replicated columns
        # before them start SGBM's paths (roi.SGBM_RUNUP)
        opts.setdefault("pad", sgbm_pad(roi))
    disp = compute_disparity(left_grey, right_grey, int(min_disp), int(num_disp), method=method,
                             **opts)
    t1 = time.perf_counter()
    keep = np.isfinite(disp)
    if roi is None and row_step > 1:
        keep[np.arange(keep.shape[0]) % int(row_step) != 0] = False
    if roi is not None:
        # only the region's columns, and no match at the band's near end (roi.PairWindow)
        keep[:, :max(roi.keep_x0 - roi.rect[0], 0)] = False
        keep &= ~(disp >= roi.num_disp - 1)
        # a match left of the right image is the crop's replicated border's, not the scene's
        cols = np.arange(roi.rect[0], roi.rect[2], dtype=np.float32)[None, :]
        keep &= disp + roi.shift <= cols
        if roi.min_disp_kept > 0:
            keep &= disp >= roi.min_disp_kept - roi.shift
    if mask is not None:
        m = np.asarray(mask)
        w, h = cam_left.image_size
        if m.shape != (h, w):
            raise InputError(f"mask is {m.shape[1]}x{m.shape[0]}, the camera is {w}x{h}",
                             field="mask")
        if roi is None:
            maps = pair.fixed_left
        else:
            m = crop_raw(m, roi.raw_left)
            maps = crop_maps(pair.fixed_left, roi.rect, roi.raw_left, roi.row_step)
        m = cv2.remap(m.astype(np.uint8), maps[0], maps[1], cv2.INTER_NEAREST) > 0
        keep &= m
    if colour_filter is not None:  # every pixel at once: cheaper than gathering the kept ones
        h_r, w_r = keep.shape
        ok = np.asarray(colour_filter(left_rgb.reshape(-1, 3)), dtype=bool)
        keep &= ok.reshape(h_r, w_r)
    origin = None if roi is None else roi.rect[:2]
    out = disparity_to_cloud(disp, pair, left_rgb, mask=keep, origin=origin,
                             disparity_offset=shift, row_step=1 if roi is None else roi.row_step)
    if timings is not None:
        t2 = time.perf_counter()
        timings["disparity"] = timings.get("disparity", 0.0) + (t1 - t0) * 1e3
        timings["cloud"] = timings.get("cloud", 0.0) + (t2 - t1) * 1e3
    return out
