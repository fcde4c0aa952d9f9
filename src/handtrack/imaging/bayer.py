"""Colour reconstruction from a raw Bayer mosaic (report section 2.2).

The report reconstructs the missing green values with an *anisotropic* filter
instead of the linear interpolation of the 8-neighbourhood, whose green
channel shows a saw pattern along strong horizontal and vertical edges. At a
red or blue site P the four green neighbours P1..P4 are the 4-neighbours of P
(up, right, down, left): a square of side sqrt(2) rotated by 45 degrees. Their
finite differences give the gradient, and so the direction of the isolevel
line (-dy, dx) through P; that line cuts the square's boundary at P' and P'',
each the barycentric mean of its edge's two end points, and the value at P is
the barycentric mean of P' and P'' (report Fig. 7). With P at the centre of
the square the two cuts are symmetric and the construction reduces to

    G(P) = wh (G_left + G_right) / 2 + wv (G_up + G_down) / 2,
    wh = |gy| / (|gx| + |gy|),  wv = |gx| / (|gx| + |gy|),

with ``gx = G_right - G_left`` and ``gy = G_down - G_up``: along a horizontal
edge (large ``gy``) only the horizontal neighbours are averaged. Because the
construction works for P anywhere in the square, it also gives the green
value at real-valued coordinates, which is what the report uses it for: the
undistortion and rectification maps sample the raw mosaic directly
(:func:`sample_bayer`, :func:`remap_bayer`).

Methods (``demosaic(..., method=...)``):

``"anisotropic"``
    The report's green, as above. Red and blue: bilinear interpolation of the
    colour differences R - G and B - G (measured on the 24 Kodak images:
    33.5 dB against 30.3 dB for bilinear, see ``benchmarks/bench_bayer.py``).
``"anisotropic_plain"``
    The report's exact filter: its green, and red and blue interpolated
    linearly from their own 8-neighbourhood, which is all the report says of
    them (30.35 dB: the green alone barely helps while red and blue stay
    bilinear).
``"anisotropic_hq"``
    A variant of the isolevel-line blend of the horizontal and vertical means,
    with two changes: each mean is corrected by the second difference of the
    site's own colour (Hamilton-Adams: ``(G_left + G_right) / 2 + (2 C -
    C_left2 - C_right2) / 4``), and the gradient magnitudes add that second
    difference, are summed over the site and its four diagonal neighbours
    (weight 1/4) and enter squared (``wh ~ dV**2``). Red and blue as in
    ``"anisotropic"``. 38.6 dB on Kodak, above OpenCV's VNG (35.3 dB), at the
    speed of VNG.
``"bilinear"``
    Each colour linearly interpolated from its own neighbours (our own;
    identical to OpenCV's bilinear away from the border).
``"opencv_bilinear"``, ``"opencv_vng"``, ``"opencv_ea"``
    OpenCV's ``cvtColor`` conversions (8-bit only). No sub-pixel sampling.

Sub-pixel sampling (:func:`sample_bayer`, :func:`remap_bayer`) computes, at
the point itself:

* green. ``"anisotropic"`` and ``"anisotropic_plain"``: the report's
  construction for P anywhere in the square of four *measured* greens, that
  is the diamond ``|dx| + |dy| <= 1`` around the nearest (L1) red/blue site,
  its corners P1 = left, P2 = up, P3 = down, P4 = right; near a corner the
  line may cut two adjacent edges, as in Fig. 7. ``"anisotropic_hq"``: the
  same construction in the axis-aligned square of the four pixels around the
  point (two measured greens, two estimated as in :func:`demosaic`).
  ``"bilinear"``: bilinear in that square.
* red and blue: bilinear interpolation over the red (blue) sites of R - G
  (B - G), added to the green (or of R and B for the methods without colour
  differences).

At pixel centres this is exactly :func:`demosaic` (to float rounding), and
every step reproduces an affine colour ramp exactly.
The image border is handled by mirroring the mosaic about its edge pixels
(reflect-101), which keeps the colour of every mirrored site.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from handtrack.camera.camera import BAYER_PATTERNS
from handtrack.errors import InputError
from handtrack.imaging.sampling import clamp_coordinate

__all__ = [
    "BAYER_PATTERNS",
    "METHODS",
    "SAMPLING_METHODS",
    "DEFAULT_METHOD",
    "cfa",
    "mosaic",
    "demosaic",
    "sample_bayer",
    "remap_bayer",
    "opencv_code",
]

#: Methods implemented here (numba); these also sample at sub-pixel points.
SAMPLING_METHODS = ("anisotropic", "anisotropic_hq", "anisotropic_plain", "bilinear")
#: Every method :func:`demosaic` accepts.
METHODS = SAMPLING_METHODS + ("opencv_bilinear", "opencv_vng", "opencv_ea")
#: The method the pipeline uses: the best reconstruction measured (38.6 dB on
#: Kodak against 33.5 for the report's filter and 35.3 for OpenCV's VNG) at
#: about 130 Mpix/s on one core, i.e. 2.3 ms for a 640x480 image: a stereo
#: pair on 2 cores costs about 7 % of the 33 ms frame (bench_bayer.py).
DEFAULT_METHOD = "anisotropic_hq"

# (green mode, colour-difference red/blue) of each numba method.
_MODES = {
    "bilinear": (0, False),
    "anisotropic_plain": (1, False),
    "anisotropic": (1, True),
    "anisotropic_hq": (2, True),
}
# OpenCV's Bayer codes are named after the second row's second and third
# pixels, so they read shifted: our RGGB is OpenCV's "BG" (checked by test).
_OPENCV_NAME = {"RGGB": "BG", "BGGR": "RG", "GRBG": "GB", "GBRG": "GR"}
_OPENCV_SUFFIX = {"opencv_bilinear": "", "opencv_vng": "_VNG", "opencv_ea": "_EA"}

_PAD = 6  # mirror margin; even, so the colour of each padded site is kept
_EPS = 1e-3  # regularises the anisotropic weights (raw units, 0..255)


# --------------------------------------------------------------------------
# Pattern helpers
# --------------------------------------------------------------------------
def _check_pattern(pattern) -> str:
    if not isinstance(pattern, str) or pattern.upper() not in BAYER_PATTERNS:
        raise InputError(
            f"unknown Bayer pattern {pattern!r}; expected one of {', '.join(BAYER_PATTERNS)}",
            field="bayer",
        )
    return pattern.upper()


def _red_offset(pattern: str) -> tuple[int, int]:
    """(row, column) of the red site in the top-left 2x2 block."""
    i = _check_pattern(pattern).index("R")
    return i // 2, i % 2


def cfa(shape, pattern="RGGB") -> np.ndarray:
    """The colour of every site of a mosaic.

    Parameters
    ----------
    shape : tuple of int
        ``(H, W)``.
    pattern : str
        One of :data:`BAYER_PATTERNS`: the colours of the top-left 2x2 block,
        row by row.

    Returns
    -------
    ndarray, shape (H, W), uint8
        0 for red, 1 for green, 2 for blue.
    """
    p = _check_pattern(pattern)
    h, w = int(shape[0]), int(shape[1])
    block = np.array([["RGB".index(c) for c in p[:2]], ["RGB".index(c) for c in p[2:]]],
                     dtype=np.uint8)
    return np.tile(block, ((h + 1) // 2, (w + 1) // 2))[:h, :w]


def opencv_code(pattern="RGGB", method="opencv_bilinear") -> int:
    """The ``cv2.COLOR_Bayer*2RGB*`` code converting our ``pattern`` to RGB."""
    import cv2

    p = _check_pattern(pattern)
    if method not in _OPENCV_SUFFIX:
        raise ValueError(f"not an OpenCV method: {method!r}")
    return getattr(cv2, f"COLOR_Bayer{_OPENCV_NAME[p]}2RGB{_OPENCV_SUFFIX[method]}")


def mosaic(rgb, pattern="RGGB") -> np.ndarray:
    """The raw Bayer mosaic a sensor with ``pattern`` would record of ``rgb``.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8 or float
        RGB image.
    pattern : str
        One of :data:`BAYER_PATTERNS`: the colours of the top-left 2x2 block,
        row by row.

    Returns
    -------
    ndarray, shape (H, W), the dtype of ``rgb``
        At each site the one colour its filter lets through.
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"rgb must have shape (H, W, 3), got {img.shape}")
    p = _check_pattern(pattern)
    out = np.empty(img.shape[:2], dtype=img.dtype)
    for k, colour in enumerate(p):
        i, j = divmod(k, 2)
        out[i::2, j::2] = img[i::2, j::2, "RGB".index(colour)]
    return out


