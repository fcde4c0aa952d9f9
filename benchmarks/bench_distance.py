"""The ellipsoid distance: the report's d3 against the smooth ones, on tracking sequences.

    python benchmarks/bench_distance.py             # depth clouds and stereo, 5 motions
    python benchmarks/bench_distance.py --quick     # depth clouds, 3 motions, fewer frames

Each synthetic sequence (the synthesiser's capsule hand, default size, its
true hand.yaml given) is tracked by ``track_sequence`` with each distance
(``TrackerSettings.distance``). The table gives the mean joint error (mm),
the mean LM evaluations per frame (the fits' iterations, escape and
re-initialisation included) and the median tracker time per frame (ms; the
machine is shared, so compare within one run).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from handtrack.fit.evaluate import evaluate
from handtrack.fit.tracker import TrackerSettings
from handtrack.io.poses import read_table_csv
from handtrack.model.ellipsoid import DISTANCES
from handtrack.pipeline import track_sequence
from handtrack.synth.synthesize import synthesize


def run(seq: Path, out: Path, distance: str, source: str) -> dict:
    # the default hand is the true one here: no sizing
    s = track_sequence(seq, out, settings=TrackerSettings(distance=distance, online_size=False),
                       source=source,
                       progress=False)
    r = evaluate(out / "joints.csv", seq / "ground_truth.csv")
    header, rows = read_table_csv(out / "poses.csv")
    it = [float(row[header.index("iterations")]) for row in rows
          if row[header.index("iterations")] not in ("", None)]
    return {"mean_mm": r["mean_mm"], "within20": r["frac_frames_max_below_20mm"],
            "iters": float(np.mean(it)), "ms": s["median_ms_per_frame"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--no-stereo", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    motions = ["open_close", "count", "mixed"] if args.quick else \
        ["open_close", "count", "mixed", "wave", "pinch"]
    frames = args.frames or (16 if args.quick else 24)
    stereo = not (args.quick or args.no_stereo)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for i, motion in enumerate(motions):
            seq = synthesize(tmp / f"seq{i}", motion, frames, seed=i, images=stereo,
                             clouds=True, progress=False)
            sources = [("depth", seq)]
            if stereo:
                from handtrack.pipeline.reconstruct import reconstruct_sequence
                from handtrack.synth.demo import _learn_skin

                _learn_skin(seq, frames=(0, frames - 1))
                reconstruct_sequence(seq, tmp / f"st{i}", method="sgbm", progress=False)
                (tmp / f"st{i}" / "ground_truth.csv").write_bytes(
                    (seq / "ground_truth.csv").read_bytes())
                sources.append(("stereo", tmp / f"st{i}"))
            for src, path in sources:
                for dist in DISTANCES:
                    r = run(path, tmp / "out", dist, "clouds")
                    rows.append({"motion": motion, "source": src, "distance": dist, **r})
                    print(f"{motion:10s} {src:6s} {dist:8s} {r['mean_mm']:.2f} mm, "
                          f"{r['iters']:.1f} evals, {r['ms']:.1f} ms", file=sys.stderr,
                          flush=True)
    print("| source | distance | mean joint error (mm) | frames all joints < 20 mm | "
          "LM evaluations / frame | ms / frame (median) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for src in ("depth", "stereo"):
        for dist in DISTANCES:
            sel = [r for r in rows if r["source"] == src and r["distance"] == dist]
            if not sel:
                continue
            print(f"| {src} | {dist} | {np.mean([r['mean_mm'] for r in sel]):.2f} | "
                  f"{np.mean([r['within20'] for r in sel]):.2f} | "
                  f"{np.mean([r['iters'] for r in sel]):.1f} | "
                  f"{np.median([r['ms'] for r in sel]):.1f} |")
    print(f"\n({len(motions)} motions x {frames} frames: {', '.join(motions)})")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
