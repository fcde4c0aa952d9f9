"""The simulated 30 fps rig and depth camera: drops and latency measured and reported honestly."""

import io
import json
import time

import numpy as np
import pytest

from handtrack.pipeline.live import StatusLine, run_live
from handtrack.pipeline.source_simulated import SimulatedSource


def _run(sim, out):
    seen = []
    t0 = time.perf_counter()

    def on_result(r):
        # the latency as the caller measures it: from the frame's release by the camera
        seen.append((r.frame, r.timings["latency"],
                     (time.perf_counter() - sim.release_times[r.frame]) * 1e3, r))
        if time.perf_counter() - t0 > 2.5 and not hasattr(sim, "written"):
            # the results are on disk while the run goes (flushed every second)
            sim.written = json.loads((out / "summary.json").read_text())

    summary = run_live(sim, out, status=StatusLine(io.StringIO()), on_result=on_result)
    return summary, seen


def _check_honest(sim, summary, seen):
    assert summary["delivered"] == len(sim)
    assert summary["processed"] == len(seen) == summary["frames"]
    assert summary["processed"] + summary["dropped"] == summary["delivered"]
    assert all(t is not None for t in sim.release_times)          # every frame was released
    frames = [f for f, *_ in seen]
    assert frames == sorted(set(frames))                           # newest first, no repeats
    for _, reported, measured, r in seen:
        assert reported <= measured   # measured by the caller a moment after it is reported
        assert reported >= r.timings["reconstruct"] + r.timings["fit"]   # covers the work
    lat = [rep for _, rep, _, _ in seen]
    assert summary["median_latency_ms"] == pytest.approx(np.median(lat))
    # How fast the tracker keeps up (drops after the start, median latency, how long a
    # frame waits for the tracker) depends on the machine and its load: measured by
    # benchmarks/bench_live.py, not asserted here.


def test_simulated_depth_camera_is_tracked_as_it_comes(tmp_path):
    sim = SimulatedSource("depth", frames=10, deliver=120, depth_size=(160, 120))
    # released at t0 + k / 30
    summary, seen = _run(sim, tmp_path / "out")
    t = np.array(sim.release_times)
    assert np.all(t - t[0] >= np.arange(len(t)) / 30.0 - 1e-4)
    _check_honest(sim, summary, seen)
    # after the first frame (the hand found in the whole cloud, about a second) frames go
    # on being tracked (bench_live.py: 6 of 102 frames dropped at load 9)
    after = summary["delivered"] - summary["delivered_starting"]
    assert after > 40 and summary["processed"] > 10
    err = [np.linalg.norm(r.joints - sim.truth[f], axis=1).mean() for f, *_, r in seen
           if r.fitted]
    assert len(err) == len(seen) and np.median(err) < 6.0
    assert sim.written["complete"] is False and 1 <= sim.written["frames"] < summary["frames"]


def test_simulated_frames_are_those_of_the_synthesised_sequence(tmp_path):
    import cv2

    from handtrack.cloud.ply import read_cloud
    from handtrack.synth.synthesize import synthesize

    # one random stream draws the noise of every view in turn: one sequence per kind
    seq = synthesize(tmp_path / "seq", "count", frames=2, seed=4, images=True,
                     image_size=(160, 120), masks=False)
    dseq = synthesize(tmp_path / "dseq", "count", frames=2, seed=4, images=False, clouds=True,
                      cloud_size=(80, 60))
    stereo = SimulatedSource("stereo", frames=2, motion="count", seed=4, image_size=(160, 120))
    depth = SimulatedSource("depth", frames=2, motion="count", seed=4, depth_size=(80, 60))
    assert stereo.kind == "images" and depth.kind == "clouds"
    for fr in stereo._delivered():
        for cam in ("cam0", "cam1"):
            png = cv2.imread(str(seq / cam / f"{fr.index:06d}.png"), cv2.IMREAD_UNCHANGED)
            np.testing.assert_array_equal(fr.images[cam], png)
    for fr in depth._delivered():
        P, C = read_cloud(dseq / "clouds" / f"{fr.index:06d}.ply")
        np.testing.assert_allclose(fr.points, P, atol=1e-3)
        np.testing.assert_array_equal(fr.colours, C)
    np.testing.assert_allclose(stereo.truth, depth.truth)


def test_simulated_stereo_pair_reports_its_drops(tmp_path):
    sim = SimulatedSource("stereo", frames=4, deliver=45, image_size=(320, 240))
    summary, seen = _run(sim, tmp_path / "out")
    _check_honest(sim, summary, seen)
    assert summary["processed"] >= 2
    assert summary["fps"] == pytest.approx(summary["processed"] / summary["wall_s"], rel=0.05)


def test_live_command_on_the_simulated_depth_camera(tmp_path):
    from click.testing import CliRunner

    from handtrack.cli import main

    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["live", "--simulate", "depth", "--frames", "3",
                                    "--seconds", "1", "--preview", "--port", "0",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "preview: http://127.0.0.1:" in res.output
    lines = res.output.strip().splitlines()
    assert lines[1].startswith("frame ")          # one status line (not a terminal)
    s = json.loads((out / "summary.json").read_text())
    assert s["live_source"] == "simulated depth" and s["delivered"] == 30
    assert s["complete"] is True and s["stopped_by"] == "end"
    assert lines[-1].startswith(f"end: tracked {s['processed']} of 30 frames delivered "
                                f"({s['dropped']} dropped)")


def test_status_line_in_place_on_a_terminal_and_now_and_then_in_a_log():
    log = io.StringIO()
    st = StatusLine(log, every_s=60.0, tty=False)
    for k in range(5):
        st.show(f"frame {k}")
    assert log.getvalue() == "frame 0\n"              # the first at once, then every 60 s
    st.show("frame 9", force=True)
    assert log.getvalue().splitlines() == ["frame 0", "frame 9"]
    term = io.StringIO()
    st = StatusLine(term, tty=True)
    st.show("frame 10 long")
    time.sleep(0.11)
    st.show("frame 11")
    st.end()
    assert term.getvalue() == "\rframe 10 long\rframe 11     \n"   # rewritten over itself


@pytest.mark.parametrize("full_frame", [False, True])
def test_live_command_full_frame_keeps_the_whole_view(tmp_path, full_frame):
    from click.testing import CliRunner

    from handtrack.cli import main

    out = tmp_path / "out"
    args = ["live", "--simulate", "stereo", "--frames", "3", "--size", "320x240",
            "--every-frame", "--out", str(out)] + (["--full-frame"] if full_frame else [])
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())
    assert s["processed"] == 3 and s["full_frame"] is full_frame
    # the first frame finds the hand in the whole view; then the region (a frame whose fit
    # asks for a re-initialisation is done in the whole view again), unless asked
    if full_frame:
        assert s["frames_in_region"] == 0
    else:
        assert 1 <= s["frames_in_region"] <= 2
