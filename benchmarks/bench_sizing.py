"""Hands of unknown size: tracking without a hand.yaml, against the same run given the truth.

    python benchmarks/bench_sizing.py            # depth clouds, 6 hands, 2 motions
    python benchmarks/bench_sizing.py --quick    # 3 hands, one motion
    python benchmarks/bench_sizing.py --stereo   # also 2-camera stereo images (as `track`)
    python benchmarks/bench_sizing.py --family pronated   # the other hand family
    python benchmarks/bench_sizing.py --sizing '{"proportion_length": true}'  # a variant

Each hand is the default hand changed (scaled 0.85-1.2x, longer fingers, a
wider palm, a shorter thumb, a longer palm with shorter fingers), rendered by
the synthesiser (sphere-traced capsules, not the tracker's ellipsoids). The
table gives the mean joint error (mm) of three runs of ``track_sequence`` on
the same clouds (or, ``--stereo``, the same raw stereo images: the crops the
tracking drives, SGBM, as ``handtrack track`` runs them): given the true
hand.yaml, given none (the default: sized online), and given none with the
sizing turned off (``--no-size``); then the largest relative error of the 20
bone lengths (wrist to each MCP and the thumb's CMC, the 15 finger segments)
of the hand.yaml the run wrote, and the extra wall time of the sizing.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from handtrack.fit.evaluate import evaluate
from handtrack.fit.online_size import OnlineSizeSettings
from handtrack.fit.size import proportioned_hand
from handtrack.fit.tracker import TrackerSettings
from handtrack.io.hand_file import default_hand, read_hand, write_hand
from handtrack.model.hand import JOINT_INDEX, SEGMENT_CHILD, SEGMENT_NAMES
from handtrack.pipeline import track_sequence
from handtrack.synth.family import family_hand
from handtrack.synth.synthesize import synthesize


def test_hands() -> dict:
    """The true hands: name -> HandMeasurements."""
    h = default_hand()
    return {
        "1.0x": proportioned_hand(h),
        "0.85x": proportioned_hand(h, scale=0.85),
        "1.2x": proportioned_hand(h, scale=1.2),
        "long fingers": proportioned_hand(h, finger_scales={"index": 1.12, "middle": 1.12,
                                                            "ring": 1.12, "little": 1.12}),
        "wide palm": proportioned_hand(h, scale=1.05, palm_width=1.15),
        "short thumb": proportioned_hand(h, scale=0.95, finger_scales={"thumb": 0.85}),
        "long palm": proportioned_hand(h, scale=1.1, palm_length=1.1,
                                       finger_scales={"index": 0.92, "middle": 0.92,
                                                      "ring": 0.92, "little": 0.92}),
    }


def bone_lengths(hand) -> np.ndarray:
    """The 20 bone lengths (mm): wrist -> thumb CMC and each MCP, then the 15 segments."""
    J = hand.rest_joints
    w = J[JOINT_INDEX["wrist"]]
    roots = ["thumb_cmc", "index_mcp", "middle_mcp", "ring_mcp", "little_mcp"]
    out = [np.linalg.norm(J[JOINT_INDEX[r]] - w) for r in roots]
    out += [np.linalg.norm(J[JOINT_INDEX[SEGMENT_CHILD[s]]] - J[JOINT_INDEX[s]])
            for s in SEGMENT_NAMES]
    return np.array(out)


def run_one(seq: Path, out: Path, hand_path, settings, source="clouds"
            ) -> tuple[dict, float]:
    t0 = time.perf_counter()
    track_sequence(seq, out, hand_path=hand_path, settings=settings, source=source,
                   progress=False)
    wall = time.perf_counter() - t0
    return evaluate(out / "joints.csv", seq / "ground_truth.csv"), wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--stereo", action="store_true")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--hands", default=None, help="comma-separated subset of the hands")
    ap.add_argument("--motions", default=None)
    ap.add_argument("--json", default=None, help="also write the rows here")
    ap.add_argument("--sizing", default=None,
                    help="the sizing's settings (OnlineSizeSettings fields) as JSON")
    ap.add_argument("--family", default="capsule",
                    help="the synthetic hand family (capsule, pronated; comma-separated: each)")
    args = ap.parse_args(argv)
    hands = test_hands()
    if args.hands:
        hands = {k: hands[k] for k in args.hands.split(",")}
    elif args.quick:
        hands = {k: hands[k] for k in ("0.85x", "1.2x", "wide palm")}
    motions = (args.motions.split(",") if args.motions else
               ["open_close"] if args.quick else ["open_close", "count"])
    sources = ["depth"] + (["stereo"] if args.stereo else [])
    base = TrackerSettings()
    if args.sizing:
        base = replace(base, sizing=replace(OnlineSizeSettings(), **json.loads(args.sizing)))
    rows = []
    families = args.family.split(",")
    print("| hand | family | motion | source | true hand.yaml | none (sized) | none, --no-size | "
          "worst bone (sized) | scale | sizing s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for hi, (name, hand) in enumerate(hands.items()):
            true_bones = bone_lengths(hand)
            for family, motion in [(f, m) for f in families for m in motions]:
                # the true hand as the family's own hand.yaml describes it (the pronated
                # hand's cupping palm)
                truth = tmp / f"hand{hi}_{family}.yaml"
                write_hand(family_hand(family, hand), truth)
                seq = tmp / f"seq{hi}_{family}_{motion}"
                synthesize(seq, motion, args.frames, seed=hi, images="stereo" in sources,
                           clouds=True, hand=truth, progress=False, family=family)
                (seq / "hand.yaml").unlink()  # no hand.yaml: the tracker has to size it
                for src in sources:
                    track_seq, kind = seq, "clouds"
                    if src == "stereo":  # the images, as `handtrack track` runs them
                        from handtrack.synth.demo import _learn_skin

                        _learn_skin(seq, frames=(0, args.frames - 1))
                        kind = "images"
                    r_true, w_true = run_one(track_seq, tmp / "o_true", truth, base, kind)
                    r_size, w_size = run_one(track_seq, tmp / "o_size", None, base, kind)
                    r_off, _ = run_one(track_seq, tmp / "o_off", None,
                                       replace(base, online_size=False), kind)
                    est = read_hand(tmp / "o_size" / "hand.yaml")
                    rel = np.abs(bone_lengths(est) / true_bones - 1.0)
                    summ = json.loads((tmp / "o_size" / "summary.json").read_text())
                    row = dict(hand=name, family=family, motion=motion, source=src,
                               true=r_true["mean_mm"], sized=r_size["mean_mm"],
                               off=r_off["mean_mm"], worst_bone=float(rel.max()),
                               mean_bone=float(rel.mean()),
                               scale=summ.get("hand_scale"), extra_s=w_size - w_true)
                    rows.append(row)
                    print(f"| {name} | {family} | {motion} | {src} | {row['true']:.2f} | "
                          f"{row['sized']:.2f} | {row['off']:.2f} | "
                          f"{100 * row['worst_bone']:.1f} % (mean {100 * row['mean_bone']:.1f}) | "
                          f"{row['scale'] if row['scale'] is None else round(row['scale'], 3)} | "
                          f"{row['extra_s']:.1f} |", flush=True)
    if rows:
        d = np.array([r["sized"] - r["true"] for r in rows])
        print(f"\nsized - true: mean {d.mean():+.2f} mm, worst {d.max():+.2f} mm; "
              f"worst bone {100 * max(r['worst_bone'] for r in rows):.1f} %; "
              f"bar: within 1.5 mm and 5 %")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
