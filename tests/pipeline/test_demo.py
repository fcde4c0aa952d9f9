"""``handtrack demo`` on a smaller synthetic sequence: one pass through every stage."""

from __future__ import annotations

import json

from click.testing import CliRunner

from handtrack.cli import main
from handtrack.cloud.ply import read_cloud
from handtrack.pipeline.demo import VIEW_POINTS
from handtrack.synth.demo import DEMO_SEQUENCE


def test_the_demo_runs_every_stage_once_and_caches_its_sequence(tmp_path, monkeypatch):
    small = {"frames": 3, "n_cameras": 2, "image_size": [320, 240], "motion": "open_close"}
    for k, v in small.items():
        monkeypatch.setitem(DEMO_SEQUENCE, k, v)
    out = tmp_path / "demo"
    monkeypatch.setenv("HANDTRACK_LOG_EVERY_S", "0")   # a log line per frame (not a terminal)
    res = CliRunner().invoke(main, ["demo", "--out", str(out)])
    assert res.exit_code == 0, res.output
    # the output is not a terminal: progress comes as plain lines
    for line in ("synth open_close: 3/3 frames", "tracking: 1/3 frames", "tracking: 3/3 frames"):
        assert line in res.output, line
    assert "\r" not in res.output
    assert "synthesis " in res.output and "stereo reconstruction" in res.output
    summary = json.loads((out / "track" / "summary.json").read_text())
    assert summary["source"] == "images" and summary["frames_fitted"] == 3
    report = json.loads((out / "track" / "eval.json").read_text())
    assert report["frames_fitted"] == 3
    # a line per stage as it starts
    for stage in ("synthesis:", "stereo reconstruction and tracking:", "evaluation", "views:"):
        assert stage in res.output, stage
    # only the views' subsample of the stereo clouds is kept, not the full clouds
    assert not (out / "sequence" / "clouds").exists()
    kept = sorted((out / "track" / "clouds").iterdir())
    assert [p.name for p in kept] == ["000000.ply", "000001.ply", "000002.ply"]
    sizes = [len(read_cloud(p)[0]) for p in kept]
    assert max(sizes) == VIEW_POINTS, sizes
    for name in ("view.html", "overlay.mp4", "tracking.png"):
        assert (out / "track" / name).stat().st_size > 1000, name
    again = CliRunner().invoke(main, ["demo", "--out", str(out), "--keep-clouds"])
    assert again.exit_code == 0 and "synthesis (cached)" in again.output
    full = sorted((out / "sequence" / "clouds").iterdir())
    assert [p.name for p in full] == [p.name for p in kept]
    # whole clouds: none smaller than its subsample, and more in all (a region's cloud at
    # 320x240 on every second row can hold fewer than VIEW_POINTS: 5023 measured)
    full_sizes = [len(read_cloud(p)[0]) for p in full]
    assert all(f >= k for f, k in zip(full_sizes, sizes, strict=True))
    assert max(full_sizes) > VIEW_POINTS and sum(full_sizes) > sum(sizes)
    assert not (out / "track" / "clouds").exists()
    # a sequence whose skin colour was learnt with another demosaicing is made again
    stamp = json.loads((out / "sequence" / "demo.json").read_text())
    assert stamp["skin_demosaic"] == "opencv_bilinear"
    (out / "sequence" / "demo.json").write_text(json.dumps({**stamp,
                                                           "skin_demosaic": "anisotropic_hq"}))
    third = CliRunner().invoke(main, ["demo", "--out", str(out)])
    assert third.exit_code == 0 and "synthesis (cached)" not in third.output
    assert json.loads((out / "sequence" / "demo.json").read_text()) == stamp
