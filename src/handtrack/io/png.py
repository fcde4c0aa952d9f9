"""Reading PNG (or any OpenCV-decodable) image files, with one-line errors.

The sequences' images are PNGs of one channel (raw Bayer mosaics, 16-bit
depth) or three, read once a frame per camera: decoding them was 10-15 % of a
2-camera frame's CPU (issue 10). :func:`read_png` decodes the plain PNGs
(8 or 16 bits, grey, RGB or RGBA, not interlaced) itself: libdeflate's
inflate (the ``deflate`` package, 2.4x zlib's speed on the project's images)
and a compiled unfiltering, the same pixels as OpenCV's decoder (tests:
every row filter, both depths, against ``cv2.imdecode``). Any other file
(palette, fewer than 8 bits, interlaced, a chunk that could change the
pixels, a damaged stream) is decoded by OpenCV, whose errors are reported.
"""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
from numba import njit

from handtrack.errors import InputError

__all__ = ["read_png", "decode_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Ancillary chunks that do not change the pixels OpenCV gives with
#: ``IMREAD_UNCHANGED`` (text, time, physical size); a file with any other
#: chunk besides IHDR, IDAT and IEND goes to OpenCV.
_HARMLESS = frozenset({b"tEXt", b"zTXt", b"iTXt", b"tIME", b"pHYs"})
#: Channels of the PNG colour types decoded here: grey, RGB, RGBA.
_CHANNELS = {0: 1, 2: 3, 6: 4}

try:  # libdeflate: a dependency; zlib (the standard library's) if it is missing
    from deflate import zlib_decompress as _inflate_sized
except ImportError:  # pragma: no cover - the dependency is installed with the package
    _inflate_sized = None


def _inflate(data: bytes, size: int) -> bytes:
    if _inflate_sized is not None:
        return _inflate_sized(data, size)
    return zlib.decompress(data, bufsize=size)


@njit(cache=True, nogil=True)
def _unfilter(raw, h, stride, bpp, out):
    """PNG's row filters undone (PNG spec 9.2): ``raw`` (h * (stride + 1),)
    uint8, each row its filter type then ``stride`` bytes, into ``out`` (h,
    stride). Returns False for an unknown filter type."""
    zero = np.zeros(stride, np.uint8)
    for y in range(h):
        s = y * (stride + 1)
        f = raw[s]
        r = raw[s + 1:s + 1 + stride]
        o = out[y]
        up = out[y - 1] if y > 0 else zero
        if f == 0:
            o[:] = r
        elif f == 1:
            o[:bpp] = r[:bpp]
            for i in range(bpp, stride):
                o[i] = r[i] + o[i - bpp]
        elif f == 2:
            for i in range(stride):
                o[i] = r[i] + up[i]
        elif f == 3:
            for i in range(bpp):
                o[i] = r[i] + (up[i] >> 1)
            for i in range(bpp, stride):
                o[i] = r[i] + ((np.uint16(o[i - bpp]) + up[i]) >> 1)
        elif f == 4:
            for i in range(bpp):
                o[i] = r[i] + up[i]
            for i in range(bpp, stride):
                a = np.int16(o[i - bpp])
                b = np.int16(up[i])
                c = np.int16(up[i - bpp])
                pa = abs(b - c)
                pb = abs(a - c)
                pc = abs(a + b - c - c)
                if pa <= pb and pa <= pc:
                    pr = a
                elif pb <= pc:
                    pr = b
                else:
                    pr = c
                o[i] = r[i] + np.uint8(pr)
        else:
            return False
    return True


def decode_png(data) -> np.ndarray | None:
    """A plain PNG's pixels as OpenCV's ``IMREAD_UNCHANGED`` gives them, or None.

    Parameters
    ----------
    data : bytes-like
        The file's bytes.

    Returns
    -------
    ndarray or None
        ``(h, w)`` for grey, ``(h, w, 3)`` BGR or ``(h, w, 4)`` BGRA; uint8 or
        uint16 (native order). None when the file is not one this decoder
        takes (see the module doc): the caller decodes it with OpenCV.
    """
    mv = memoryview(data)
    n = len(mv)
    if n < 33 or bytes(mv[:8]) != _SIGNATURE:
        return None
    pos, ihdr, idat = 8, None, []
    while pos + 12 <= n:
        length = struct.unpack_from(">I", mv, pos)[0]
        kind = bytes(mv[pos + 4:pos + 8])
        end = pos + 12 + length
        if end > n:
            return None
        body = mv[pos + 8:pos + 8 + length]
        if struct.unpack_from(">I", mv, end - 4)[0] != zlib.crc32(body, zlib.crc32(kind)):
            return None
        if kind == b"IHDR":
            if length != 13 or ihdr is not None:
                return None
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        elif kind not in _HARMLESS:
            return None
        pos = end
    else:
        return None  # no IEND
    if ihdr is None or not idat:
        return None
    w, h, depth, colour, method, filt, interlace = ihdr
    if colour not in _CHANNELS or depth not in (8, 16) or method or filt or interlace \
            or not 0 < w < 1 << 16 or not 0 < h < 1 << 16:
        return None
    ch = _CHANNELS[colour]
    bpp = ch * depth // 8
    stride = w * bpp
    size = h * (stride + 1)
    stream = b"".join(idat)
    if size > 1032 * len(stream) + 64:  # more than deflate can expand to: a damaged header
        return None
    try:
        raw = _inflate(stream, size)
    except Exception:  # noqa: BLE001 - a damaged stream: OpenCV says what it is
        return None
    if len(raw) != size:
        return None
    out = np.empty((h, stride), np.uint8)
    if not _unfilter(np.frombuffer(raw, np.uint8), h, stride, bpp, out):
        return None
    img = out.view(">u2").astype(np.uint16) if depth == 16 else out
    img = img.reshape(h, w, ch) if ch > 1 else img.reshape(h, w)
    if ch >= 3:  # OpenCV's order: BGR(A)
        img = np.ascontiguousarray(img[:, :, [2, 1, 0, 3][:ch]])
    return img


def read_png(path) -> np.ndarray | None:
    """The image of ``path`` as OpenCV decodes it unchanged (BGR order, 8 or 16 bits).

    Plain PNGs are decoded by :func:`decode_png` (the same pixels, in about a
    third of the time), any other file by OpenCV.

    Returns None when the file does not exist (a dropped frame).

    Raises
    ------
    InputError
        The file cannot be read or is not an image (naming the file).
    """
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", path) from None
    img = decode_png(data)
    if img is not None:
        return img
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if img is None:
        raise InputError("not a PNG image", path)
    return img
