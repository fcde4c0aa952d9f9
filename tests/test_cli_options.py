"""Every option of the command line is checked (one line, status 2), --help shows the
defaults (the tracker's own), an unexpected error is one line (status 1), and no command
writes into the sequence it reads."""

from __future__ import annotations

import re

import numpy as np
import pytest
from click.testing import CliRunner

from handtrack.cli import main
from handtrack.cloud.ply import write_cloud
from handtrack.fit.tracker import TrackerSettings
from handtrack.io.sequence import write_sequence


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    """A 2-frame sequence of clouds (a box of points: enough to start a run)."""
    folder = tmp_path_factory.mktemp("cli") / "seq"
    rng = np.random.default_rng(0)
    for f in range(2):
        write_cloud(folder / "clouds" / f"{f:06d}.ply",
                    rng.uniform([-60, -60, 400], [60, 60, 450], (500, 3)))
    write_sequence({"fps": 30, "frames": 2, "side": "right"}, folder)
    return folder


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("args, option", [
    (["--max-iter", "-1"], "--max-iter"),
    (["--max-iter", "0"], "--max-iter"),
    (["-K", "1.5"], "-K"),
    (["--d-max", "0"], "--d-max"),
    (["--d-max", "abc"], "--d-max"),
    (["--max-points", "10"], "--max-points"),
    (["--smoothing", "-0.5"], "--smoothing"),
    (["--hold", "-0.1"], "--hold"),
    (["--unit", "inch"], "--unit"),
])
def test_bad_track_options_are_one_line_and_status_2(seq, tmp_path, args, option):
    res = _run("track", seq, "--out", tmp_path / "o", *args)
    assert res.exit_code == 2, res.output
    assert option in res.output and "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, option", [
    (["view", "OUT", "--every", "0"], "--every"),
    (["view", "OUT", "--spacing", "-1"], "--spacing"),
    (["view", "OUT", "--max-points", "0"], "--max-points"),
    (["export", "OUT", "--bvh", "x.bvh", "--fps", "0"], "--fps"),
    (["reconstruct", "SEQ", "--out", "R", "--depth", "900", "300"], "--depth"),
    (["reconstruct", "SEQ", "--out", "R", "--depth", "-5", "300"], "--depth"),
    (["skin", "--images", "a", "--masks", "b", "--out", "s.yaml", "--scale", "0"], "--scale"),
    (["synth", "--out", "S", "--frames", "0"], "--frames"),
])
def test_bad_options_of_other_commands_are_one_line_and_status_2(seq, tmp_path, args, option):
    args = [str(seq) if a == "SEQ" else str(tmp_path / a) if a in ("OUT", "R", "S") else a
            for a in args]
    res = _run(*args)
    assert res.exit_code == 2, res.output
    assert option in res.output and "Traceback" not in res.output


def test_help_shows_every_default_and_they_are_the_trackers():
    text = re.sub(r"\s+", " ", _run("track", "--help").output)
    s = TrackerSettings()
    for option, value in (("-K, --k", s.fit.K), ("--max-iter", s.fit.max_iter),
                          ("--d-max", s.d_max), ("--max-points", s.max_points),
                          ("--smoothing", s.smoothing), ("--hold", s.hold), ("--unit", "mm"),
                          ("--model", s.model),
                          ("--palm", s.palm_ellipsoids)):
        m = re.search(re.escape(option) + r" .*?\[default: ([^\];]+)[\];]", text)
        assert m, option
        shown = m.group(1).strip()
        if isinstance(value, (int, float)):
            assert float(shown) == value, (option, shown)
        else:
            assert shown == str(value), (option, shown)
    assert re.search(r"--robust / --no-robust .*?\[default: " +
                     ("robust" if s.fit.robust else "no-robust") + r"\]", text)


def test_an_unexpected_error_is_one_line_and_status_1_and_debug_shows_it(
        seq, tmp_path, monkeypatch):
    import handtrack.pipeline

    def broken(*args, **kwargs):
        raise RuntimeError("something inside broke\nsecond line")

    monkeypatch.setattr(handtrack.pipeline, "track_sequence", broken)
    monkeypatch.delenv("HANDTRACK_DEBUG", raising=False)
    res = _run("track", seq, "--out", tmp_path / "o")
    assert res.exit_code == 1
    assert res.output.strip().splitlines()[-1] == (
        "handtrack: error: RuntimeError: something inside broke (for the traceback: "
        "handtrack --debug ..., or HANDTRACK_DEBUG=1)")
    res = _run("--debug", "track", seq, "--out", tmp_path / "o")
    assert isinstance(res.exception, RuntimeError)
    monkeypatch.setenv("HANDTRACK_DEBUG", "1")
    assert isinstance(_run("track", seq, "--out", tmp_path / "o").exception, RuntimeError)


@pytest.mark.parametrize("command", ["track", "reconstruct"])
@pytest.mark.parametrize("where", ["SEQ", "SEQ/out", "SEQ/sequence.yaml/.."])
def test_an_output_folder_in_the_sequence_is_refused(seq, command, where):
    before = {p: p.read_bytes() for p in seq.rglob("*") if p.is_file()}
    out = where.replace("SEQ", str(seq))
    res = _run(command, seq, "--out", out)
    assert res.exit_code == 2, res.output
    assert "input folder" in res.output and "--out" in res.output
    assert {p: p.read_bytes() for p in seq.rglob("*") if p.is_file()} == before
    assert not (seq / "out").exists()


def test_a_sequence_inside_the_output_folder_is_allowed(tmp_path):
    from handtrack.pipeline.outputs import check_output_folder

    assert check_output_folder(tmp_path, tmp_path / "demo" / "sequence") == tmp_path
    # a sibling whose name starts like the sequence's is not inside it
    assert check_output_folder(tmp_path / "seq_out", tmp_path / "seq") == tmp_path / "seq_out"
