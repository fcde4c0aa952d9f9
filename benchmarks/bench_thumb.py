"""The thumb in closed hands: reach (inverse kinematics) and tracking, per joint.

    python benchmarks/bench_thumb.py                 # IK + tracking, both families (~20 min)
    python benchmarks/bench_thumb.py --quick         # fewer frames, clouds only
    python benchmarks/bench_thumb.py --ik-only       # the reach tables alone (~1 min)
    python benchmarks/bench_thumb.py --seqs DIR --track-only   # track sequences already in DIR

Prints two tables for the closed-hand motions (``fist_wrap``, ``count_thumb``,
``opposition``) of both synthetic hand families (``capsule``: the tracker's
own kinematics; ``pronated``: a skeleton and shape of its own,
:mod:`handtrack.synth.family`):

* **reach**: the model's 21 joints fitted to the true joints (bounded least
  squares within the model's limits, from the family's pose read as model
  angles and three perturbed starts, every 2nd frame): mean / max error of the
  thumb's tip, IP, MCP and all joints, for the model's pronated thumb and for
  the report's finger-like thumb (``thumb_pronation_deg: 0``,
  ``thumb_cmc_conjunct_deg: 0``, the former limits);
* **tracking**: ``handtrack synth`` sequences (2 cameras 640x480 and a depth
  camera 320x240), tracked from the depth clouds and from stereo
  (``reconstruct`` with SGBM then ``track``), the way the CLI does: mean error
  of the thumb's tip, IP, MCP, all joints, and the share of frames with every
  joint within 20 mm.

``--track-only`` with ``--seqs`` tracks sequences written by an earlier run,
so another checkout's tracker (``PYTHONPATH=../other/src``) can be measured
on the very same frames. The ICVL reach check on real hands is
``tests/model/test_thumb_reach.py``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MOTIONS = {"fist_wrap": 40, "count_thumb": 105, "opposition": 90}
FAMILIES = ("capsule", "pronated")
THUMB = ("thumb_tip", "thumb_ip", "thumb_mcp")


def _flat_thumb_model(hand):
    """The model with the report's finger-like thumb and the former thumb limits."""
    from handtrack.synth.family import flat_thumb_model

    return flat_thumb_model(hand)