# --------------------------------------------------------------------------
# numba kernels. P is the mosaic padded by _PAD (float32); coordinates are in
# the padded frame, whose CFA equals the original one since _PAD is even.
# G is the green plane: the raw value at green sites and the method's
# estimate at red/blue sites, shared by demosaic and the sub-pixel samplers
# so that both give the same numbers at the pixel centres.
# --------------------------------------------------------------------------
@njit(cache=True, nogil=True, inline="always")
def _is_green(y, x, ry, rx):
    return ((y - ry + x - rx) & 1) == 1


@njit(cache=True, nogil=True, inline="always")
def _reflect(i, n):
    """Index i mirrored into 0..n-1 about the edge pixels (reflect-101)."""
    while i < 0 or i >= n:
        if i < 0:
            i = -i
        if i >= n:
            i = 2 * (n - 1) - i
    return i


@njit(cache=True, nogil=True)
def _pad_mosaic(raw):
    """The mosaic as float32, mirrored by _PAD pixels on each side."""
    h, w = raw.shape
    P = np.empty((h + 2 * _PAD, w + 2 * _PAD), dtype=np.float32)
    for yp in range(h + 2 * _PAD):
        y = _reflect(yp - _PAD, h)
        for xp in range(_PAD):
            P[yp, xp] = raw[y, _reflect(xp - _PAD, w)]
        for x in range(w):
            P[yp, x + _PAD] = raw[y, x]
        for xp in range(w + _PAD, w + 2 * _PAD):
            P[yp, xp] = raw[y, _reflect(xp - _PAD, w)]
    return P


