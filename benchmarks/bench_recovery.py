"""Recovery after the hand was absent for 15 frames (an empty sensor), with and without the
recovery's starts (``TrackerSettings.recovery_frames``).

    python benchmarks/bench_recovery.py            # depth clouds, 5 motions x 2 gap positions
    python benchmarks/bench_recovery.py --stereo   # also 2-camera stereo clouds (slower)
    python benchmarks/bench_recovery.py --quick
    python benchmarks/bench_recovery.py --from-truth mixed@14   # why a stereo case fails

For each sequence the frames ``g .. g+14`` are replaced by empty clouds; the
table gives the number of frames after the hand's return before every joint
stays within 20 mm (0: from the first frame back; the bar is at most 4, i.e.
within 20 mm by the 5th frame), and the same count on the same frames tracked
without the gap (frames where the tracker is more than 20 mm off anyway).

``--from-truth MOTION@GAP`` tracks that stereo sequence and, at each frame after
the gap, also fits the points the tracker fitted from the *true* pose (the
tracker's own fit, then with E1 alone): where those fits leave the truth as
far as the tracker does, the frame's data, not the search, put the hand there.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from handtrack.fit.tracker import Tracker, TrackerSettings
from handtrack.synth.synthesize import Synthesizer

GAP = 15


def frames_to_recover(errs: np.ndarray, thresh: float = 20.0) -> int:
    """Frames (from the first back) before the max joint error stays below ``thresh``."""
    bad = np.flatnonzero(errs >= thresh)
    return 0 if len(bad) == 0 else int(bad.max() + 1)


def track(frames, hand, viewpoint, gap0, recovery_frames, blank=True, views=None):
    tracker = Tracker(hand, TrackerSettings(recovery_frames=recovery_frames), viewpoint=viewpoint,
                      viewpoints=views)
    errs, t = [], 0.0
    for f, (pts, col, joints) in enumerate(frames):
        if blank and gap0 <= f < gap0 + GAP:
            tracker.step(np.zeros((0, 3)))
            continue
        t0 = time.perf_counter()
        out = tracker.step(pts, col)
        if f >= gap0 + GAP:
            t += time.perf_counter() - t0
            errs.append(np.linalg.norm(out.joints - joints, axis=1).max())
    return np.array(errs), t


def stereo_frames(syn, tmp: Path, name: str):
    """The synthesiser's frames as 2-camera stereo clouds (reconstructed, SGBM)."""
    from handtrack.cloud.ply import read_cloud
    from handtrack.pipeline.reconstruct import reconstruct_sequence
    from handtrack.synth.demo import _learn_skin
    from handtrack.synth.synthesize import synthesize

    if not (tmp / f"{name}_st" / "sequence.yaml").exists():  # else kept from an earlier run
        seq = synthesize(tmp / name, syn.motion, syn.frames, syn.seed, images=True,
                         clouds=False, n_cameras=len(syn.cameras), progress=False)
        _learn_skin(seq, frames=(0, syn.frames - 1))
        reconstruct_sequence(seq, tmp / f"{name}_st", method="sgbm", progress=False)
    out = []
    for f in range(syn.frames):
        P, C = read_cloud(tmp / f"{name}_st" / "clouds" / f"{f:06d}.ply")
        out.append((P, C, syn.scene(f).joints))
    cams = syn.cameras or []
    return out, cams


