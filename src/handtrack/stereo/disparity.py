"""Disparity maps of rectified grey image pairs (report 2.1, refs [5, 11, 12]).

The report's method is correlation-based stereo in the manner of Faugeras et
al. [5]: each left pixel's window is compared with the right windows along
the same row by normalised cross-correlation (NCC), the best match is refined
to sub-pixel precision with a parabola through the NCC curve, and matches are
validated: untextured windows (low grey variance), ambiguous matches (a second
NCC peak almost as good as the best) and matches that fail the left-right
consistency check (the right pixel's own best match does not point back) are
rejected.

:func:`disparity_ncc` is that method, in numba. Window sums use running
(box-filter) sums, so the cost per pixel and disparity does not depend on the
window size; disparities are scanned in the inner loop of each row and the
NCC curve is followed as it streams by, so no cost volume is stored; bands of
rows are matched in parallel threads (the kernels release the GIL).
:func:`disparity_sgbm` wraps OpenCV's semi-global matcher with the same
conventions. Both return float32 disparities with NaN where nothing was kept;
the disparity ``d`` of left pixel ``(x, y)`` matches right pixel
``(x - d, y)``.
"""

from __future__ import annotations

import os
import threading

import cv2
import numpy as np
from numba import njit

__all__ = ["disparity_ncc", "disparity_sgbm", "compute_disparity", "remove_speckles",
           "METHODS"]

METHODS = ("ncc", "sgbm")

_INVALID = np.float32(-2.0)  # below any NCC value
_NO_MATCH = np.int32(-(2 ** 31) + 1)  # no disparity (disparities may be negative)


@njit(cache=True, fastmath=True, nogil=True)
def _window_stats(img, r):
    """Window sum and 1/sqrt(n * sum(x^2) - sum(x)^2) of every (2r+1)^2 window.

    Exact integer sums (int64); rows/columns within ``r`` of the border get 0.
    """
    h, w = img.shape
    s = np.zeros((h, w), np.float64)
    inv = np.zeros((h, w), np.float64)
    n = (2 * r + 1) * (2 * r + 1)
    cs = np.zeros(w, np.int64)
    cs2 = np.zeros(w, np.int64)
    if h < 2 * r + 1:
        return s, inv
    for yy in range(2 * r + 1):  # column sums over rows y - r .. y + r, for y = r
        for x in range(w):
            v = np.int64(img[yy, x])
            cs[x] += v
            cs2[x] += v * v
    for y in range(r, h - r):
        a = np.int64(0)
        a2 = np.int64(0)
        for x in range(2 * r + 1):
            a += cs[x]
            a2 += cs2[x]
        for x in range(r, w - r):
            if x > r:
                a += cs[x + r] - cs[x - r - 1]
                a2 += cs2[x + r] - cs2[x - r - 1]
            s[y, x] = a
            var = np.float64(n * a2 - a * a)
            inv[y, x] = 1.0 / np.sqrt(var) if var > 0.0 else 0.0
        if y + r + 1 < h:  # slide the column sums down one row, for y + 1
            for x in range(w):
                v = np.int64(img[y + r + 1, x])
                u = np.int64(img[y - r, x])
                cs[x] += v - u
                cs2[x] += v * v - u * u
    return s, inv