@njit(cache=True, nogil=True, inline="always")
def _grad_row(P, ry, rx, y, x_lo, x_hi, dh, dv):
    """Horizontal and vertical gradient magnitudes (first difference of green
    plus second difference of the site's own colour) at the red/blue sites of
    row y, columns x_lo .. x_hi - 1 (``anisotropic_hq``)."""
    two = np.float32(2.0)
    for x in range(x_lo + ((y - ry + x_lo - rx) & 1), x_hi, 2):
        c2 = two * P[y, x]
        dh[x] = abs(P[y, x - 1] - P[y, x + 1]) + abs(c2 - P[y, x - 2] - P[y, x + 2])
        dv[x] = abs(P[y - 1, x] - P[y + 1, x]) + abs(c2 - P[y - 2, x] - P[y + 2, x])


@njit(cache=True, nogil=True, inline="always")
def _green_row(P, ry, rx, gmode, y, lo, x_hi, DH, DV, g):
    """Green of row y, columns lo .. x_hi - 1, into ``g`` (a row).

    For ``anisotropic_hq`` DH and DV hold the gradient magnitudes of rows
    y-1, y, y+1 in slots r % 3 (filled by the caller with :func:`_grad_row`).
    """
    half = np.float32(0.5)
    quarter = np.float32(0.25)
    xc = lo + ((y - ry + lo - rx) & 1)  # first red/blue site of the row
    xg = lo + 1 - ((y - ry + lo - rx) & 1)  # first green site
    for x in range(xg, x_hi, 2):
        g[x] = P[y, x]
    if gmode == 1:
        # the report: isolevel line through the centre of the square of the
        # 4 green neighbours (see the module doc for the reduction)
        for x in range(xc, x_hi, 2):
            le = P[y, x - 1]
            ri = P[y, x + 1]
            up = P[y - 1, x]
            do = P[y + 1, x]
            gx = abs(ri - le)
            gy = abs(do - up)
            sg = gx + gy
            if sg > 0.0:
                g[x] = (gy * (le + ri) + gx * (up + do)) / (sg + sg)
            else:
                g[x] = quarter * (le + ri + up + do)
    elif gmode == 2:
        hu = DH[(y - 1) % 3]
        hc = DH[y % 3]
        hd = DH[(y + 1) % 3]
        vu = DV[(y - 1) % 3]
        vc = DV[y % 3]
        vd = DV[(y + 1) % 3]
        eps = np.float32(_EPS)
        two = np.float32(2.0)
        for x in range(xc, x_hi, 2):
            dh = hc[x] + quarter * (hu[x - 1] + hu[x + 1] + hd[x - 1] + hd[x + 1]) + eps
            dv = vc[x] + quarter * (vu[x - 1] + vu[x + 1] + vd[x - 1] + vd[x + 1]) + eps
            c2 = two * P[y, x]
            gh = half * (P[y, x - 1] + P[y, x + 1]) + quarter * (c2 - P[y, x - 2] - P[y, x + 2])
            gv = half * (P[y - 1, x] + P[y + 1, x]) + quarter * (c2 - P[y - 2, x] - P[y + 2, x])
            wh = dv * dv
            wv = dh * dh
            g[x] = (wh * gh + wv * gv) / (wh + wv)
    else:
        for x in range(xc, x_hi, 2):
            g[x] = quarter * (P[y, x - 1] + P[y, x + 1] + P[y - 1, x] + P[y + 1, x])


