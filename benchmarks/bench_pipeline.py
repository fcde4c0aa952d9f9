"""End to end, as `handtrack track` runs: raw Bayer PNGs -> joints written, whole sequences.

Synthetic stereo sequences (640x480 RGGB; 2 cameras, and the 3-camera rig with
its vertical pair; motions open_close, count, wave, mixed; 60 frames each,
seed 0) are synthesised once into a cache folder ($HANDTRACK_BENCH_CACHE,
default ~/.cache/handtrack/bench), then each is tracked through the command
line's own code (``handtrack track SEQ --out OUT``, in this process), with
the tracking-driven crops (the default) and with ``--full-frame`` (the whole
images and depth range every frame) side by side. Printed per run: the
per-stage medians from its summary.json (read, colour, rectify, disparity,
cloud, filters, fit, total; ms), end-to-end frames per second (frames / wall
time of the loop, including the frames where the hand is found), the frames
reconstructed in a region, and the accuracy of the same run (mean joint error
against the ground truth, mm). Then the medians per rig and path.

    python benchmarks/bench_pipeline.py                 # 8 sequences x both paths
    python benchmarks/bench_pipeline.py --quick         # 2 sequences, 30 frames
    python benchmarks/bench_pipeline.py --sgbm-modes    # also SGBM 5-direction against 3-way
    python benchmarks/bench_pipeline.py --harness       # the 8-sequence accuracy harness

``--harness`` is the stereo accuracy the project's notes quote (3.83 mm): 2
cameras x 30 frames x (open_close, count, mixed, wave, pinch) and 3 cameras x
20 frames x (count, open_close, wave), seed 0, tracked from the images.

The machine's load (``os.getloadavg``) is printed with the numbers: on a
shared machine compare the two paths of one run, not runs.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

MOTIONS = ("open_close", "count", "wave", "mixed")
HARNESS = ([(m, 2, 30) for m in ("open_close", "count", "mixed", "wave", "pinch")]
           + [(m, 3, 20) for m in ("count", "open_close", "wave")])
STAGES = ("read", "colour", "rectify", "disparity", "cloud", "filters", "fit", "total")


def cache_dir() -> Path:
    env = os.environ.get("HANDTRACK_BENCH_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "handtrack" / "bench"


def ensure_sequence(motion: str, n_cameras: int, frames: int, seed: int = 0,
                    size=(640, 480)) -> Path:
    """The cached synthetic sequence (synthesised on first use)."""
    from handtrack.synth.synthesize import synthesize

    name = f"{motion}-{n_cameras}cam-{frames}f-seed{seed}-{size[0]}x{size[1]}"
    path = cache_dir() / name
    if not (path / ".complete").exists():
        t0 = time.perf_counter()
        synthesize(path, motion=motion, frames=frames, seed=seed, images=True, clouds=True,
                   masks=False, n_cameras=n_cameras, image_size=size, progress=False)
        (path / ".complete").write_text("ok\n")
        print(f"  (synthesised {name} in {time.perf_counter() - t0:.0f} s)", flush=True)
    return path


def load() -> str:
    return "load %.1f %.1f %.1f" % os.getloadavg()


def _fresh():
    """Forget the rectifications computed so far: each run pays its own, as a new
    ``handtrack track`` process does."""
    from handtrack.stereo.rectify import _cached

    _cached.cache_clear()


def run_cli(seq: Path, out: Path, extra=()) -> dict:
    """``handtrack track SEQ --out OUT [extra]`` in this process; its summary.json, with
    ``command_fps``: frames / wall time of the whole command (files written)."""
    from handtrack.cli import main

    _fresh()
    t0 = time.perf_counter()
    try:
        main(["track", str(seq), "--out", str(out), *extra], standalone_mode=False)
    except SystemExit as exc:  # click's exit on success
        if exc.code not in (0, None):
            raise
    wall = time.perf_counter() - t0
    s = json.loads((out / "summary.json").read_text())
    s["command_fps"] = s["frames"] / wall
    return s


def run_api(seq: Path, out: Path, **kwargs) -> dict:
    """``track_sequence`` (what the command calls) with extra options."""
    from handtrack.pipeline import track_sequence

    _fresh()
    t0 = time.perf_counter()
    s = track_sequence(seq, out, progress=False, **kwargs)
    s["command_fps"] = s["frames"] / (time.perf_counter() - t0)
    return s


def error_mm(out: Path, seq: Path) -> float:
    from handtrack.fit.evaluate import evaluate

    return float(evaluate(out / "joints.csv", seq / "ground_truth.csv")["mean_mm"])


def row(label, s, err):
    st = s.get("stage_ms", {})
    cells = " | ".join(f"{st.get(k, 0.0):.1f}" for k in STAGES)
    return (f"| {label} | {s['frames']} | {s.get('frames_in_region', 0)} | {cells} | "
            f"{s['end_to_end_fps']:.1f} | {s['command_fps']:.1f} | "
            f"{s.get('cpu_ms_per_frame', 0.0):.0f} / "
            f"{s.get('main_thread_cpu_ms_per_frame', 0.0):.0f} | {err:.2f} |")


def header(first="sequence, path"):
    cols = " | ".join(STAGES)
    print(f"| {first} | frames | in region | {cols} | fps end to end | fps, whole command "
          "| CPU ms per frame: all / loop thread | mean error mm |")
    print("|" + " --- |" * (len(STAGES) + 7))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 sequences of 30 frames")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--rigs", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--motions", nargs="+", default=list(MOTIONS))
    ap.add_argument("--no-full-frame", action="store_true", help="skip the --full-frame runs")
    ap.add_argument("--sgbm-modes", action="store_true",
                    help="also SGBM's 5-direction mode against the rig's 3-way default "
                    "(crop path)")
    ap.add_argument("--harness", action="store_true",
                    help="only the 8-sequence stereo accuracy harness")
    ap.add_argument("--out", type=Path, default=None, help="where the runs write (default: "
                    "a folder beside the cache)")
    ap.add_argument("--runs", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    out_root = args.out or cache_dir().parent / "bench_out"
    print(f"cache {cache_dir()}; {os.cpu_count()} cores; {load()}", flush=True)

    if args.harness:
        header("harness sequence")
        errs = []
        for motion, n, frames in HARNESS:
            seq = ensure_sequence(motion, n, frames)
            out = out_root / "harness" / seq.name
            s = run_cli(seq, out)
            errs.append(error_mm(out, seq))
            print(row(f"{motion}, {n} cameras, {frames} frames", s, errs[-1]), flush=True)
        print(f"\nharness mean joint error {np.mean(errs):.2f} mm over {len(errs)} sequences; "
              f"{load()}")
        return 0

    motions = args.motions[:2] if args.quick else args.motions
    frames = 30 if args.quick else args.frames
    paths = [("crop", ())] + ([] if args.no_full_frame else [("full frame", ("--full-frame",))])
    results = {}
    header()
    for n in args.rigs:
        for motion in motions:
            seq = ensure_sequence(motion, n, frames)
            for label, extra in paths:
                out = out_root / label.replace(" ", "_") / seq.name
                s = run_cli(seq, out, extra)
                err = error_mm(out, seq)
                results.setdefault((n, label), []).append((s, err))
                print(row(f"{motion}, {n} cameras, {label}", s, err), flush=True)
            if args.sgbm_modes:
                out = out_root / "crop_5dir" / seq.name
                s = run_api(seq, out, disparity_options={"mode": "sgbm"})
                err = error_mm(out, seq)
                results.setdefault((n, "crop, SGBM 5-direction"), []).append((s, err))
                print(row(f"{motion}, {n} cameras, crop, SGBM 5-direction", s, err),
                      flush=True)
    print(f"\nmedians over the sequences ({load()}):\n")
    header("cameras, path")
    for (n, label), rs in results.items():
        st = {k: float(np.median([s["stage_ms"].get(k, 0.0) for s, _ in rs])) for k in STAGES}
        agg = {"frames": int(np.sum([s["frames"] for s, _ in rs])),
               "frames_in_region": int(np.sum([s.get("frames_in_region", 0) for s, _ in rs])),
               "stage_ms": st,
               "end_to_end_fps": float(np.median([s["end_to_end_fps"] for s, _ in rs])),
               "command_fps": float(np.median([s["command_fps"] for s, _ in rs])),
               "cpu_ms_per_frame": float(np.median([s["cpu_ms_per_frame"] for s, _ in rs])),
               "main_thread_cpu_ms_per_frame": float(np.median(
                   [s["main_thread_cpu_ms_per_frame"] for s, _ in rs]))}
        print(row(f"{n} cameras, {label}", agg, float(np.mean([e for _, e in rs]))))
    print("\nfps end to end: frames / wall time of the tracking loop (PNG reading to joints "
          "in memory, summary.json's end_to_end_fps); whole command: frames / wall time of "
          "`handtrack track` in this process (reading sequence.yaml, rectifying the rig, "
          "writing the files; not Python's start); CPU ms per frame: all the process's "
          "threads, and the tracking loop's own (fits, waits, whole-view redos): on 2 idle "
          "cores the loop cannot run faster than 1000 / max(all / 2, loop) frames/s; mean "
          "error over the sequences.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
