"""Speed of synthetic sequences: rendering per camera, whole frames, threads.

    python benchmarks/bench_synth.py           # about 40 s
    python benchmarks/bench_synth.py --quick   # about 15 s

Prints, side by side in one run (ratios hold on a busy machine):

* the sphere tracer per camera frame at 320x240 and 640x480 (rays that step,
  hand pixels, steps per stepping ray), with numba's threads and with one;
* whole frames of ``synthesize`` (render, Bayer mosaic, PNG, masks, clouds)
  for 2 cameras at 640x480, with and without a depth camera, and 3 cameras.

The first call compiles the kernels (cached afterwards); it is timed apart.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np


def _median_time(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames")
    args = ap.parse_args(argv)

    from handtrack.io.hand_file import default_hand
    from handtrack.model.hand_model import HandModel
    from handtrack.synth.motion import make_motion
    from handtrack.synth.scene import HandShape, Scene, Wall
    from handtrack.synth.synthesize import synthesize
    from handtrack.synth.views import CameraView, make_rig

    hand = default_hand()
    model = HandModel.full(hand)
    shape = HandShape.from_hand(hand)
    poses = make_motion("count", 60, seed=0, model=model)
    picks = [0, 20, 40] if args.quick else [0, 10, 20, 30, 40, 50]
    scenes = [Scene(shape, model, poses[f]) for f in picks]
    wall = Wall(0)
    threads = numba.get_num_threads()

    t0 = time.perf_counter()
    CameraView(make_rig(2, (64, 48))[0], wall).render(scenes[0])
    compile_s = time.perf_counter() - t0
    print(f"first render (numba compile or cache load): {compile_s:.1f} s; "
          f"numba threads: {threads}\n")

    print("| camera frame | threads | ms | rays stepping | hand px | steps/stepping ray |")
    print("|---|---|---|---|---|---|")
    for size in ((320, 240), (640, 480)):
        view = CameraView(make_rig(2, size)[0], wall)
        for nt in sorted({threads, 1}, reverse=True):
            numba.set_num_threads(nt)
            ms, stepping, hand_px, steps = [], [], [], []
            for sc in scenes:
                ms.append(1000 * _median_time(lambda sc=sc, v=view: v.render(sc), 3))
                geo, _ = sc.trace(view.origin, view.dirs, view.eps_rel, view.tiles,
                                  view.background)
                st = geo[:, 5]
                stepping.append(int((st > 0).sum()))
                hand_px.append(int((geo[:, 1] == 1).sum()))
                steps.append(float(st[st > 0].mean()))
            print(f"| {size[0]}x{size[1]} | {nt} | {statistics.median(ms):.1f} | "
                  f"{int(np.median(stepping))} | {int(np.median(hand_px))} | "
                  f"{np.median(steps):.1f} |")
    numba.set_num_threads(threads)

    frames = 10 if args.quick else 30
    print(f"\n| synthesize ({frames} frames, count) | s | frames/s |")
    print("|---|---|---|")
    runs = [("2 cameras 640x480", dict(n_cameras=2, clouds=False)),
            ("2 cameras 640x480 + depth camera 320x240", dict(n_cameras=2, clouds=True)),
            ("3 cameras 640x480", dict(n_cameras=3, clouds=False))]
    if args.quick:
        runs = runs[:2]
    tmp = Path(tempfile.mkdtemp(prefix="bench_synth_"))
    try:
        for label, kw in runs:
            out = tmp / "seq"
            t0 = time.perf_counter()
            synthesize(out, "count", frames=frames, seed=0, images=True, progress=False,
                       image_size=(640, 480), **kw)
            dt = time.perf_counter() - t0
            print(f"| {label} | {dt:.1f} | {frames / dt:.1f} |")
            shutil.rmtree(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
