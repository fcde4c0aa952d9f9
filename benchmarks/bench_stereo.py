"""Stereo: raw Bayer pair -> filtered cloud, stage by stage, and Middlebury accuracy.

A synthetic 640x480 Bayer pair (a skin-coloured hand-sized blob at 430-500 mm
before a textured wall at 620 mm, 60 mm baseline) goes through
demosaic + rectify, disparity, triangulation and the cloud filters (skin
colour, distance to the previous hand, voxel subsampling); each stage's median
time over the runs is printed for each backend. Then the Middlebury table:
density (kept / pixels with ground truth) and bad-2 (kept pixels more than
2 px wrong) on Teddy and Cones (2003) and Motorcycle (2014, scikit-image's
500x741 copy), and (without --quick) the 3D error of each demosaicing method
on planes textured with Kodak photographs.

    python benchmarks/bench_stereo.py [--quick] [--runs N]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import cv2
import numpy as np

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def make_frame():
    """Cameras, raw Bayer images, and surface samples of the 'previous hand'."""
    from handtrack.stereo import scene

    rng = np.random.default_rng(0)
    left, right = scene.stereo_rig(size=(640, 480), focal_px=600.0, baseline_mm=60.0,
                                   vergence_deg=2.0, dist=(-0.08, 0.01, 0, 0, 0),
                                   bayer="RGGB")
    wall = scene.Plane(np.array([-450.0, -350.0, 620.0]), np.array([1.0, 0, 0.15]),
                       np.array([0, 1.0, 0]), scene.noise_texture((700, 900), rng), 1.0)
    skin = (205, 145, 115)
    palm = scene.Sphere(np.array([0.0, 10.0, 480.0]), 45.0,
                        scene.noise_texture((300, 600), rng, scales=(1.5, 4.0), colour=skin,
                                            contrast=1.5))
    fingers = [scene.Sphere(np.array([x, -45.0, 470.0]), 11.0,
                            scene.noise_texture((100, 200), rng, scales=(1.0, 3.0), colour=skin,
                                                contrast=1.5))
               for x in (-33.0, -11.0, 11.0, 33.0)]
    objects = [wall, palm, *fingers]
    raws = []
    for cam in (left, right):
        rgb, _ = scene.render(cam, objects, supersample=2)
        raws.append(scene.mosaic(rgb, cam.bayer))
    u = rng.normal(size=(2000, 3))
    surface = u / np.linalg.norm(u, axis=1, keepdims=True) * [50.0, 70.0, 25.0] + [0, -10, 480]
    return left, right, raws[0], raws[1], surface


def median_ms(fn, runs):
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts)), out


def bench_pipeline(runs: int):
    from handtrack.cloud.distance_filter import within_distance
    from handtrack.cloud.skin import DEFAULT_SKIN
    from handtrack.cloud.subsample import voxel_subsample
    from handtrack.stereo.disparity import compute_disparity
    from handtrack.stereo.pipeline import (
        DEFAULT_DEMOSAIC,
        disparity_range,
        pair_to_cloud,
        rectify_raw,
    )
    from handtrack.stereo.rectify import rectify_pair
    from handtrack.stereo.triangulate import disparity_to_cloud

    left, right, raw_l, raw_r, surface = make_frame()
    t_rect, pair = median_ms(lambda: rectify_pair(left, right), 3)
    rectify_raw(pair, raw_l, raw_r)
    depth = (400.0, 700.0)
    print(f"synthetic 640x480 RGGB pair, baseline {pair.baseline_mm:.0f} mm, rectified f "
          f"{pair.focal_px:.0f} px, depths {depth[0]:.0f}-{depth[1]:.0f} mm; "
          f"rectify_pair (once per rig) {t_rect:.0f} ms")
    backends = [("ncc", "ncc", {}, DEFAULT_DEMOSAIC),
                ("sgbm", "sgbm", {"mode": "sgbm"}, DEFAULT_DEMOSAIC),
                ("sgbm-3way", "sgbm", {"mode": "3way"}, DEFAULT_DEMOSAIC),
                ("ncc+bilin", "ncc", {}, "opencv_bilinear"),
                ("3way+bilin", "sgbm", {"mode": "3way"}, "opencv_bilinear")]

    def stages(method, opts, dm, lo, num):
        """Times (ms) of the stages, then of the whole frame, and the counts."""
        t = [time.perf_counter()]
        rgb, gl, gr = rectify_raw(pair, raw_l, raw_r, dm)
        t.append(time.perf_counter())
        disp = compute_disparity(gl, gr, lo, num, method=method, **opts)
        t.append(time.perf_counter())
        P, C = disparity_to_cloud(disp, pair, rgb)
        t.append(time.perf_counter())
        keep = DEFAULT_SKIN(C)
        keep[keep] = within_distance(P[keep], surface, 100.0)
        voxel_subsample(P[keep], target_count=2000)
        t.append(time.perf_counter())
        # the whole frame as a user runs it: the skin test before triangulating
        P2, _ = pair_to_cloud(raw_l, raw_r, left, right, method=method, min_disp=lo,
                              num_disp=num, colour_filter=DEFAULT_SKIN, pair=pair,
                              disparity_options=opts, demosaic_method=dm)
        near = within_distance(P2, surface, 100.0)
        final = voxel_subsample(P2[near], target_count=2000)
        t.append(time.perf_counter())
        ms = list(np.diff(t) * 1e3)
        return ms, (len(P), int(keep.sum()), len(final))

    ranges = []
    for _, method, opts, dm in backends:
        lo, num = disparity_range(pair, depth, 16 if method == "sgbm" else 1)
        ranges.append((lo, num))
        stages(method, opts, dm, lo, num)  # warm up (numba loads its compiled code)
    # backends interleaved run by run, so that a busy moment of the shared machine
    # does not fall on one backend only
    times = [[] for _ in backends]
    counts = [None] * len(backends)
    for _ in range(runs):
        for i, (_, method, opts, dm) in enumerate(backends):
            ms, counts[i] = stages(method, opts, dm, *ranges[i])
            times[i].append(ms)
    print(f"\nmedian of {runs} runs (ms), backends interleaved; {os.cpu_count()} CPUs "
          f"(NCC and OpenCV use them all), load average {os.getloadavg()[0]:.1f}")
    print(f"demosaic: {DEFAULT_DEMOSAIC} unless '+bilin' (OpenCV's bilinear)")
    hdr = (f"{'backend':<10} {'disp':>4} {'demosaic+remap':>14} {'disparity':>9} "
           f"{'triangulate':>11} {'filter':>6} {'total':>6} {'best':>5} {'points':>7} "
           f"{'skin+near':>9} {'kept':>5}")
    print(hdr)
    print("-" * len(hdr))
    totals = []
    for (name, *_), (_, num), ts, (n, ns, nk) in zip(backends, ranges, times, counts,
                                                      strict=True):
        ts = np.array(ts)
        med = np.median(ts, axis=0)
        totals.append(med[4])
        print(f"{name:<10} {num:>4} {med[0]:>14.1f} {med[1]:>9.1f} {med[2]:>11.1f} "
              f"{med[3]:>6.1f} {med[4]:>6.1f} {ts[:, 4].min():>5.1f} {n:>7} {ns:>9} {nk:>5}")
    k = int(np.argmin(totals))
    print(f"fastest: {backends[k][0]} {totals[k]:.1f} ms per frame (bar: 33 ms); "
          f"ncc / fastest = {totals[0] / totals[k]:.2f}")
    print("  total = pair_to_cloud with the skin filter, then the distance filter and "
          "subsampling to 2000 points (best: its fastest run)")
    print("  filter = skin ellipse + within 100 mm of the previous hand + voxel subsample")


def bench_demosaic():
    """Plane error with each demosaicing method, on textures from real photographs."""
    from handtrack.stereo import scene
    from handtrack.stereo.pipeline import pair_to_cloud

    names = [n for n in ("kodim08", "kodim13", "kodim19")
             if (DATA / "kodak" / f"{n}.png").is_file()]
    if not names:
        print("\ndemosaicing: needs ../shared/data/kodak (not in a user's clone)")
        return
    left, right = scene.stereo_rig(size=(640, 480), focal_px=600.0, baseline_mm=60.0,
                                   vergence_deg=3.0, dist=(-0.1, 0.02, 0, 0, 0), bayer="RGGB")
    n = np.array([0.2, -0.1, 1.0])
    n /= np.linalg.norm(n)
    u = np.cross([0.0, 1.0, 0.0], n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = np.array([0.0, 0.0, 500.0])
    methods = [("opencv_bilinear", False), ("anisotropic", False), ("anisotropic_hq", False),
               ("anisotropic_hq", True)]
    print("\nDemosaicing -> NCC cloud of a plane at 500 mm textured with a Kodak photograph: "
          "median / 90th percentile distance to the plane (mm), points")
    print(f"{'method':<26}" + "".join(f"{nm:>24}" for nm in names))
    results = {m: [] for m in methods}
    for nm in names:
        tex = cv2.cvtColor(cv2.imread(str(DATA / "kodak" / f"{nm}.png")), cv2.COLOR_BGR2RGB)
        plane = scene.Plane(c - u * 220 - v * 165, u, v, tex, mm_per_px=0.55)
        raws = [scene.mosaic(scene.render(cam, [plane], supersample=2)[0], "RGGB")
                for cam in (left, right)]
        for m, one in methods:
            P, _ = pair_to_cloud(raws[0], raws[1], left, right, method="ncc",
                                 depth_range_mm=(350, 800), demosaic_method=m, one_step=one)
            err = np.abs(np.einsum("nj,j->n", P - c, n))
            results[(m, one)].append(f"{np.median(err):.3f} / {np.percentile(err, 90):.2f} / "
                                     f"{len(P) // 1000}k")
    for (m, one), cells in results.items():
        label = m + (" (one step)" if one else "")
        print(f"{label:<26}" + "".join(f"{x:>24}" for x in cells))


def middlebury_sets(quick: bool):
    sets = []
    for name in ("teddy", "cones"):
        folder = DATA / "middlebury-2003" / name
        if not folder.is_dir():
            continue
        left = cv2.imread(str(folder / "im2.png"), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(folder / "im6.png"), cv2.IMREAD_GRAYSCALE)
        gt = cv2.imread(str(folder / "disp2.pgm"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 4
        gt[gt == 0] = np.nan
        sets.append((name.capitalize(), left, right, gt))
    if not quick:
        try:
            import skimage.data

            l, r, d = skimage.data.stereo_motorcycle()
            sets.append(("Motorcycle", cv2.cvtColor(l, cv2.COLOR_RGB2GRAY),
                         cv2.cvtColor(r, cv2.COLOR_RGB2GRAY),
                         np.where(np.isfinite(d), d, np.nan).astype(np.float32)))
        except Exception as exc:  # pragma: no cover - offline without the data
            print(f"(motorcycle pair unavailable: {exc})")
    return sets


def bench_middlebury(quick: bool, runs: int):
    from handtrack.stereo.disparity import disparity_ncc, disparity_sgbm

    sets = middlebury_sets(quick)
    if not sets:
        print("\nMiddlebury: needs ../shared/data (not in a user's clone)")
        return
    print("\nMiddlebury, 64 disparities: density / bad-2 (fraction > 2 px off) / median ms")
    hdr = f"{'pair':<11} {'size':>8} | {'NCC (window 9)':>25} | {'SGBM (block 5)':>25}"
    print(hdr)
    print("-" * len(hdr))
    for name, left, right, gt in sets:
        cells = []
        for fn in (lambda: disparity_ncc(left, right, 0, 64),  # noqa: B023
                   lambda: disparity_sgbm(left, right, 0, 64, window=5)):  # noqa: B023
            t, d = median_ms(fn, max(1, runs // 4))
            has = np.isfinite(gt)
            kept = has & np.isfinite(d)
            dens = kept.sum() / has.sum()
            bad2 = np.mean(np.abs(d[kept] - gt[kept]) > 2.0)
            cells.append(f"{dens:.3f} / {bad2:.3f} / {t:5.0f}")
        size = f"{left.shape[1]}x{left.shape[0]}"
        print(f"{name:<11} {size:>8} | {cells[0]:>25} | {cells[1]:>25}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs, no motorcycle pair")
    ap.add_argument("--runs", type=int, default=None, help="runs per timing (default 20)")
    args = ap.parse_args()
    runs = args.runs or (5 if args.quick else 20)
    bench_pipeline(runs)
    bench_middlebury(args.quick, runs)
    if not args.quick:
        bench_demosaic()


if __name__ == "__main__":
    main()
