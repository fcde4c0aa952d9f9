"""Posture and gesture recognition end to end: synthetic labelled sequences ->
tracking (depth clouds, stereo) -> labels, scored against the truth.

    python benchmarks/bench_posture.py            # the held-out test seeds (first run:
                                                  # synthesis and tracking, about an hour
                                                  # on 2 busy cores)
    python benchmarks/bench_posture.py --quick    # one sequence per set
    python benchmarks/bench_posture.py --no-stereo
    python benchmarks/bench_posture.py --seeds tuning   # the seeds looked at while tuning
    python benchmarks/bench_posture.py --only lsf --lsf-abduction 5

The sequences are scripted by :mod:`handtrack.synth.labelled` (``handtrack synth
--script``) and tracked with the default settings (``handtrack track``); both are
cached in ``--cache`` (default ``~/.cache/handtrack/bench_posture``), so a rerun
only recognises and scores.

Seeds (``SETS``): the *tuning* seeds are those whose results were looked at while the
templates, thresholds, filter and segment rules were chosen (gestures 1 and 11-13; lsf
1, 5, 11, 12; stereo 21: the first version scored 11-13 / 11-12 / 21 and was changed
after, so they count as tuning seeds now). The *test* seeds (41-43 / 41-42 / 41-42)
were run once, with the code final; ``--seeds test`` (the default) scores them. LSF
test seed 41 was then looked at (its N, whose fingertips leave the depth sensor's
image, led to the image-border visibility of E2), so ``--seeds fresh`` (61-62 per
depth set, 61 for stereo) holds out seeds nobody looked at before the code was final.
On them N's index still left the image in every hold, a flaw of the script (no
tracker sees a finger out of view): the LSF script now raises a letter pointing down
(``FRAMED_DROP_MM`` in :mod:`handtrack.synth.labelled`), and ``--seeds fresh2`` (LSF
71-72) are the seeds run once after that change. LSF seed 61 was then looked at (its I
tracked as the ring finger crossed over the little one, which led to the finger-crossing
term, :mod:`handtrack.fit.crossing`), so ``--seeds fresh3`` (81-82 per depth set, 81 for
stereo) are seeds run once, after it. They showed a little finger held curled against
its PIP limit (stereo 81: the escape's ``escape_pinned``), W late after X (LSF 81) and
false pinch_start/pinch_end pairs (a pinch passed through between ok and point: the
transitions' ``min_hold``), so ``--seeds fresh4`` (91-92, 91) are run once after those.
The test seeds run again then showed N late on LSF 41 (the filter's near misses), so
``--seeds fresh5`` (101-102, 101) are run once after that:

* depth clouds, ``gestures`` script: seeds 41, 42, 43 (hands 0.9, 1.0, 1.1 times the
  default hand);
* depth clouds, ``lsf:PORTEZCEVIEUXWHISKYAUJUGEBLONDQUIFUME`` (a French pangram: all 26
  letters): seeds 41, 42 (hands 0.92 and 1.08 times);
* stereo (two cameras, SGBM), ``gestures`` script with shorter holds (10-13 frames,
  about 550 frames a sequence): seeds 41, 42 (0.95 and 1.05 times).

Every held posture's joint angles differ from the vocabulary's by a random 5 degrees
rms (``variation_deg``), so no frame shows exactly a template's pose. In the LSF set,
the abduction of a finger that touches a neighbour (held together as in U, H, N, B,
crossed as in R, folded side by side as in a fist) varies by 2 degrees
(``abduction_deg``; :func:`handtrack.synth.labelled.touching_fingers`): such fingers
press on each other, and the model's abduction limits (+-15 degrees) leave R's crossing
only 30 degrees from U's fingers side by side. Spread or lone fingers (V, W, F, D's
index) vary by 5 like every joint. ``--lsf-abduction 5`` varies every finger by 5
(U and R then become ambiguous, see docs/postures.md).

Prints, per set: the per-class precision / recall table and the confusion matrix of the
frame labels (held frames only; transitions are not scored), the dynamic gestures found
within 5 frames and the false ones per 300 frames, and the recognition time per frame
(``handtrack gestures``'s path: per-frame labels and the segments, files not counted),
then the bars of issue 13.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path

PANGRAM = "PORTEZCEVIEUXWHISKYAUJUGEBLONDQUIFUME"
#: seed -> the synthetic hand's scale (the default hand's lengths times this).
#: ``tuning``: the seeds whose results were looked at while the templates, thresholds
#: and segment rules were chosen (gestures 1 and 11-13, lsf 1, 5 and 11-12, stereo 21:
#: the first session scored 11-13 / 11-12 / 21 and then changed things, so they are
#: tuning seeds now). ``test``: held-out seeds, run only once the code was final
#: (``--seeds test``, the default); ``--seeds tuning`` reruns the others.
SETS = {
    "depth / gestures": dict(script="gestures", source="clouds", vocabulary="gestures",
                            hold=(16, 24), tuning={11: 0.9, 12: 1.0, 13: 1.1, 1: 1.0},
                            test={41: 0.9, 42: 1.0, 43: 1.1}, fresh={61: 0.95, 62: 1.05},
                            fresh3={81: 0.93, 82: 1.07}, fresh4={91: 0.91, 92: 1.09},
                            fresh5={101: 0.96, 102: 1.04}),
    "depth / lsf": dict(script=f"lsf:{PANGRAM}", source="clouds", vocabulary="lsf",
                        hold=(14, 20), abduction=2.0,
                        tuning={11: 0.92, 12: 1.08, 1: 1.0, 5: 1.0},
                        test={41: 0.92, 42: 1.08}, fresh={61: 0.95, 62: 1.05},
                        fresh2={71: 0.94, 72: 1.06}, fresh3={81: 0.96, 82: 1.04},
                        fresh4={91: 0.93, 92: 1.07}, fresh5={101: 0.97, 102: 1.03}),
    "stereo / gestures": dict(script="gestures", source="images", vocabulary="gestures",
                              hold=(10, 14), tuning={21: 1.05},
                              test={41: 0.95, 42: 1.05}, fresh={61: 1.0},
                              fresh3={81: 0.97}, fresh4={91: 1.03}, fresh5={101: 0.95}),
}
#: The seed groups of ``SETS`` (``--seeds``), in the order they were made.
SEED_GROUPS = ("tuning", "test", "fresh", "fresh2", "fresh3", "fresh4", "fresh5")
#: rms change of every joint angle of each held posture (degrees): no hold is exactly a
#: template's pose
VARIATION_DEG = 5.0


def _prepare(cache: Path, name: str, cfg: dict, seed: int) -> tuple[Path, Path, float]:
    """The sequence and its tracked output (made once, cached); tracking ms per frame."""
    import json

    from handtrack.io.hand_file import default_hand
    from handtrack.pipeline import track_sequence
    from handtrack.synth.labelled import synthesize_script

    scale = {s: v for g in SEED_GROUPS for s, v in cfg.get(g, {}).items()}[seed]
    abd = cfg.get("abduction", VARIATION_DEG)
    tag = (f"{cfg['script'].split(':')[0]}_{cfg['source']}_{seed}_h{cfg['hold'][0]}"
           f"_v{VARIATION_DEG:g}_s{scale:g}" + (f"_a{abd:g}t" if abd != VARIATION_DEG else "")
           + ("_f60" if cfg["script"].startswith("lsf") else ""))  # letters kept in view
    seq, out = cache / tag, cache / f"{tag}_out"
    if not (seq / "sequence.yaml").is_file():
        t0 = time.perf_counter()
        synthesize_script(seq, cfg["script"], seed=seed, images=cfg["source"] == "images",
                          clouds=cfg["source"] == "clouds", hold=cfg["hold"],
                          hand=default_hand().scaled(scale), variation_deg=VARIATION_DEG,
                          abduction_deg=abd)
        print(f"  synthesised {tag} in {time.perf_counter() - t0:.0f} s", flush=True)
    if not (out / "summary.json").is_file() or \
            not json.loads((out / "summary.json").read_text()).get("complete"):
        t0 = time.perf_counter()
        track_sequence(seq, out, source=cfg["source"])
        print(f"  tracked {tag} in {time.perf_counter() - t0:.0f} s", flush=True)
    s = json.loads((out / "summary.json").read_text())
    return seq, out, float(s.get("median_ms_per_frame") or math.nan)


def _pool(reports):
    """Pooled label counts and segment counts of several sequences."""
    from handtrack.posture.evaluate import label_scores

    tf, tl, pf, pl = [], [], [], []
    off = 0
    seg = {"truth": 0, "found": 0, "false": 0, "frames": 0, "per": {}}
    for r in reports:
        lab = r["raw_labels"]
        tf += [f + off for f in lab[0]]
        tl += lab[1]
        pf += [f + off for f in lab[2]]
        pl += lab[3]
        off += 10 ** 6
        s = r["segments"]
        seg["truth"] += s["truth"]
        seg["found"] += s["found"]
        seg["false"] += s["false"]
        seg["frames"] += s["frames"]
        for g, v in s["per_gesture"].items():
            d = seg["per"].setdefault(g, {"truth": 0, "found": 0, "false": 0})
            for k in d:
                d[k] += v[k]
    return label_scores(tf, tl, pf, pl), seg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one sequence per set")
    ap.add_argument("--no-stereo", action="store_true", help="skip the stereo set")
    ap.add_argument("--cache", default=os.path.expanduser("~/.cache/handtrack/bench_posture"),
                    help="where the sequences and the tracking outputs are kept")
    ap.add_argument("--seeds", choices=SEED_GROUPS,
                    default="test",
                    help="the held-out test seeds (default), the tuning seeds, the fresh "
                    "seeds (61-62, 61: held out after the test seeds were looked at), or "
                    "fresh2 (LSF 71-72, after the letters pointing down were raised), or "
                    "fresh3 (81-82, 81: after the finger-crossing term), or fresh4 (91-92, "
                    "91: after the pinned-finger escape and the transitions' min_hold), or "
                    "fresh5 (101-102, 101: after the filter's near misses)")
    ap.add_argument("--lsf-abduction", type=float, default=None, metavar="DEG",
                    help="the LSF set's finger abduction variation (default 2 degrees)")
    ap.add_argument("--only", choices=("gestures", "lsf", "stereo"), default=None,
                    help="one set only (gestures: the depth gestures set)")
    args = ap.parse_args(argv)

    from handtrack.posture.evaluate import evaluate_labels, format_confusion
    from handtrack.posture.files import label_output, read_labels

    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; cache {cache}; "
          f"{args.seeds} seeds")
    results = {}
    for name, cfg in SETS.items():
        if args.no_stereo and cfg["source"] == "images":
            continue
        if args.only and name != {"gestures": "depth / gestures", "lsf": "depth / lsf",
                                  "stereo": "stereo / gestures"}[args.only]:
            continue
        if args.lsf_abduction is not None and cfg["vocabulary"] == "lsf":
            cfg = {**cfg, "abduction": args.lsf_abduction}
        seeds = list(cfg.get(args.seeds, {}))[:1] if args.quick else list(cfg.get(args.seeds, {}))
        if not seeds:
            continue
        reports = []
        for seed in seeds:
            seq, out, track_ms = _prepare(cache, name, cfg, seed)
            lo = label_output(out, cfg["vocabulary"])
            # the recognition time: the fastest of 3 runs of the whole labelling
            ms = min([lo["ms_per_frame"]] + [label_output(out, cfg["vocabulary"])
                                              ["ms_per_frame"] for _ in range(2)])
            r = evaluate_labels(out, seq)
            tf, tl = read_labels(seq / "labels.csv")
            pf, pl = read_labels(out / "postures.csv")
            r["raw_labels"] = (list(tf), tl, list(pf), pl)
            r["ms"] = ms
            r["track_ms"] = track_ms
            r["seed"] = seed
            reports.append(r)
            s = r["segments"]
            print(f"{name} seed {seed}: {r['labels']['frames_scored']} frames scored, accuracy "
                  f"{r['labels']['accuracy']:.3f}; segments {s['found']}/{s['truth']}, "
                  f"false {s['false']}; recognition {ms:.3f} ms/frame, tracking "
                  f"{track_ms:.1f} ms/frame", flush=True)
        lab, seg = _pool(reports)
        results[name] = (lab, seg, reports)

    print("\n# Per-class precision and recall (frames held; pooled over the seeds)")
    for name, (lab, seg, reports) in results.items():
        print(f"\n## {name}: seeds {', '.join(str(r['seed']) for r in reports)}, "
              f"{lab['frames_scored']} frames scored, accuracy {lab['accuracy']:.3f}\n")
        print("| class | precision | recall | frames |\n|---|---|---|---|")
        for c in lab["classes"]:
            p = lab["per_class"][c]
            pr = "n/a" if math.isnan(p["precision"]) else f"{p['precision']:.3f}"
            print(f"| {c} | {pr} | {p['recall']:.3f} | {p['support']} |")
        print("\nconfusion (rows: truth, columns: recognised)\n")
        print(format_confusion(lab))
        print(f"\nsegments: {seg['found']}/{seg['truth']} found within 5 frames, "
              f"{seg['false']} false in {seg['frames']} frames "
              f"({300.0 * seg['false'] / max(seg['frames'], 1):.2f} per 300 frames)")
        for g, v in seg["per"].items():
            print(f"  {g:<12} found {v['found']}/{v['truth']}, false {v['false']}")

    print("\n# Bars (issue 13)\n")
    ms_all = [r["ms"] for _, _, reps in results.values() for r in reps]

    def worst(lab):
        vals = [(min(p["precision"] if not math.isnan(p["precision"]) else 0.0, p["recall"]),
                 c) for c, p in lab["per_class"].items()]
        return min(vals) if vals else (math.nan, "")

    rows = []
    for name, bar in (("depth / gestures", 0.95), ("stereo / gestures", 0.90),
                      ("depth / lsf", 0.90)):
        if name in results:
            w, c = worst(results[name][0])
            rows.append((f"{name}: every class P and R >= {bar}", f"worst {w:.3f} ({c})",
                         w >= bar))
    segs = [s for _, s, _ in results.values() if s["truth"]]
    if segs:
        found = sum(s["found"] for s in segs) / sum(s["truth"] for s in segs)
        fr = 300.0 * sum(s["false"] for s in segs) / sum(s["frames"] for s in segs)
        rows.append(("segments found within 5 frames >= 90%", f"{100 * found:.1f}%",
                     found >= 0.9))
        rows.append(("false segments <= 1 per 300 frames", f"{fr:.2f}", fr <= 1.0))
    if ms_all:
        m = statistics.median(ms_all)
        rows.append(("recognition <= 0.2 ms per frame", f"median {m:.3f} ms (max "
                     f"{max(ms_all):.3f})", m <= 0.2))
    print("| bar | measured | met |\n|---|---|---|")
    for b, v, ok in rows:
        print(f"| {b} | {v} | {'yes' if ok else 'NO'} |")
    print(f"\nload average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