@njit(cache=True, nogil=True)
def _green_plane(P, ry, rx, gmode):
    """Green at every site of rows/columns 3 .. n-4 of the padded mosaic."""
    hp, wp = P.shape
    G = np.zeros((hp, wp), dtype=np.float32)
    lo = 3
    DH = np.zeros((3, wp), dtype=np.float32)
    DV = np.zeros((3, wp), dtype=np.float32)
    if gmode == 2:
        for r in range(lo - 1, lo + 1):
            _grad_row(P, ry, rx, r, lo - 1, wp - 2, DH[r % 3], DV[r % 3])
    for y in range(lo, hp - 3):
        if gmode == 2:
            _grad_row(P, ry, rx, y + 1, lo - 1, wp - 2, DH[(y + 1) % 3], DV[(y + 1) % 3])
        _green_row(P, ry, rx, gmode, y, lo, wp - 3, DH, DV, G[y])
    return G


@njit(cache=True, nogil=True, inline="always")
def _bilerp(a, b, c, d, s, t):
    """Bilinear value in the unit square with a=(0,0), b=(1,0), c=(0,1), d=(1,1)."""
    return (a * (1.0 - s) + b * s) * (1.0 - t) + (c * (1.0 - s) + d * s) * t


@njit(cache=True, nogil=True, inline="always")
def _isoline(a, b, c, d, s, t):
    """The report's isolevel-line interpolation at (s, t) in a square (Fig. 7).

    Corners ``a=P1=(0,0)``, ``b=P2=(1,0)``, ``c=P3=(0,1)``, ``d=P4=(1,1)``
    (s along the first, t along the second axis). The finite differences give
    the gradient; the isolevel line through (s, t) cuts the boundary at P' and
    P''; on the boundary the value is the barycentric mean of the edge's ends
    (the bilinear interpolant there), and the result is the barycentric mean
    of P' and P''. Falls back to bilinear when the gradient vanishes.
    """
    gx = 0.5 * ((b - a) + (d - c))
    gy = 0.5 * ((c - a) + (d - b))
    es = -gy
    et = gx
    if es * es + et * et < 1e-12:
        return _bilerp(a, b, c, d, s, t)
    lo = -1e30
    hi = 1e30
    if abs(es) > 1e-12:
        ie = 1.0 / es
        l1 = -s * ie
        l2 = (1.0 - s) * ie
        lo = max(lo, min(l1, l2))
        hi = min(hi, max(l1, l2))
    if abs(et) > 1e-12:
        ie = 1.0 / et
        l1 = -t * ie
        l2 = (1.0 - t) * ie
        lo = max(lo, min(l1, l2))
        hi = min(hi, max(l1, l2))
    if hi - lo <= 1e-12:
        return _bilerp(a, b, c, d, s, t)
    s1 = min(max(s + lo * es, 0.0), 1.0)
    t1 = min(max(t + lo * et, 0.0), 1.0)
    s2 = min(max(s + hi * es, 0.0), 1.0)
    t2 = min(max(t + hi * et, 0.0), 1.0)
    f1 = _bilerp(a, b, c, d, s1, t1)
    f2 = _bilerp(a, b, c, d, s2, t2)
    return (hi * f1 - lo * f2) / (hi - lo)


