"""io/png.py: our PNG decoder against OpenCV's (the same pixels), its fallbacks to
OpenCV, and its errors."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest

from handtrack.errors import InputError
from handtrack.io.png import decode_png, read_png


def _chunk(kind: bytes, body: bytes) -> bytes:
    crc = zlib.crc32(body, zlib.crc32(kind))
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)


def _filtered(rows: np.ndarray, bpp: int, filters) -> bytes:
    """PNG rows (h, stride) uint8 filtered with the given type per row (PNG spec 9.2)."""
    h, stride = rows.shape
    out = bytearray()
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        x = rows[y].astype(np.int32)
        a = np.concatenate([np.zeros(bpp, np.int32), x[:-bpp]])
        b = prev
        c = np.concatenate([np.zeros(bpp, np.int32), prev[:-bpp]])
        f = int(filters[y])
        if f == 0:
            pred = np.zeros(stride, np.int32)
        elif f == 1:
            pred = a
        elif f == 2:
            pred = b
        elif f == 3:
            pred = (a + b) >> 1
        else:
            p = a + b - c
            pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
            pred = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))
        out.append(f)
        out += ((x - pred) & 255).astype(np.uint8).tobytes()
        prev = x
    return bytes(out)


def encode(img: np.ndarray, filters=None, colour=None, extra=(), interlace=0, level=6,
           split=3) -> bytes:
    """A PNG of ``img`` (h, w[, c]) uint8/uint16 in RGB(A) order, each row with its
    filter (random by default), the stream split over ``split`` IDAT chunks."""
    img = np.asarray(img)
    h, w = img.shape[:2]
    ch = 1 if img.ndim == 2 else img.shape[2]
    depth = 16 if img.dtype == np.uint16 else 8
    colour = {1: 0, 3: 2, 4: 6}[ch] if colour is None else colour
    rows = img.astype(">u2").view(np.uint8) if depth == 16 else img
    rows = np.ascontiguousarray(rows).reshape(h, -1)
    bpp = ch * depth // 8
    if filters is None:
        filters = np.random.default_rng(h * w).integers(0, 5, h)
    data = zlib.compress(_filtered(rows, bpp, filters), level)
    parts = [data[i * len(data) // split:(i + 1) * len(data) // split] for i in range(split)]
    ihdr = struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, interlace)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + b"".join(extra)
            + b"".join(_chunk(b"IDAT", p) for p in parts) + _chunk(b"IEND", b""))


def cv2_decode(data: bytes):
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)


def _bgr(img):
    return img if img.ndim == 2 else img[:, :, [2, 1, 0, 3][:img.shape[2]]]


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_every_filter_both_depths_as_opencv(dtype, channels):
    rng = np.random.default_rng(channels)
    hi = 256 if dtype == np.uint8 else 65536
    shape = (37, 29) if channels == 1 else (37, 29, channels)
    # smooth rows (filters matter) with noise (every byte value reached)
    base = np.cumsum(rng.integers(-3000, 3000, shape), axis=1) % hi
    img = ((base + rng.integers(0, hi, shape) * (rng.random(shape) < 0.2)) % hi).astype(dtype)
    for filters in ([f] * 37 for f in range(5)):
        data = encode(img, filters)
        ours, ref = decode_png(data), cv2_decode(data)
        assert ours is not None and ours.dtype == ref.dtype == dtype
        np.testing.assert_array_equal(ours, ref)
        np.testing.assert_array_equal(ours, _bgr(img))
    data = encode(img)                       # mixed filters, row by row
    np.testing.assert_array_equal(decode_png(data), cv2_decode(data))


def test_opencv_written_files_and_the_sequences_images(tmp_path):
    rng = np.random.default_rng(3)
    y, x = np.mgrid[:480, :640]
    scene = (128 + 60 * np.sin(x / 17.0) * np.cos(y / 23.0) + rng.normal(0, 6, (480, 640)))
    raw = np.clip(scene, 0, 255).astype(np.uint8)
    depth16 = (500 + 3 * x + y).astype(np.uint16)
    rgb = np.dstack([raw, raw[::-1], raw[:, ::-1]])
    for img in (raw, depth16, rgb):
        for level in (0, 1, 3, 9):
            ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, level])
            ours = decode_png(buf.tobytes())
            assert ours is not None
            np.testing.assert_array_equal(ours, img)
    p = tmp_path / "000000.png"
    cv2.imwrite(str(p), raw)
    np.testing.assert_array_equal(read_png(p), raw)


def test_files_it_does_not_take_go_to_opencv(tmp_path):
    img = (np.arange(12 * 10) % 251).astype(np.uint8).reshape(12, 10)
    # a gAMA chunk (could change the pixels), interlaced, palette, 4-bit: not ours
    gama = _chunk(b"gAMA", struct.pack(">I", 45455))
    pal = encode(img % 4, colour=3, extra=[_chunk(b"PLTE", bytes(range(12)))])
    for data in (encode(img, extra=[gama]), encode(img, interlace=1), pal):
        assert decode_png(data) is None
    p = tmp_path / "gamma.png"
    p.write_bytes(encode(img, extra=[gama]))
    np.testing.assert_array_equal(read_png(p), cv2_decode(p.read_bytes()))
    # a text chunk does not change the pixels: ours
    text = _chunk(b"tEXt", b"Software\x00handtrack")
    np.testing.assert_array_equal(decode_png(encode(img, extra=[text])), img)


def test_damaged_files(tmp_path):
    img = (np.arange(40 * 30) % 253).astype(np.uint8).reshape(40, 30)
    good = encode(img)
    i = good.index(b"IDAT") + 20
    flipped = good[:i] + bytes([good[i] ^ 0xFF]) + good[i + 1:]     # the chunk's CRC fails
    header = bytearray(good)
    header[16:24] = struct.pack(">II", 60000, 60000)                 # a huge image claimed
    cases = {"flipped": flipped, "cut": good[:len(good) // 2], "header": bytes(header),
             "filter": encode(img, filters=[0] * 39 + [7])}
    for name, data in cases.items():
        assert decode_png(data) is None, name
        p = tmp_path / f"{name}.png"
        p.write_bytes(data)
        ref = cv2_decode(data)
        if ref is None:     # OpenCV cannot decode it either: a one-line error naming it
            with pytest.raises(InputError, match=f"{name}.png.*not a PNG image"):
                read_png(p)
        else:
            np.testing.assert_array_equal(read_png(p), ref)
    assert read_png(tmp_path / "missing.png") is None
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(InputError, match="empty.png"):
        read_png(tmp_path / "empty.png")
