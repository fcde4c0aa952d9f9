"""A ``handtrack track`` killed with SIGKILL keeps its finished frames; --resume ends it
with the joints of an uninterrupted run."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from handtrack.cli import main
from handtrack.io.joints import read_joints
from handtrack.synth.synthesize import synthesize

FRAMES = 16
SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture(scope="module")
def depth_seq(tmp_path_factory):
    return synthesize(tmp_path_factory.mktemp("resume") / "seq", motion="open_close",
                      frames=FRAMES, seed=3, images=False, clouds=True, masks=False,
                      progress=False)


def _rows(path):
    return list(csv.reader(io.StringIO(path.read_text())))


def _without_timings(path):
    rows = _rows(path)
    timed = {rows[0].index("time_ms"), rows[0].index("source_ms")}
    return [[c for k, c in enumerate(r) if k not in timed] for r in rows]


def _frames_on_disk(path) -> int:
    try:
        return max(0, path.read_text().count("\n") - 1)
    except FileNotFoundError:
        return 0


def test_a_killed_run_keeps_its_frames_and_resume_gives_the_uninterrupted_joints(
        depth_seq, tmp_path):
    full = tmp_path / "full"
    res = CliRunner().invoke(main, ["track", str(depth_seq), "--out", str(full)])
    assert res.exit_code == 0, res.output

    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=SRC)
    proc = subprocess.Popen([sys.executable, "-m", "handtrack.cli", "track", str(depth_seq),
                             "--out", str(out)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while _frames_on_disk(out / "poses.csv") < 5 and proc.poll() is None:
            assert time.monotonic() < deadline, "the run wrote no frames in 120 s"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it was killed"
    # every frame finished before the kill is on disk, and the summary says it is not complete
    seen = _frames_on_disk(out / "poses.csv")
    assert 5 <= seen < FRAMES
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    frames, _, _ = read_joints(out / "joints.csv") if (
        _frames_on_disk(out / "joints.csv") % 21 == 0) else (None, None, None)
    if frames is not None:
        assert list(frames) == list(range(len(frames)))

    res = CliRunner().invoke(main, ["track", str(depth_seq), "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    assert "resuming" in res.output
    # byte for byte the uninterrupted run's joints; the poses too, but for the timings
    assert (out / "joints.csv").read_text() == (full / "joints.csv").read_text()
    assert _without_timings(out / "poses.csv") == _without_timings(full / "poses.csv")
    summary = json.loads((out / "summary.json").read_text())
    theirs = json.loads((full / "summary.json").read_text())
    assert summary["complete"] is True and summary["resumed_from"] <= seen
    for key in ("frames", "frames_fitted", "points_per_frame", "mean_confidence",
                "frames_escaped", "frames_lost"):
        assert summary[key] == theirs[key], key
    # a complete run resumes to nothing
    again = CliRunner().invoke(main, ["track", str(depth_seq), "--out", str(out), "--resume"])
    assert again.exit_code == 0 and (out / "joints.csv").read_text() == \
        (full / "joints.csv").read_text()


def test_resume_refuses_other_settings_and_a_folder_without_a_run(depth_seq, tmp_path):
    res = CliRunner().invoke(main, ["track", str(depth_seq), "--out", str(tmp_path / "none"),
                                    "--resume"])
    assert res.exit_code == 2 and "nothing to resume" in res.output
    out = tmp_path / "o"
    (out).mkdir()
    (out / "summary.json").write_text(json.dumps({"complete": False, "sequence": str(depth_seq),
                                                  "settings": {"d_max": 80.0}}))
    res = CliRunner().invoke(main, ["track", str(depth_seq), "--out", str(out), "--resume"])
    assert res.exit_code == 2 and "cannot resume with other settings" in res.output
    assert "Traceback" not in res.output


def test_resume_takes_the_sequence_by_another_path(depth_seq, tmp_path, monkeypatch):
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["track", str(depth_seq), "--out", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    summary["complete"] = False      # as if stopped: the state file is gone, so it starts again
    (out / "summary.json").write_text(json.dumps(summary))
    monkeypatch.chdir(depth_seq.parent)
    res = CliRunner().invoke(main, ["track", f"./{depth_seq.name}/", "--out", str(out),
                                    "--resume", "--max-iter", "10"])
    assert res.exit_code == 0, res.output
    assert json.loads((out / "summary.json").read_text())["complete"] is True


def test_states_are_saved_after_the_first_frame_then_at_most_every_interval(tmp_path):
    import pickle
    import types

    from handtrack.pipeline.resume import Checkpoints

    now = [0.0]
    cp = Checkpoints(tmp_path, every_s=0.5, clock=lambda: now[0])
    tracker = types.SimpleNamespace(hand=None, note="state")
    saved = []
    for frame in range(10):
        now[0] = 0.2 * frame                  # 5 frames a second
        saved.append(cp.after(frame, tracker))
    # frames 0, 3 (0.6 s), 6 (1.2 s), 9 (1.8 s)
    assert [f for f, s in enumerate(saved) if s] == [0, 3, 6, 9] and cp.saved == 4
    raw = pickle.loads((tmp_path / "tracker_state.pkl").read_bytes())
    assert raw["frame"] == 9 and raw["tracker"]["note"] == "state"