@njit(cache=True, nogil=True, inline="always")
def _sample_green(P, G, ry, rx, gmode, x, y):
    x0 = int(np.floor(x))
    y0 = int(np.floor(y))
    if gmode == 1:
        # The report's square: the four real green neighbours of the nearest
        # (L1) red/blue site, a diamond |dx| + |dy| <= 1 around it.
        if _is_green(y0, x0, ry, rx):
            cx1, cy1, cx2, cy2 = x0 + 1, y0, x0, y0 + 1
        else:
            cx1, cy1, cx2, cy2 = x0, y0, x0 + 1, y0 + 1
        if abs(x - cx1) + abs(y - cy1) <= abs(x - cx2) + abs(y - cy2):
            cx, cy = cx1, cy1
        else:
            cx, cy = cx2, cy2
        dx = x - cx
        dy = y - cy
        # rotate the diamond onto the unit square: P1=left, P2=up, P3=down, P4=right
        s = 0.5 * (dx - dy + 1.0)
        t = 0.5 * (dx + dy + 1.0)
        return _isoline(np.float64(P[cy, cx - 1]), np.float64(P[cy - 1, cx]),
                        np.float64(P[cy + 1, cx]), np.float64(P[cy, cx + 1]), s, t)
    # The axis-aligned square of the four pixels around the point (two green
    # sites, two red/blue sites with estimated green).
    g00 = np.float64(G[y0, x0])
    g10 = np.float64(G[y0, x0 + 1])
    g01 = np.float64(G[y0 + 1, x0])
    g11 = np.float64(G[y0 + 1, x0 + 1])
    if gmode == 0:
        return _bilerp(g00, g10, g01, g11, x - x0, y - y0)
    return _isoline(g00, g10, g01, g11, x - x0, y - y0)


@njit(cache=True, nogil=True, inline="always")
def _sample_chroma(P, G, cd, oy, ox, x, y):
    """Bilinear interpolation over the lattice of sites (oy + 2i, ox + 2j) of
    one colour of its difference to green (``cd``) or of the raw colour."""
    gy = 0.5 * (y - oy)
    gx = 0.5 * (x - ox)
    i0 = np.floor(gy)
    j0 = np.floor(gx)
    y0 = oy + 2 * int(i0)
    x0 = ox + 2 * int(j0)
    y1 = y0 + 2
    x1 = x0 + 2
    k00 = np.float64(P[y0, x0])
    k10 = np.float64(P[y0, x1])
    k01 = np.float64(P[y1, x0])
    k11 = np.float64(P[y1, x1])
    if cd:
        k00 -= G[y0, x0]
        k10 -= G[y0, x1]
        k01 -= G[y1, x0]
        k11 -= G[y1, x1]
    return _bilerp(k00, k10, k01, k11, gx - j0, gy - i0)


@njit(cache=True, nogil=True, inline="always")
def _sample_one(P, G, ry, rx, gmode, cd, x, y):
    """(R, G, B) at padded coordinates (x, y), unclipped."""
    g = _sample_green(P, G, ry, rx, gmode, x, y)
    r = _sample_chroma(P, G, cd, ry, rx, x, y)
    b = _sample_chroma(P, G, cd, ry + 1, rx + 1, x, y)
    if cd:
        r += g
        b += g
    return r, g, b