def from_truth(motion: str, gap0: int, seqs: Path) -> None:
    """The table of ``--from-truth``: per frame back, the thumb tip's and the worst
    joint's error (mm) of the tracker, and the thumb tip's of fits from the truth."""
    from dataclasses import replace

    from handtrack.model.hand import JOINT_INDEX

    syn = Synthesizer(motion, gap0 + GAP + 8, seed=gap0, images=True, clouds=False)
    frames, cams = stereo_frames(syn, seqs, f"{motion}{gap0}")
    tracker = Tracker(syn.hand, TrackerSettings(), viewpoint=cams[0].center,
                      viewpoints=np.array([c.center for c in cams]))
    fitted = {}
    fit = tracker._fit

    def keep_points(variant, P, start, samples, **kw):  # the points of the frame's fit
        if variant is tracker.variant:
            fitted["P"] = P
        return fit(variant, P, start, samples, **kw)

    tracker._fit = keep_points
    tip = JOINT_INDEX["thumb_tip"]
    model = tracker.variant.model
    print(f"| {motion}@{gap0} frame back | status | tracker: thumb tip / worst joint "
          "(confidence) | from the true pose: thumb tip (confidence) | the same, E1 alone |")
    print("| --- | --- | --- | --- | --- |")
    for f, (pts, col, joints) in enumerate(frames):
        if gap0 <= f < gap0 + GAP:
            tracker.step(np.zeros((0, 3)))
            continue
        out = tracker.step(pts, col)
        if f < gap0 + GAP:
            continue
        cells = []
        settings = tracker.fit_settings
        for K in (settings.K, 1.0):
            tracker.fit_settings = replace(settings, K=K)
            r = fit(tracker.variant, fitted["P"], syn.poses[f], tracker._samples)
            tracker.fit_settings = settings
            cells.append((np.linalg.norm(model.joints(model.pose(r.params_full))[tip]
                                         - joints[tip]),
                          tracker.confidence(model, r.params_full, fitted["P"],
                                             tracker._samples)))
        e = np.linalg.norm(out.joints - joints, axis=1)
        print(f"| {f - gap0 - GAP + 1} | {out.status} | {e[tip]:.0f} / {e.max():.0f} "
              f"({out.confidence:.3f}) | {cells[0][0]:.0f} ({cells[0][1]:.3f}) | "
              f"{cells[1][0]:.0f} |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--stereo", action="store_true")
    ap.add_argument("--stereo-only", action="store_true", help="only the stereo clouds")
    ap.add_argument("--seqs", type=Path, default=None,
                    help="keep the stereo sequences here and reuse them (default: a temporary "
                    "folder)")
    ap.add_argument("--cameras", type=int, choices=(2, 3), default=2,
                    help="the stereo rig's cameras (3: a third above the pair)")
    ap.add_argument("--from-truth", metavar="MOTION@GAP", default=None,
                    help="also fit that stereo sequence's frames back from the true pose")
    args = ap.parse_args(argv)
    if args.from_truth:
        motion, gap0 = args.from_truth.split("@")
        with tempfile.TemporaryDirectory() as tmp:
            from_truth(motion, int(gap0), Path(tmp) if args.seqs is None else args.seqs)
        return 0
    motions = ["open_close", "count", "mixed"] if args.quick else \
        ["open_close", "count", "mixed", "wave", "pinch"]
    gaps = (14,) if args.quick else (8, 14)
    sources = ["depth"] + (["stereo"] if args.stereo else [])
    if args.stereo_only:
        sources = ["stereo"]
    print("| source | motion | gap at | frames to within 20 mm: recovery | without | "
          "no gap (tracking itself) | ms per frame back (recovery / without) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    worst = {s: [0, 0] for s in sources}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp) if args.seqs is None else args.seqs
        tmp.mkdir(parents=True, exist_ok=True)
        for motion in motions:
            for gap0 in gaps:
                n = gap0 + GAP + 8
                for src in sources:
                    syn = Synthesizer(motion, n, seed=gap0, images=src == "stereo",
                                      clouds=src == "depth", n_cameras=args.cameras)
                    views = None
                    if src == "depth":
                        frames = [(*fr.cloud, fr.joints) for fr in syn]
                        vp = syn.sensor.position
                    else:
                        frames, cams = stereo_frames(syn, tmp, f"{motion}{gap0}" + (
                            f"_{args.cameras}cam" if args.cameras != 2 else ""))
                        vp = cams[0].center
                        views = np.array([c.center for c in cams])  # as the pipeline does
                    e_on, t_on = track(frames, syn.hand, vp, gap0, 4, views=views)
                    e_off, t_off = track(frames, syn.hand, vp, gap0, None, views=views)
                    e_ng, _ = track(frames, syn.hand, vp, gap0, 4, blank=False, views=views)
                    k_on, k_off, k_ng = (frames_to_recover(e) for e in (e_on, e_off, e_ng))
                    worst[src][0] = max(worst[src][0], k_on)
                    worst[src][1] = max(worst[src][1], k_off)
                    m = len(e_on)
                    print(f"| {src} | {motion} | {gap0} | {k_on} | {k_off} | {k_ng} | "
                          f"{1e3 * t_on / m:.0f} / {1e3 * t_off / m:.0f} |", flush=True)
    for src, (a, b) in worst.items():
        print(f"\n{src}: worst {a} frames with the recovery, {b} without (bar: <= 4)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