@njit(cache=True, fastmath=True, nogil=True)
def _ncc_rows(L, R, SL, IL, SR, IR, y0, y1, min_disp, num_disp, r, max_inv, min_ncc,
              peak_ratio, lr_tol, out):
    """NCC matching of rows y0 .. y1 - 1 (all with r <= y < h - r) into ``out``.

    The loops over x are branch-free so that they vectorise: for each row the
    disparities stream by, and each pixel keeps the two best peaks of its NCC
    curve (with the best one's neighbours, for the parabola).
    """
    h, w = L.shape
    n = (2 * r + 1) * (2 * r + 1)
    D = num_disp
    inv = _INVALID
    cs = np.zeros((D, w), np.int32)  # column sums of L * R_shifted, per disparity
    hs = np.zeros(w, np.int32)
    crow = np.empty(w, np.float32)
    best = np.empty(w, np.float32)
    best_d = np.empty(w, np.int32)
    left_n = np.empty(w, np.float32)   # NCC at best_d - 1
    right_n = np.empty(w, np.float32)  # NCC at best_d + 1
    second = np.empty(w, np.float32)
    prev1 = np.empty(w, np.float32)
    prev2 = np.empty(w, np.float32)
    rbest = np.empty(w, np.float32)
    rbest_d = np.empty(w, np.int32)
    # all inner loops run over zero-based slices: numba's negative-index
    # handling would otherwise stop LLVM from vectorising them
    for k in range(D):  # column sums for the first row
        d = min_disp + k
        lo = max(d, 0)
        hi = min(w, w + d)
        if hi <= lo:
            continue
        csk = cs[k, lo:hi]
        for yy in range(y0 - r, y0 + r + 1):
            la = L[yy, lo:hi]
            ra = R[yy, lo - d:hi - d]
            for i in range(hi - lo):
                csk[i] += np.int32(la[i]) * np.int32(ra[i])
    wi = w - 2 * r  # pixels with a full left window: x = r + i
    for y in range(y0, y1):
        if y > y0:  # slide the column sums: add row y + r, drop row y - r - 1
            ya = y + r
            yb = y - r - 1
            for k in range(D):
                d = min_disp + k
                lo = max(d, 0)
                hi = min(w, w + d)
                if hi <= lo:
                    continue
                csk = cs[k, lo:hi]
                la = L[ya, lo:hi]
                ra = R[ya, lo - d:hi - d]
                lb = L[yb, lo:hi]
                rb_ = R[yb, lo - d:hi - d]
                for i in range(hi - lo):
                    csk[i] += (np.int32(la[i]) * np.int32(ra[i])
                               - np.int32(lb[i]) * np.int32(rb_[i]))
        for i in range(w):
            best[i] = inv
            best_d[i] = -1
            left_n[i] = inv
            right_n[i] = inv
            second[i] = inv
            prev1[i] = inv
            prev2[i] = inv
            rbest[i] = inv
            rbest_d[i] = _NO_MATCH
        SLy = SL[y]
        ILy = IL[y]
        SRy = SR[y]
        IRy = IR[y]
        for k in range(D + 1):
            d = min_disp + k
            for i in range(w):
                crow[i] = inv
            # valid left x for this d: x - r >= max(d, 0), x + r < min(w, w + d)
            xlo = r + max(d, 0)
            xhi = w - r + min(d, 0)  # exclusive
            m = xhi - xlo
            if k < D and m > 0:
                csk = cs[k]
                for i in range(m):
                    hs[i] = 0
                for j in range(2 * r + 1):
                    src = csk[xlo - r + j:xlo - r + j + m]
                    for i in range(m):
                        hs[i] += src[i]
                sl = SLy[xlo:xhi]
                il = ILy[xlo:xhi]
                sr = SRy[xlo - d:xhi - d]
                ir = IRy[xlo - d:xhi - d]
                cr = crow[xlo:xhi]
                for i in range(m):
                    num = n * np.float64(hs[i]) - sl[i] * sr[i]
                    cr[i] = np.float32(num * (il[i] * ir[i]))
                rb = rbest[xlo - d:xhi - d]  # best match of each right pixel
                rd = rbest_d[xlo - d:xhi - d]
                for i in range(m):
                    c = cr[i]
                    mm = c > rb[i]
                    rb[i] = max(c, rb[i])
                    rd[i] = d if mm else rd[i]
            cr = crow[r:w - r]
            bs = best[r:w - r]
            bd = best_d[r:w - r]
            ln = left_n[r:w - r]
            rn = right_n[r:w - r]
            sc = second[r:w - r]
            q1 = prev1[r:w - r]
            q2 = prev2[r:w - r]
            for i in range(wi):
                c = cr[i]
                p1 = q1[i]
                p2 = q2[i]
                # is p1, at d - 1, a peak of the NCC curve?
                pv = p1 if (p1 > p2 and p1 >= c) else inv
                b = bs[i]
                nb = pv > b
                ns = pv > sc[i]
                sc[i] = b if nb else (pv if ns else sc[i])
                bs[i] = pv if nb else b
                bd[i] = (d - 1) if nb else bd[i]
                ln[i] = p2 if nb else ln[i]
                rn[i] = c if nb else rn[i]
                q2[i] = p1
                q1[i] = c
        for x in range(w):
            res = np.nan
            b = best[x]
            cm = left_n[x]
            cp = right_n[x]
            edge = cm < -1.5 or cp < -1.5
            if (not edge) and IL[y, x] > 0.0 and IL[y, x] <= max_inv and b >= min_ncc:
                ok = True
                s2 = second[x]
                if s2 > -1.5 and s2 > peak_ratio * b:
                    ok = False
                if ok and lr_tol >= 0:
                    xr = x - best_d[x]
                    if xr < 0 or xr >= w or rbest_d[xr] == _NO_MATCH:
                        ok = False
                    elif abs(rbest_d[xr] - best_d[x]) > lr_tol:
                        ok = False
                if ok:
                    res = best_d[x] + 0.5 * (cm - cp) / (cm - 2.0 * b + cp)
            out[y, x] = res