@njit(cache=True, nogil=True, inline="always")
def _sample_loop(P, G, ry, rx, gmode, cd, u, v, fill, out):
    h = P.shape[0] - 2 * _PAD
    w = P.shape[1] - 2 * _PAD
    for i in range(u.shape[0]):
        x = clamp_coordinate(u[i], w)
        y = clamp_coordinate(v[i], h)
        if x < 0.0 or y < 0.0:
            out[i, 0] = fill
            out[i, 1] = fill
            out[i, 2] = fill
            continue
        r, g, b = _sample_one(P, G, ry, rx, gmode, cd, x + _PAD, y + _PAD)
        out[i, 0] = min(max(r, 0.0), 255.0)
        out[i, 1] = min(max(g, 0.0), 255.0)
        out[i, 2] = min(max(b, 0.0), 255.0)


@njit(cache=True, nogil=True)
def _sample_kernel(P, ry, rx, gmode, cd, u, v, fill, out):
    G = _green_plane(P, ry, rx, gmode)
    # one loop per method, so that the method's branches fold away
    if gmode == 0:
        _sample_loop(P, G, ry, rx, 0, False, u, v, fill, out)
    elif gmode == 1 and cd:
        _sample_loop(P, G, ry, rx, 1, True, u, v, fill, out)
    elif gmode == 1:
        _sample_loop(P, G, ry, rx, 1, False, u, v, fill, out)
    else:
        _sample_loop(P, G, ry, rx, 2, True, u, v, fill, out)


@njit(cache=True, nogil=True, inline="always")
def _to_u8(x):
    """Round half up and saturate to 0..255 (truncating a non-negative value)."""
    return np.uint8(min(max(x + 0.5, 0.0), 255.0))


@njit(cache=True, nogil=True, inline="always")
def _remap_loop(P, G, ry, rx, gmode, cd, mx, my, fill, out):
    h = P.shape[0] - 2 * _PAD
    w = P.shape[1] - 2 * _PAD
    for i in range(mx.shape[0]):
        for j in range(mx.shape[1]):
            x = clamp_coordinate(np.float64(mx[i, j]), w)
            y = clamp_coordinate(np.float64(my[i, j]), h)
            if x < 0.0 or y < 0.0:
                out[i, j, 0] = fill
                out[i, j, 1] = fill
                out[i, j, 2] = fill
                continue
            r, g, b = _sample_one(P, G, ry, rx, gmode, cd, x + _PAD, y + _PAD)
            out[i, j, 0] = _to_u8(r)
            out[i, j, 1] = _to_u8(g)
            out[i, j, 2] = _to_u8(b)


@njit(cache=True, nogil=True)
def _remap_kernel(P, ry, rx, gmode, cd, mx, my, fill, out):
    G = _green_plane(P, ry, rx, gmode)
    if gmode == 0:
        _remap_loop(P, G, ry, rx, 0, False, mx, my, fill, out)
    elif gmode == 1 and cd:
        _remap_loop(P, G, ry, rx, 1, True, mx, my, fill, out)
    elif gmode == 1:
        _remap_loop(P, G, ry, rx, 1, False, mx, my, fill, out)
    else:
        _remap_loop(P, G, ry, rx, 2, True, mx, my, fill, out)


@njit(cache=True, nogil=True, inline="always")
def _u8(x):
    """float32 rounded half up and saturated to 0..255."""
    return np.uint8(min(max(x + np.float32(0.5), np.float32(0.0)), np.float32(255.0)))


@njit(cache=True, nogil=True, inline="always")
def _colour_row(P, gu, gc, gd, y, ry, rx, cd, o):
    """Output row y (padded frame) from the green of rows y-1, y, y+1: red and
    blue by bilinear interpolation of R - G and B - G (``cd``) or of R and B."""
    w = o.shape[0]
    half = np.float32(0.5)
    quarter = np.float32(0.25)
    cdf = np.float32(1.0) if cd else np.float32(0.0)
    cr = 0 if ((y - ry) & 1) == 0 else 2  # colour measured at this row's red/blue sites
    ch = 2 - cr  # the other one
    xc = _PAD + ((y - ry + _PAD - rx) & 1)
    xg = _PAD + 1 - ((y - ry + _PAD - rx) & 1)
    pu = P[y - 1]
    pc = P[y]
    pd = P[y + 1]
    for x in range(xg, _PAD + w, 2):
        g = gc[x]
        base = cdf * g
        kh = (pc[x - 1] + pc[x + 1]) - cdf * (gc[x - 1] + gc[x + 1])
        kv = (pu[x] + pd[x]) - cdf * (gu[x] + gd[x])
        o[x - _PAD, cr] = _u8(base + half * kh)
        o[x - _PAD, 1] = _u8(g)
        o[x - _PAD, ch] = _u8(base + half * kv)
    for x in range(xc, _PAD + w, 2):
        g = gc[x]
        kd = ((pu[x - 1] + pu[x + 1]) + (pd[x - 1] + pd[x + 1])
              - cdf * ((gu[x - 1] + gu[x + 1]) + (gd[x - 1] + gd[x + 1])))
        o[x - _PAD, cr] = _u8(pc[x])
        o[x - _PAD, 1] = _u8(g)
        o[x - _PAD, ch] = _u8(cdf * g + quarter * kd)


