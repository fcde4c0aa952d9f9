"""Bayer colour reconstruction on the 24 Kodak images (report 2.2).

Each image is mosaicked as RGGB and reconstructed by every method of
``handtrack.imaging.bayer``; PSNR over the three channels with an 8-pixel
border left out, and speed in Mpix/s: median over the images of the best of
``--repeat`` runs (the best filters out the other processes of a busy
machine), after a warm-up call that compiles numba. Everything runs on one
core (OpenCV is set to one thread), as in the pipeline, which gives each
camera of a pair one core.

A second table times the undistortion of a 640x480 mosaic, the pipeline's
case: ``remap_bayer`` (sampling the raw mosaic directly, the report's way)
against ``demosaic`` then ``cv2.remap``; and the sub-pixel accuracy of both on
the Kodak images halved in size (area mean of 2x2 blocks), sampled half a
pixel off the grid, where the truth is the area mean shifted by one
original pixel.

    python benchmarks/bench_bayer.py [--quick] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

KODAK = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "kodak"
BORDER = 8


def psnr(a, b, border=BORDER):
    d = (a[border:-border, border:-border].astype(np.float64)
         - b[border:-border, border:-border].astype(np.float64))
    return 10.0 * np.log10(255.0 ** 2 / np.mean(d ** 2))


def best_time(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def area_half(img, dy=0, dx=0):
    """2x2 area mean of img[dy:, dx:] (float)."""
    a = img[dy:, dx:].astype(np.float64)
    h, w = (a.shape[0] // 2) * 2, (a.shape[1] // 2) * 2
    a = a[:h, :w]
    return 0.25 * (a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 images, one timed run each")
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per image (best)")
    args = ap.parse_args(argv)

    import cv2

    from handtrack.imaging import bayer as B

    cv2.setNumThreads(1)
    files = sorted(KODAK.glob("kodim*.png"))
    if not files:
        print(f"no Kodak images in {KODAK} (needs ../shared/data)", file=sys.stderr)
        return 1
    if args.quick:
        files = files[::3]
    repeat = 1 if args.quick else max(args.repeat, 1)
    images = [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in files]

    # ---- full-image reconstruction --------------------------------------
    methods = ["anisotropic", "anisotropic_hq", "anisotropic_plain", "bilinear",
               "opencv_bilinear", "opencv_vng", "opencv_ea"]
    raws = [B.mosaic(img, "RGGB") for img in images]
    for m in methods:  # warm-up (numba compilation, OpenCV tables)
        B.demosaic(raws[0], "RGGB", m)
    rows = []
    for m in methods:
        p, speed = [], []
        for img, raw in zip(images, raws, strict=True):
            out = B.demosaic(raw, "RGGB", m)
            p.append(psnr(out, img))
            t = best_time(lambda raw=raw, m=m: B.demosaic(raw, "RGGB", m), repeat)
            speed.append(raw.size / t / 1e6)
        rows.append((m, float(np.mean(p)), float(np.min(p)), float(np.median(speed))))
    ref = dict((r[0], r) for r in rows)["opencv_bilinear"]
    print(f"Kodak, {len(images)} images {images[0].shape[1]}x{images[0].shape[0]}, RGGB, "
          f"PSNR without a {BORDER}-pixel border, one core")
    print(f"{'method':<20}{'mean PSNR dB':>13}{'min PSNR':>10}{'Mpix/s':>9}"
          f"{'dB vs cv bil':>14}{'time x cv bil':>15}")
    for m, mean, mn, sp in rows:
        print(f"{m + (' *' if m == B.DEFAULT_METHOD else ''):<20}{mean:>13.2f}{mn:>10.2f}"
              f"{sp:>9.0f}{mean - ref[1]:>+14.2f}{ref[3] / sp:>15.1f}")
    print(f"* DEFAULT_METHOD = {B.DEFAULT_METHOD!r}")

    # ---- undistortion of a 640x480 mosaic ---------------------------------
    img = images[min(18, len(images) - 1)][:480, :640]
    raw = np.ascontiguousarray(B.mosaic(img, "RGGB"))
    K = np.array([[520.0, 0, 318], [0, 520, 243], [0, 0, 1]])
    dist = np.array([-0.25, 0.1, 0.001, -0.001, 0.0])
    mx, my = cv2.initUndistortRectifyMap(K, dist, None, K, (640, 480), cv2.CV_32FC1)
    runs = 3 if args.quick else 21
    print("\nundistorting a 640x480 mosaic (ms, best of", runs, "runs) and sub-pixel PSNR "
          "(Kodak halved, sampled half a pixel off the grid)")
    halves = [area_half(im) for im in images]
    truths = [area_half(im, 1, 1) for im in images]
    grids = {}
    for t in truths:
        if t.shape[:2] not in grids:
            v, u = np.mgrid[:t.shape[0], :t.shape[1]].astype(np.float32) + np.float32(0.5)
            grids[t.shape[:2]] = (u, v)
    ideal = np.mean([psnr(cv2.remap(np.clip(np.rint(hf), 0, 255).astype(np.uint8),
                                    *grids[t.shape[:2]], cv2.INTER_LINEAR), t)
                     for hf, t in zip(halves, truths, strict=True)])
    print(f"(the full RGB image remapped bilinearly, the interpolation's own error: "
          f"{ideal:.2f} dB)")
    print(f"{'method':<20}{'remap_bayer ms':>15}{'demosaic+cv2.remap ms':>23}"
          f"{'PSNR direct':>13}{'PSNR two-step':>15}")
    for m in B.SAMPLING_METHODS:
        B.remap_bayer(raw, "RGGB", mx, my, m)
        t1 = best_time(lambda m=m: B.remap_bayer(raw, "RGGB", mx, my, m), runs)
        t2 = best_time(lambda m=m: cv2.remap(B.demosaic(raw, "RGGB", m), mx, my,
                                             cv2.INTER_LINEAR), runs)
        pd, pt = [], []
        for half, truth in zip(halves, truths, strict=True):
            hraw = B.mosaic(np.clip(np.rint(half), 0, 255).astype(np.uint8), "RGGB")
            u, v = grids[truth.shape[:2]]
            direct = B.remap_bayer(hraw, "RGGB", u, v, m)
            two = cv2.remap(B.demosaic(hraw, "RGGB", m), u, v, cv2.INTER_LINEAR)
            pd.append(psnr(direct, truth))
            pt.append(psnr(two, truth))
        print(f"{m:<20}{1e3 * t1:>15.1f}{1e3 * t2:>23.1f}{np.mean(pd):>13.2f}{np.mean(pt):>15.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