def _ncc_threaded(L, R, min_disp, num_disp, r, max_inv, min_ncc, peak_ratio, lr_tol,
                  threads):
    """Run the row matcher on ``threads`` bands of rows, each in its own thread.

    The numba kernels release the GIL. Plain threads that end with the call,
    rather than numba's parallel loops, whose OpenMP workers keep spinning
    after a loop and slow whatever runs next on a small machine.
    """
    h, w = L.shape
    out = np.full((h, w), np.nan, np.float32)
    ylo, yhi = r, h - r
    if yhi <= ylo:
        return out
    stats = [None, None]

    def stat(i, img):
        stats[i] = _window_stats(img, r)

    if threads > 1:
        ts = [threading.Thread(target=stat, args=(i, img)) for i, img in enumerate((L, R))]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    else:
        stat(0, L)
        stat(1, R)
    (SL, IL), (SR, IR) = stats
    bands = np.linspace(ylo, yhi, max(1, min(threads, yhi - ylo)) + 1).round().astype(int)

    def band(y0, y1):
        _ncc_rows(L, R, SL, IL, SR, IR, int(y0), int(y1), min_disp, num_disp, r, max_inv,
                  min_ncc, peak_ratio, lr_tol, out)

    if len(bands) > 2:
        ts = [threading.Thread(target=band, args=(bands[i], bands[i + 1]))
              for i in range(len(bands) - 1)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    else:
        band(ylo, yhi)
    return out


def _as_grey_u8(img: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] == 3:
        a = cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2GRAY)
    if a.ndim != 2:
        raise ValueError(f"{name}: expected a grey (H, W) image, got shape {a.shape}")
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(a)


def remove_speckles(disp: np.ndarray, max_size: int = 100, max_diff: float = 1.0) -> np.ndarray:
    """Reject small isolated blobs of disparity (in place on a copy).

    A blob is a 4-connected set of kept pixels whose neighbours differ by at
    most ``max_diff`` pixels; blobs of at most ``max_size`` pixels become NaN.
    """
    out = np.array(disp, dtype=np.float32, copy=True)
    if max_size <= 0:
        return out
    valid = np.isfinite(out)
    fixed = np.where(valid, np.rint(out * 16.0), -32768).astype(np.int16)
    cv2.filterSpeckles(fixed, -32768, int(max_size), float(max_diff) * 16.0)
    out[fixed == -32768] = np.nan
    return out


