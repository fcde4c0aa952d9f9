"""Where a frame is reconstructed: the predicted hand's window in each pair (issue 10).

Once the hand is tracked, a frame need not be demosaiced, rectified and
matched over the whole image and the whole depth range: the hand can only be
near where it is predicted. The tracker gives that region as spheres (world
centres and radii, mm: the predicted model's surface points grown by a
margin); :func:`pair_window` turns it into one stereo pair's

* rectified window: the rows and columns of the rectified left image the
  spheres cover (their exact perspective extent: the rectified cameras have
  no distortion), widened to the left by the disparities searched, so that
  every covered pixel has its whole search range inside the crop. Only the
  covered columns give points: in the added ones the matchers' left-right
  check is blind (their right pixels' own matches lie partly outside the
  crop), and they gave SGBM 600-1300 false points a frame on the synthetic
  sequences;
* disparity band: from the disparity of the nearest depth the spheres reach
  (``d = f B / Z``) down to that of the far end of the depth range searched
  (a pixel to spare at each end). The far side is not cut at the hand: a
  matcher given only the hand's depths places the background seen around the
  hand inside the band (measured on the synthetic sequences, 640x480, SGBM:
  53,000 false points within 100 mm of the hand against 34,000 true ones,
  most of them spread over the band and passing the colour test); searching
  down to the far end puts them where the whole image does, behind the hand
  where the tracker's ``d_max`` filter drops them. What is nearer than the
  region (rarely anything) is left out;
* raw crops: the rectangles of the raw left and right mosaics that the
  rectification maps of those windows read, plus a margin for the
  demosaicing's neighbourhood, with even offsets so that a crop keeps its
  image's Bayer pattern.

Two savings on top (:attr:`PairWindow.row_step`, :attr:`PairWindow.min_disp_kept`):
only every second rectified row of the window is resampled, matched and
triangulated (every third for a rig of several pairs:
:func:`handtrack.stereo.sequence.region_row_step_for`; the tracker fits at
most 10,000 points, and a hand at 450 mm gives a window 3-4 times that many;
skipping rows keeps the disparity's resolution, skipping columns would not:
half-resolution matching fused the fingers, 40 mm of error), and the matches
behind the region's farthest depth
(the background behind the hand, most of a window's points) are matched but
not kept. SGBM's paths need a run-up before the region (:data:`SGBM_RUNUP`).

The crop path then gives the same rectified pixels as the full image inside
the window (:func:`crop_maps` shifts the fixed-point maps into the crop's
coordinates exactly). Only the matchers' view of the border differs (SGBM's
paths start at the crop's edge, NCC's ambiguity and left-right tests see the
band only), which is why the region carries a margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from handtrack.stereo.rectify import RectifiedPair

__all__ = ["PairWindow", "pair_window", "whole_window", "sgbm_pad", "crop_maps", "crop_raw",
           "DEMOSAIC_MARGIN", "SGBM_RUNUP"]

#: Raw pixels kept around what the maps read, so that demosaicing the crop
#: gives the full image's colours there (the widest method, ``anisotropic_hq``,
#: reads 5 pixels around a site; a test checks the equality).
DEMOSAIC_MARGIN = 6

#: Columns SGBM matches before a window's kept columns (OpenCV matches no
#: column before ``num_disp``; a window's first ``num_disp`` columns serve the
#: search only, but the matcher's paths need a run-up before the region:
#: :func:`sgbm_pad` pads the window so that OpenCV matches this many).
#: Measured from the same states on the 8-sequence stereo harness, 2 rows in 1
#: (joint error): padding the whole
#: ``num_disp`` (117-144 columns) 4.75 mm, 64 columns 4.73 mm, 16 columns 5.22
#: mm; without a row step, all 4.60 mm, 16 columns 5.32 mm.
SGBM_RUNUP = 64


@dataclass(frozen=True)
class PairWindow:
    """The part of one rectified pair a frame reconstructs.

    Attributes
    ----------
    rect : (int, int, int, int)
        ``(x0, y0, x1, y1)``: the rectified left window (pixels, ends
        exclusive), including the columns the disparity search needs.
    shift : int
        The right window is the left one moved ``shift`` pixels to the left;
        a disparity ``d'`` found between the crops is ``d = shift + d'`` in the
        full rectified images (``shift`` is the band's smallest disparity).
    num_disp : int
        Disparities searched between the crops: ``0 .. num_disp - 1``;
        matches at the band's near end (``d' >= num_disp - 1``, the true one
        may lie beyond it) are rejected.
    keep_x0 : int
        First rectified column whose points are kept (the region's left
        edge; the columns before it serve the search only).
    raw_left, raw_right : (int, int, int, int)
        ``(x0, y0, x1, y1)`` of the raw crops (even ``x0``, ``y0``).
    row_step : int
        Every ``row_step``-th rectified row of the window is reconstructed
        (rows ``y0, y0 + row_step, ...``; columns all): the tracker needs
        fewer points than a window's every pixel gives, and rows, unlike
        columns, can be skipped without losing the disparity's resolution.
    min_disp_kept : float
        Matches of smaller disparity (full image, pixels) lie behind every
        sphere of the region: they are matched (the band runs to the far
        end), but not kept. 0: all kept.
    """

    rect: tuple[int, int, int, int]
    shift: int
    num_disp: int
    keep_x0: int
    raw_left: tuple[int, int, int, int]
    raw_right: tuple[int, int, int, int]
    row_step: int = 1
    min_disp_kept: float = 0.0

    @property
    def rect_right(self) -> tuple[int, int, int, int]:
        """The rectified right window (may start left of column 0)."""
        x0, y0, x1, y1 = self.rect
        return x0 - self.shift, y0, x1 - self.shift, y1

    @property
    def pixels(self) -> int:
        """Pixels of the rectified window that are matched (its rows at ``row_step``)."""
        x0, y0, x1, y1 = self.rect
        return (x1 - x0) * len(range(y0, y1, self.row_step))


def _extent(c, z, r, f, centre):
    """Pixel extent along one axis of spheres (centres ``c`` across, ``z`` along the
    optical axis, radii ``r``) in a pinhole camera of focal ``f`` (px)."""
    rho = np.hypot(c, z)
    alpha = np.arctan2(c, z)
    beta = np.arcsin(np.minimum(r / rho, 1.0))
    lo = f * np.tan(alpha - beta) + centre
    hi = f * np.tan(alpha + beta) + centre
    return float(lo.min()), float(hi.max())


@njit(cache=True, nogil=True)
def _map_extent(fixed_xy, w, h):
    """(min u, min v, max u, max v) of the map positions that read the image
    (within 2 pixels of it); max u < min u when none does."""
    umin, vmin, umax, vmax = w + 2, h + 2, -3, -3
    for i in range(fixed_xy.shape[0]):
        for j in range(fixed_xy.shape[1]):
            u = fixed_xy[i, j, 0]
            v = fixed_xy[i, j, 1]
            if u > -2 and u < w + 1 and v > -2 and v < h + 1:
                umin = min(umin, u)
                umax = max(umax, u)
                vmin = min(vmin, v)
                vmax = max(vmax, v)
    return umin, vmin, umax, vmax


def _raw_box(fixed_xy: np.ndarray, size: tuple[int, int], margin: int):
    """Raw rectangle (x0, y0, x1, y1) that a window of fixed-point maps reads."""
    w, h = size
    umin, vmin, umax, vmax = _map_extent(fixed_xy, int(w), int(h))
    if umax < umin:
        return None
    # bilinear sampling reads (floor u, floor u + 1)
    x0 = max(int(umin) - margin, 0) & ~1
    y0 = max(int(vmin) - margin, 0) & ~1
    x1 = min(int(umax) + 2 + margin, w)
    y1 = min(int(vmax) + 2 + margin, h)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return x0, y0, x1, y1


def pair_window(pair: RectifiedPair, centres, radii, method: str = "sgbm",
                block: int = 5, depth_range_mm: tuple[float, float] = (250.0, 1000.0),
                max_fraction: float = 0.8, margin_px: int = DEMOSAIC_MARGIN,
                row_step: int = 1, keep_behind: bool = True
                ) -> PairWindow | None:
    """The window and disparity band of one pair where spheres can be seen.

    Parameters
    ----------
    pair : RectifiedPair
    centres : array_like, shape (M, 3)
        Sphere centres, world frame (mm).
    radii : array_like, shape (M,) or scalar
        Their radii (mm).
    method : {'sgbm', 'ncc'}
        The matcher: SGBM searches multiples of 16 disparities.
    block : int
        The matcher's window side (pixels): its half is added around the
        region.
    depth_range_mm : (float, float)
        The depths the whole image searches (mm): the band runs from the
        region's nearest depth (not nearer than ``near``) to ``far``.
    max_fraction : float
        When the window would cover more than this fraction of the rectified
        image, None is returned (the whole image is as cheap).
    margin_px : int
        Raw pixels kept around what the maps read (demosaicing).
    row_step : int
        Reconstruct every ``row_step``-th row (:attr:`PairWindow.row_step`).
    keep_behind : bool
        False: the points behind the spheres' farthest depth are not kept
        (:attr:`PairWindow.min_disp_kept`; most of a window's points are the
        background behind the hand, which the tracker's distance filter
        would drop).

    Returns
    -------
    PairWindow or None
        None when a sphere reaches behind the rectified camera, or when the
        spheres are out of view, or cover most of the image.
    """
    C = np.asarray(centres, dtype=float).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radii, dtype=float), (len(C),))
    if len(C) == 0:
        return None
    cam = pair.cam_left
    X = (C @ cam.R.T + cam.T) @ pair.R1.T  # rectified left frame
    z = X[:, 2]
    if not np.all(z - r > 1.0):
        return None
    K = pair.K
    W, H = pair.size
    xa, xb = _extent(X[:, 0], z, r, K[0, 0], K[0, 2])
    ya, yb = _extent(X[:, 1], z, r, K[1, 1], K[1, 2])
    half = int(block) // 2 + 1
    x0 = max(int(np.floor(xa)) - half, 0)
    x1 = min(int(np.ceil(xb)) + half + 1, W)
    y0 = max(int(np.floor(ya)) - half, 0)
    y1 = min(int(np.ceil(yb)) + half + 1, H)
    if x1 - x0 < 2 * half + 2 or y1 - y0 < 2 * half + 2:
        return None  # out of view
    fb = pair.focal_px * pair.baseline_mm
    near, far = (float(v) for v in depth_range_mm)
    if float(np.min(z - r)) > far:
        return None  # beyond the depths searched: as the whole image would see it
    d_lo = fb / far
    d_hi = fb / max(float(np.min(z - r)), near)
    lo = max(int(np.floor(d_lo)) - 1, 0)
    num = int(np.ceil(d_hi)) + 2 - lo
    if method == "sgbm":
        num = -(-num // 16) * 16
    # every covered left pixel x matches x - d, d <= lo + num - 1: keep those right
    # pixels inside the crop, i.e. the left crop starts num (+ the block) columns earlier
    keep_x0 = x0
    x0 = max(x0 - num - half, 0)
    if (x1 - x0) * (y1 - y0) > max_fraction * W * H:
        return None
    st = int(row_step)  # only the rows the window resamples
    raw_l = _raw_box(pair.fixed_left[0][y0:y1:st, x0:x1], cam.image_size, margin_px)
    xr0, xr1 = max(x0 - lo, 0), max(x1 - lo, 1)
    raw_r = _raw_box(pair.fixed_right[0][y0:y1:st, xr0:xr1], pair.cam_right.image_size,
                     margin_px)
    if raw_l is None or raw_r is None:
        return None
    behind = 0.0 if keep_behind else fb / float(np.max(z + r)) - 1.0
    return PairWindow(rect=(x0, y0, x1, y1), shift=lo, num_disp=num, keep_x0=keep_x0,
                      raw_left=raw_l, raw_right=raw_r, row_step=int(row_step),
                      min_disp_kept=max(behind, 0.0))


def whole_window(pair: RectifiedPair, method: str = "sgbm",
                 depth_range_mm: tuple[float, float] = (250.0, 1000.0),
                 row_step: int = 1) -> PairWindow:
    """The whole rectified pair as a window: every column kept, the whole depth range.

    The window path on the whole images (:func:`handtrack.stereo.pipeline.pair_to_cloud`
    with it as ``roi``), for its ``row_step``: the tracking-driven loop's whole views
    (the first frame, a lost hand) matched on the region's rows only.
    """
    W, H = pair.size
    fb = pair.focal_px * pair.baseline_mm
    near, far = (float(v) for v in depth_range_mm)
    if not 0 < near < far:
        raise ValueError(f"depth range must be 0 < near < far, got {depth_range_mm}")
    lo = max(int(np.floor(fb / far)) - 1, 0)
    num = int(np.ceil(fb / near)) + 2 - lo
    if method == "sgbm":
        num = -(-num // 16) * 16
    wl, hl = pair.cam_left.image_size
    wr, hr = pair.cam_right.image_size
    return PairWindow(rect=(0, 0, W, H), shift=lo, num_disp=num, keep_x0=0,
                      raw_left=(0, 0, wl, hl), raw_right=(0, 0, wr, hr),
                      row_step=int(row_step))


def sgbm_pad(window: PairWindow, runup: int = SGBM_RUNUP) -> int:
    """Columns of padding SGBM needs left of a window's crops.

    OpenCV matches no column before ``num_disp``; padded by the returned
    count, it matches ``runup`` columns before the window's first kept one
    (every column of a window at the image's left edge, whose kept columns
    start before ``num_disp``).
    """
    kept = window.keep_x0 - window.rect[0]
    return max(int(runup) + window.num_disp - kept, 0)


def crop_raw(raw: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """The crop ``box = (x0, y0, x1, y1)`` of an image (a view)."""
    x0, y0, x1, y1 = box
    return raw[y0:y1, x0:x1]


def crop_maps(fixed: tuple, rect: tuple[int, int, int, int], raw_box: tuple[int, int, int, int],
              row_step: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A window of fixed-point rectification maps, in a raw crop's coordinates.

    Parameters
    ----------
    fixed : (ndarray (H, W, 2) int16, ndarray (H, W) uint16)
        The full maps (:attr:`RectifiedPair.fixed_left`); their integer part
        moves by the crop's offset, the interpolation weights stay, so
        remapping the crop gives exactly the full image's values.
    rect : (x0, y0, x1, y1)
        The rectified window; columns left of 0 (a right window) are filled
        by the leftmost column's map.
    raw_box : (x0, y0, x1, y1)
        The raw crop.
    row_step : int
        Every ``row_step``-th row of the window (from its first).

    Returns
    -------
    xy : ndarray, shape (h, w, 2), int16
    frac : ndarray, shape (h, w), uint16
    """
    x0, y0, x1, y1 = rect
    return _crop_maps(fixed[0], fixed[1], int(x0), int(y0), int(x1), int(y1), int(row_step),
                      int(raw_box[0]), int(raw_box[1]))


@njit(cache=True, nogil=True)
def _crop_maps(xy_full, frac_full, x0, y0, x1, y1, step, bx, by):
    """:func:`crop_maps`' work: one pass over the window (0.05 ms where NumPy's
    slicing, shifting, clipping and padding took 0.9 for a 450 x 175 window)."""
    rows = (y1 - y0 + step - 1) // step
    w = x1 - x0
    xy = np.empty((rows, w, 2), np.int16)
    frac = np.empty((rows, w), np.uint16)
    a = max(x0, 0)
    for i in range(rows):
        y = y0 + i * step
        for j in range(w):
            x = max(x0 + j, a)   # left of column 0: the first column's map
            u = np.int32(xy_full[y, x, 0]) - bx
            v = np.int32(xy_full[y, x, 1]) - by
            xy[i, j, 0] = min(max(u, -32768), 32767)
            xy[i, j, 1] = min(max(v, -32768), 32767)
            frac[i, j] = frac_full[y, x]
    return xy, frac
