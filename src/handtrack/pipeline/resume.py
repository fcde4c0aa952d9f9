"""Resuming a ``handtrack track`` run that was stopped (killed, Ctrl-C, a crash).

A run writes, after each frame, its rows to ``joints.csv`` and ``poses.csv``
(appended and flushed, :class:`~handtrack.pipeline.sinks.ResultsWriter`) and,
after the first frame and then at most :data:`CHECKPOINT_EVERY_S` apart, the
tracker's state to ``OUT/tracker_state.pkl`` (:class:`Checkpoints`,
:func:`save_checkpoint`: a pickle of the tracker's attributes but those rebuilt
from its hand (the models) and those of a single frame, written atomically:
about 35 kB and 1.1 ms of the tracking loop's wall time, against 160 kB and 6
ms for the whole tracker on this machine's disk; after every frame that was
6 % of a 2-camera frame). :func:`prepare_resume` makes the folder whole again
(a line cut by the kill, the rows of the frames written after the last saved
state, which are tracked again) and gives the frame to go on from and the
tracker as it was after the frame before, so a resumed run computes exactly
what an uninterrupted one would:
the previous poses and their velocity, the E2 surface samples, the recent
confidences, the lost flag, the size estimate, and the random generator of
the point subsets are all part of that state.

The state file is a pickle: resume only runs of your own (loading a pickle
runs code it names).
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import time
from pathlib import Path

import numpy as np

from handtrack.errors import InputError
from handtrack.io.atomic import atomic_write_bytes

__all__ = ["STATE_FILE", "CHECKPOINT_EVERY_S", "Checkpoints", "save_checkpoint",
           "load_checkpoint", "prepare_resume", "Resume"]

#: The tracker's state after the last finished frame, in the output folder.
STATE_FILE = "tracker_state.pkl"
_VERSION = 2
#: Seconds (wall) between two saved states of a run: a run killed loses at most this
#: much tracking, which a resumed run redoes (the same results).
CHECKPOINT_EVERY_S = 0.5
#: summary.json's fields that must be the same for a run to be resumed.
_SAME = ("sequence", "source", "stereo_method", "hand", "unit", "settings")
#: Tracker attributes not saved: the models and the surfaces kept for them (rebuilt
#: from its hand by ``_build``; a surface does not depend on when it was made) and
#: the hand the last initialisation found (read only in the frame that set it).
_REBUILT = ("full_model", "variant", "_init_stages", "_surface_memo", "_init_points")


def _tracker_state(tracker) -> dict:
    return {k: v for k, v in vars(tracker).items() if k not in _REBUILT}


def _restored_tracker(state: dict):
    from handtrack.fit.tracker import Tracker

    tracker = Tracker.__new__(Tracker)
    tracker.__dict__.update(state)
    tracker._build(tracker.hand)
    tracker._init_points = np.zeros((0, 3))
    return tracker


def save_checkpoint(out, frame: int, tracker) -> Path:
    """Write the tracker's state after ``frame`` to ``out/tracker_state.pkl`` (atomically)."""
    data = pickle.dumps({"version": _VERSION, "frame": int(frame),
                         "tracker": _tracker_state(tracker)}, protocol=pickle.HIGHEST_PROTOCOL)
    return atomic_write_bytes(Path(out) / STATE_FILE, data)


class Checkpoints:
    """Saves a run's tracker state after its first frame, then at most every ``every_s``.

    Parameters
    ----------
    out : path
        The run's output folder.
    every_s : float
        Seconds of wall time between two saves (0: after every frame).
    clock : callable
        Seconds, monotonic (``time.monotonic``; a test gives its own).
    """

    def __init__(self, out, every_s: float = CHECKPOINT_EVERY_S, clock=time.monotonic):
        self.out, self.every_s, self.clock = Path(out), float(every_s), clock
        self._last = None
        self.saved = 0

    def after(self, frame: int, tracker) -> bool:
        """The tracker has finished ``frame``: save its state when it is time (True)."""
        now = self.clock()
        if self._last is not None and now - self._last < self.every_s:
            return False
        save_checkpoint(self.out, frame, tracker)
        self._last = now
        self.saved += 1
        return True