def disparity_ncc(left_grey: np.ndarray, right_grey: np.ndarray, min_disp: int = 0,
                  num_disp: int = 64, window: int = 9, min_std: float = 2.0,
                  min_ncc: float = 0.5, peak_ratio: float = 0.95, lr_tol: int = 1,
                  speckle_size: int = 100, speckle_diff: float = 1.0,
                  threads: int | None = None) -> np.ndarray:
    """Disparity by normalised cross-correlation with validation (the report's method).

    Parameters
    ----------
    left_grey, right_grey : ndarray, shape (H, W)
        Rectified grey images (uint8; other dtypes are rounded to 0..255,
        RGB is converted to grey).
    min_disp : int
        Smallest disparity searched (pixels; may be negative).
    num_disp : int
        Number of disparities searched: ``min_disp .. min_disp + num_disp - 1``.
    window : int
        Odd side of the square correlation window (pixels).
    min_std : float
        Left windows whose grey standard deviation is below this (grey levels)
        are untextured and rejected.
    min_ncc : float
        Smallest correlation kept, in [-1, 1].
    peak_ratio : float
        Ambiguity test on the two best NCC peaks ``b >= s``: a match is kept
        only if ``s <= peak_ratio * b`` (1 disables the test; smaller is
        stricter). Peaks are local maxima of the NCC curve, so the best
        match's own shoulders never count as the second peak.
    lr_tol : int
        Left-right consistency: the best match of the matched right pixel must
        be within this many pixels of the left match (-1 disables the check).
    speckle_size, speckle_diff : int, float
        After matching, connected blobs of at most ``speckle_size`` pixels
        (disparity steps <= ``speckle_diff`` inside a blob) are rejected as
        isolated mismatches (0 disables).
    threads : int, optional
        Threads (bands of rows matched at once); default the number of CPUs.

    Returns
    -------
    ndarray, shape (H, W), float32
        Sub-pixel disparity (pixels), NaN where rejected (and within
        ``window // 2`` of the border). Matches at the ends of the searched
        range are rejected (the true disparity may lie outside it).
    """
    L = _as_grey_u8(left_grey, "left_grey")
    R = _as_grey_u8(right_grey, "right_grey")
    if L.shape != R.shape:
        raise ValueError(f"image shapes differ: {L.shape} and {R.shape}")
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd integer, got {window}")
    if num_disp < 3:
        raise ValueError(f"num_disp must be at least 3, got {num_disp}")
    r = window // 2
    n = window * window
    # IL = 1 / (n * std): std >= min_std <=> IL <= max_inv
    max_inv = 1.0 / (n * max(float(min_std), 1e-6))
    # keep the int32 column sums exact
    if window * 255 * 255 >= 2 ** 31:
        raise ValueError("window too large")
    nt = (os.cpu_count() or 1) if threads is None else max(1, int(threads))
    disp = _ncc_threaded(L, R, int(min_disp), int(num_disp), r, max_inv, float(min_ncc),
                         float(peak_ratio), int(lr_tol), nt)
    if speckle_size > 0:
        disp = remove_speckles(disp, speckle_size, speckle_diff)
    return disp