@njit(cache=True, nogil=True, fastmath=True)
def _demosaic_kernel(P, ry, rx, gmode, cd, out):
    """Green rows, gradient rows and output rows in one pass over the mosaic,
    with ring buffers of three rows (no full-size intermediate)."""
    hp, wp = P.shape
    h = hp - 2 * _PAD
    lo = 3
    G = np.zeros((3, wp), dtype=np.float32)
    DH = np.zeros((3, wp), dtype=np.float32)
    DV = np.zeros((3, wp), dtype=np.float32)
    # green rows _PAD - 1 .. _PAD + h, gradients one row further
    if gmode == 2:
        for r in range(_PAD - 2, _PAD):
            _grad_row(P, ry, rx, r, lo - 1, wp - 2, DH[r % 3], DV[r % 3])
    for y in range(_PAD - 1, _PAD + h + 1):
        if gmode == 2:
            _grad_row(P, ry, rx, y + 1, lo - 1, wp - 2, DH[(y + 1) % 3], DV[(y + 1) % 3])
        _green_row(P, ry, rx, gmode, y, lo, wp - 3, DH, DV, G[y % 3])
        r = y - 1  # every green row it needs is done
        if r >= _PAD:
            _colour_row(P, G[(r - 1) % 3], G[r % 3], G[(r + 1) % 3], r, ry, rx, cd,
                        out[r - _PAD])


# --------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------
def _check_raw(raw) -> np.ndarray:
    a = np.asarray(raw)
    if a.ndim != 2 or a.shape[0] < 2 or a.shape[1] < 2:
        raise ValueError(f"raw must be a mosaic of shape (H, W) with H, W >= 2, got {a.shape}")
    if a.dtype.kind not in "uif":
        raise ValueError(f"raw must hold numbers, got dtype {a.dtype}")
    return a


def _padded(raw: np.ndarray) -> np.ndarray:
    if raw.dtype == np.bool_ or raw.dtype.kind not in "uif":
        raw = raw.astype(np.float32)
    return _pad_mosaic(np.ascontiguousarray(raw))


def _check_sampling_method(method) -> tuple[int, bool]:
    if method not in _MODES:
        raise ValueError(
            f"method {method!r} cannot sample the mosaic; use one of {', '.join(SAMPLING_METHODS)}")
    return _MODES[method]


def demosaic(raw, pattern="RGGB", method=DEFAULT_METHOD) -> np.ndarray:
    """Full-colour image from a raw Bayer mosaic.

    Parameters
    ----------
    raw : ndarray, shape (H, W), uint8 or float in 0..255
        The mosaic (H, W >= 2).
    pattern : str
        One of :data:`BAYER_PATTERNS`: the colours of the top-left 2x2 block,
        row by row.
    method : str
        One of :data:`METHODS` (see the module doc). The OpenCV methods round
        a float mosaic to 8 bits first.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        RGB image.
    """
    a = _check_raw(raw)
    p = _check_pattern(pattern)
    if method in _OPENCV_SUFFIX:
        import cv2

        if a.dtype != np.uint8:
            a = np.clip(np.rint(a), 0, 255).astype(np.uint8)
        return cv2.cvtColor(np.ascontiguousarray(a), opencv_code(p, method))
    if method not in _MODES:
        raise ValueError(f"unknown demosaicing method {method!r}; use one of {', '.join(METHODS)}")
    gmode, cd = _MODES[method]
    ry, rx = _red_offset(p)
    out = np.empty(a.shape + (3,), dtype=np.uint8)
    _demosaic_kernel(_padded(a), ry, rx, gmode, cd, out)
    return out