def reach_table(frames_scale: float = 1.0) -> None:
    from handtrack.io.hand_file import default_hand
    from handtrack.model.hand import JOINT_INDEX
    from handtrack.model.hand_model import HandModel
    from handtrack.model.ik import fit_joints, perturbed_starts
    from handtrack.synth.family import family_hand, family_kinematics
    from handtrack.synth.motion import make_motion

    hand = default_hand()
    # the model as the family's hand.yaml builds it (its palm cups), the same with a rigid
    # palm, and the report's finger-like thumb (rigid palm)
    models = {"pronated thumb, cupping palm": HandModel.full(family_hand("pronated", hand)),
              "pronated thumb, rigid palm": HandModel.full(hand),
              "flat thumb": _flat_thumb_model(hand)}
    cols = [JOINT_INDEX[j] for j in THUMB]
    print("\n## Reach: model joints fitted to the true joints (mm, mean / max over frames)\n")
    print("| family | motion | model | thumb tip | thumb IP | thumb MCP | all joints "
          "| worst other joint (max) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for fam in ("pronated",):  # the capsule hand is posed by the model: reached exactly
        for motion, frames in MOTIONS.items():
            for mname, model in models.items():
                kin = family_kinematics(fam, hand)
                P = make_motion(motion, max(int(frames * frames_scale), 20), seed=0, model=kin)
                errs, prev = [], None
                for f in range(0, len(P), 2):
                    T = kin.joints(P[f])
                    starts = perturbed_starts(model, P[f], 3, seed=f)
                    if prev is not None:
                        starts = np.vstack([starts, prev])
                    r = fit_joints(model, T, starts)
                    prev = r.params
                    errs.append(r.errors)
                E = np.array(errs)
                other = np.delete(E, [0, *cols], axis=1)
                cells = [f"{E[:, c].mean():.1f} / {E[:, c].max():.1f}" for c in cols]
                print(f"| {fam} | {motion} | {mname} | " + " | ".join(cells)
                      + f" | {E.mean():.1f} / {E.max():.1f} | {other.max():.1f} |")
            sys.stdout.flush()
    print("\n(the capsule family is posed by the model's own kinematics: reached exactly)")


def _synth(seqs: Path, fam: str, motion: str, frames: int, images: bool) -> Path:
    from handtrack.synth.demo import _learn_skin
    from handtrack.synth.synthesize import synthesize

    seq = seqs / f"{fam}_{motion}"
    if (seq / "sequence.yaml").exists():
        return seq
    synthesize(seq, motion=motion, frames=frames, seed=0, images=images, clouds=True,
               masks=images, family=fam, progress=False)
    if images:
        _learn_skin(seq, frames=(0, frames - 1))
    return seq


def _track(seq: Path, out: Path, source: str):
    from handtrack.fit.evaluate import evaluate
    from handtrack.pipeline import track_sequence

    t0 = time.perf_counter()
    if source == "stereo":
        from handtrack.pipeline.reconstruct import reconstruct_sequence

        rec = seq.parent / f"{seq.name}_stereo"  # kept beside the sequence, reused
        if not (rec / "sequence.yaml").exists():
            reconstruct_sequence(seq, rec, method="sgbm", progress=False)
        track_sequence(rec, out / "track", progress=False)
    else:
        track_sequence(seq, out / "track", source="clouds", progress=False)
    dt = time.perf_counter() - t0
    return evaluate(out / "track" / "joints.csv", seq / "ground_truth.csv"), dt


def tracking_table(seqs: Path, sources, frames_scale: float, synth: bool) -> dict:
    from handtrack.io.joints import read_joints
    from handtrack.model.hand import JOINT_NAMES

    print("\n## Tracking: mean joint error (mm) and frames with every joint within 20 mm\n")
    print("| family | motion | source | frames | thumb tip | thumb IP | thumb MCP | all joints "
          "| every joint < 20 mm | worst joint (mean) | s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    res = {}
    for fam in FAMILIES:
        for motion, frames in MOTIONS.items():
            n = max(int(frames * frames_scale), 20)
            seq = seqs / f"{fam}_{motion}"
            if synth:
                seq = _synth(seqs, fam, motion, n, images="stereo" in sources)
            if not (seq / "sequence.yaml").exists():
                continue
            for src in sources:
                with tempfile.TemporaryDirectory() as tmp:
                    out = Path(tmp)
                    _, dt = _track(seq, out, src)
                    _, truth, _ = read_joints(seq / "ground_truth.csv")
                    _, est, _ = read_joints(out / "track" / "joints.csv")
                err = np.linalg.norm(est - truth, axis=2)  # (F, 21), NaN when not fitted
                err = np.where(np.isfinite(err), err, np.inf)
                per = {j: float(np.mean(np.minimum(err[:, i], 1e3)))
                       for i, j in enumerate(JOINT_NAMES)}
                within = float(np.mean(np.all(err < 20.0, axis=1)))
                worst = max(per, key=per.get)
                res[(fam, motion, src)] = (per, within)
                cells = " | ".join(f"{per[j]:.1f}" for j in THUMB)
                print(f"| {fam} | {motion} | {src} | {len(err)} | {cells} "
                      f"| {np.mean(list(per.values())):.1f} | {100 * within:.0f} % "
                      f"| {worst} {per[worst]:.1f} | {dt:.0f} |")
                sys.stdout.flush()
    return res


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="half the frames, clouds only")
    ap.add_argument("--ik-only", action="store_true", help="only the reach table")
    ap.add_argument("--track-only", action="store_true",
                    help="only track the sequences in --seqs (written by an earlier run)")
    ap.add_argument("--seqs", type=Path, default=None,
                    help="where the sequences are written and kept (default: a temporary folder)")
    ap.add_argument("--sources", default="clouds,stereo", help="clouds and/or stereo")
    args = ap.parse_args(argv)
    scale = 0.5 if args.quick else 1.0
    sources = ["clouds"] if args.quick else args.sources.split(",")
    import os

    print(f"# bench_thumb (load {os.getloadavg()[0]:.1f})")
    if not args.track_only:
        reach_table(scale)
    if args.ik_only:
        return
    if args.seqs is not None:
        args.seqs.mkdir(parents=True, exist_ok=True)
        tracking_table(args.seqs, sources, scale, synth=not args.track_only)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            tracking_table(Path(tmp), sources, scale, synth=True)


if __name__ == "__main__":
    main()