def disparity_sgbm(left_grey: np.ndarray, right_grey: np.ndarray, min_disp: int = 0,
                   num_disp: int = 64, window: int = 5, uniqueness_pct: int = 10,
                   lr_tol: int = 1, speckle_size: int = 100, speckle_diff: float = 1.0,
                   min_std: float = 0.0, mode: str = "sgbm", pad: bool | int = True
                   ) -> np.ndarray:
    """Disparity by OpenCV's semi-global block matching (second backend).

    Parameters
    ----------
    left_grey, right_grey : ndarray, shape (H, W)
        Rectified grey images (uint8 after rounding; RGB converted to grey).
    min_disp, num_disp : int
        Searched range, as :func:`disparity_ncc`; ``num_disp`` is rounded up
        to a multiple of 16 (OpenCV's requirement).
    window : int
        Odd block size (pixels).
    uniqueness_pct : int
        OpenCV's uniquenessRatio (percent margin of the best cost).
    lr_tol : int
        OpenCV's disp12MaxDiff (-1 disables the left-right check).
    speckle_size, speckle_diff : int, float
        Speckle filter as in :func:`disparity_ncc`.
    min_std : float
        As in :func:`disparity_ncc`: left windows (``window`` wide) whose grey
        standard deviation is below this are rejected (SGBM itself fills
        untextured areas from their surroundings); 0 (the default) keeps them.
    mode : {'sgbm', '3way', 'hh'}
        OpenCV's 5-direction, 3-way (faster) or 8-direction mode.
    pad : bool or int
        Pad the images on the left so that OpenCV matches their first
        ``min_disp + num_disp`` columns too (it leaves them without a
        disparity). An int pads that many columns (a window of
        :mod:`handtrack.stereo.roi`, whose first columns serve the search
        only: a few columns before them start the matcher's paths), False
        none.

    Returns
    -------
    ndarray, shape (H, W), float32
        Disparity (1/16 pixel steps), NaN where rejected.
    """
    L = _as_grey_u8(left_grey, "left_grey")
    R = _as_grey_u8(right_grey, "right_grey")
    if L.shape != R.shape:
        raise ValueError(f"image shapes differ: {L.shape} and {R.shape}")
    nd = int(np.ceil(num_disp / 16.0)) * 16
    modes = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
             "hh": cv2.STEREO_SGBM_MODE_HH}
    if mode not in modes:
        raise ValueError(f"mode must be one of {sorted(modes)}, got {mode!r}")
    matcher = cv2.StereoSGBM_create(
        minDisparity=int(min_disp), numDisparities=nd, blockSize=int(window),
        P1=8 * window * window, P2=32 * window * window, disp12MaxDiff=int(lr_tol),
        uniquenessRatio=int(uniqueness_pct), speckleWindowSize=int(speckle_size),
        speckleRange=max(1, int(round(speckle_diff * 16))), mode=modes[mode])
    # OpenCV leaves the first min_disp + num_disp columns of the left image
    # without a disparity; pad both images so that those columns are matched
    # too (a verging rig puts most of the scene near the left edge of the
    # rectified left image at large disparities).
    if pad is True:
        pad = max(int(min_disp) + nd, 0)
    pad = max(int(pad), 0)
    if pad:
        L = cv2.copyMakeBorder(L, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        R = cv2.copyMakeBorder(R, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
    raw = matcher.compute(L, R)[:, pad:]
    L = L[:, pad:]
    disp = raw.astype(np.float32) / 16.0
    disp[raw < (int(min_disp) * 16)] = np.nan
    # a match outside the right image (x - d < 0) is the padding's, not the scene's
    cols = np.arange(disp.shape[1], dtype=np.float32)[None, :]
    disp[disp > cols] = np.nan
    if min_std > 0:
        disp[_window_std(L, int(window)) < min_std] = np.nan
    return disp


def _window_std(img: np.ndarray, window: int) -> np.ndarray:
    """Grey standard deviation of each ``window`` x ``window`` window."""
    f = img.astype(np.float32)
    k = (int(window), int(window))
    m = cv2.boxFilter(f, -1, k, borderType=cv2.BORDER_REFLECT)
    m2 = cv2.boxFilter(f * f, -1, k, borderType=cv2.BORDER_REFLECT)
    return np.sqrt(np.maximum(m2 - m * m, 0.0))


def compute_disparity(left_grey: np.ndarray, right_grey: np.ndarray, min_disp: int = 0,
                      num_disp: int = 64, method: str = "ncc", **kwargs) -> np.ndarray:
    """Disparity with the named backend (``'ncc'`` or ``'sgbm'``).

    Extra keyword arguments go to :func:`disparity_ncc` or
    :func:`disparity_sgbm`.
    """
    if method == "ncc":
        return disparity_ncc(left_grey, right_grey, min_disp, num_disp, **kwargs)
    if method == "sgbm":
        return disparity_sgbm(left_grey, right_grey, min_disp, num_disp, **kwargs)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")