def sample_bayer(raw, pattern, u, v, method=DEFAULT_METHOD, fill=np.nan) -> np.ndarray:
    """RGB at real-valued pixel coordinates, read directly from the mosaic.

    Green is interpolated with the report's isolevel-line rule at the point
    itself (not at the nearest pixel); red and blue add the bilinear
    interpolation of R - G and B - G to it (see the module doc). At integer
    coordinates the result is :func:`demosaic`'s, before rounding.

    Parameters
    ----------
    raw : ndarray, shape (H, W), uint8 or float in 0..255
        The mosaic.
    pattern : str
        One of :data:`BAYER_PATTERNS`.
    u, v : array_like, shape (N,)
        Column and row of each sample (pixels, pixel centres at integers).
        Points inside the image's extent ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``
        are clamped to the pixel centres; points outside get ``fill``.
    method : str
        One of :data:`SAMPLING_METHODS`.
    fill : float
        Value of the samples outside the image.

    Returns
    -------
    ndarray, shape (N, 3), float64
        RGB in 0..255.
    """
    a = _check_raw(raw)
    p = _check_pattern(pattern)
    gmode, cd = _check_sampling_method(method)
    uu = np.ascontiguousarray(np.asarray(u, dtype=np.float64).ravel())
    vv = np.ascontiguousarray(np.asarray(v, dtype=np.float64).ravel())
    if uu.shape != vv.shape:
        raise ValueError(f"u and v must have the same size, got {uu.size} and {vv.size}")
    ry, rx = _red_offset(p)
    out = np.empty((uu.size, 3), dtype=np.float64)
    _sample_kernel(_padded(a), ry, rx, gmode, cd, uu, vv, float(fill), out)
    return out


def remap_bayer(raw, pattern, map_x, map_y, method=DEFAULT_METHOD, fill=0) -> np.ndarray:
    """Resample a raw mosaic through a pixel map, in one step.

    The equivalent of ``cv2.remap(demosaic(raw), map_x, map_y,
    cv2.INTER_LINEAR)`` without the intermediate colour image: each output
    pixel is :func:`sample_bayer` of the mosaic at ``(map_x, map_y)``, so
    undistortion and rectification interpolate the measured values once.

    Parameters
    ----------
    raw : ndarray, shape (H, W), uint8 or float in 0..255
        The mosaic.
    pattern : str
        One of :data:`BAYER_PATTERNS`.
    map_x, map_y : ndarray, shape (H', W'), float
        Source column and row of each output pixel, e.g. the two maps of
        ``cv2.initUndistortRectifyMap(..., m1type=cv2.CV_32FC1)``.
    method : str
        One of :data:`SAMPLING_METHODS`.
    fill : int
        Value (0..255) of output pixels whose source is outside the image.

    Returns
    -------
    ndarray, shape (H', W', 3), uint8
        RGB image.
    """
    a = _check_raw(raw)
    p = _check_pattern(pattern)
    gmode, cd = _check_sampling_method(method)
    mx = np.asarray(map_x)
    my = np.asarray(map_y)
    if mx.ndim != 2 or mx.shape != my.shape:
        raise ValueError(
            f"map_x and map_y must be 2-D maps of one shape, got {mx.shape} and {my.shape}")
    if mx.dtype.kind != "f" or my.dtype.kind != "f":
        raise ValueError("map_x and map_y must be float maps (use m1type=cv2.CV_32FC1)")
    ry, rx = _red_offset(p)
    out = np.empty(mx.shape + (3,), dtype=np.uint8)
    _remap_kernel(_padded(a), ry, rx, gmode, cd, np.ascontiguousarray(mx),
                  np.ascontiguousarray(my), np.uint8(int(fill)), out)
    return out