def load_checkpoint(out) -> dict | None:
    """``{'frame': int, 'tracker': Tracker}`` saved in ``out``, or None when there is none.

    Raises
    ------
    InputError
        A state file that cannot be read (damaged, or of another version).
    """
    path = Path(out) / STATE_FILE
    if not path.is_file():
        return None
    try:
        with open(path, "rb") as f:
            state = pickle.load(f)
    except Exception as exc:  # a damaged pickle raises many kinds
        raise InputError(f"cannot read the saved tracker state ({type(exc).__name__}); "
                         "track again without --resume", path) from None
    if not isinstance(state, dict) or state.get("version") != _VERSION:
        raise InputError("a tracker state of another version; track again without --resume",
                         path)
    state["tracker"] = _restored_tracker(state["tracker"])
    return state


def _normal(v):
    return json.loads(json.dumps(v))


def _same_fields(d: dict) -> dict:
    """The fields that must match, paths resolved (``seq`` and ``./seq/`` are one)."""
    out = {k: _normal(d.get(k)) for k in _SAME}
    for k in ("sequence", "hand"):
        v = out.get(k)
        if isinstance(v, str) and v not in ("default", "given") and Path(v).exists():
            out[k] = str(Path(v).resolve())
    return out


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: {a!r} there, {b!r} now")
    return out


def _drop_after(path: Path, frame: int) -> None:
    """Remove the rows of frames after ``frame`` from a table (atomically)."""
    with open(path, newline="", encoding="utf-8") as f:
        lines = f.readlines()
    if len(lines) <= 1:
        return
    col = next(csv.reader([lines[0]])).index("frame")
    keep = [lines[0]] + [ln for ln in lines[1:]
                         if int(next(csv.reader([ln]))[col]) <= frame]
    if len(keep) != len(lines):
        tmp = path.with_name(f".{path.name}.trim")
        tmp.write_text("".join(keep), encoding="utf-8", newline="")
        os.replace(tmp, path)


class Resume:
    """Where a resumed run goes on.

    Attributes
    ----------
    complete : bool
        The earlier run had finished: nothing to do.
    start : int
        The first frame to track.
    tracker : Tracker or None
        The tracker after frame ``start - 1`` (None: start afresh).
    summary : dict
        The earlier run's summary.json.
    """

    def __init__(self, complete, start, tracker, summary):
        self.complete, self.start, self.tracker, self.summary = complete, start, tracker, summary


def prepare_resume(out, info: dict) -> Resume:
    """Check that ``out`` holds a stopped run of the same settings, and make it whole.

    Parameters
    ----------
    out : path
        The earlier run's output folder.
    info : dict
        The new run's summary fields (:meth:`handtrack.pipeline.run.Tracking.info`
        and ``unit``): the sequence, source and settings must be the earlier run's.

    Returns
    -------
    Resume

    Raises
    ------
    InputError
        No earlier run in ``out``, other settings, or a damaged state file.
    """
    from handtrack.io.append import trim_to_complete

    out = Path(out)
    sp = out / "summary.json"
    if not sp.is_file():
        raise InputError("nothing to resume: no summary.json (track without --resume)", out,
                         "--resume")
    try:
        summary = json.loads(sp.read_text(encoding="utf-8"))
    except ValueError:
        raise InputError("not valid JSON; track again without --resume", sp) from None
    diff = _differences(_same_fields(summary), _same_fields(info))
    if diff:
        raise InputError(f"cannot resume with other settings than the run's ({diff[0]}"
                         f"{f', and {len(diff) - 1} more' if len(diff) > 1 else ''})", sp)
    if summary.get("complete") is True:
        return Resume(True, int(summary.get("frames", 0)), None, summary)
    state = load_checkpoint(out)
    joints, poses = out / "joints.csv", out / "poses.csv"
    last_j = trim_to_complete(joints, group_size=21) if joints.is_file() else None
    last_p = trim_to_complete(poses) if poses.is_file() else None
    if state is None:   # killed before the first frame's state: start again
        for path in (joints, poses):
            if path.is_file():
                _drop_after(path, -1)
        return Resume(False, 0, None, summary)
    frame = state["frame"]
    if last_j is None or last_p is None or min(last_j, last_p) < frame:
        raise InputError(f"the saved state is after frame {frame} but the tables end before "
                         "it; track again without --resume", out)
    _drop_after(joints, frame)
    _drop_after(poses, frame)
    return Resume(False, frame + 1, state["tracker"], summary)
