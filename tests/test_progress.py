"""Progress: quiet in a log unless asked, a plain line every few seconds when asked; the
first-run compile notice."""

import io

from handtrack.progress import Progress, compile_notice, numba_cache_is_cold


class _Clock:
    def __init__(self, monkeypatch):
        self.t = 0.0
        monkeypatch.setattr("handtrack.progress.time.perf_counter", lambda: self.t)


def test_log_lines_every_few_seconds_when_not_a_terminal(monkeypatch):
    clock = _Clock(monkeypatch)
    quiet, log = io.StringIO(), io.StringIO()
    with Progress(10, "tracking", stream=quiet) as p:
        for _ in range(10):
            clock.t += 1.0
            p.advance()
    assert quiet.getvalue() == ""  # a log without log_every stays clean
    with Progress(10, "tracking", stream=log, log_every=3.0) as p:
        for _ in range(10):
            clock.t += 1.0
            p.advance(note="conf 0.90")
    lines = log.getvalue().splitlines()
    # at 3, 6, 9 s (3, 6, 9 frames) and the last frame; no carriage returns
    assert [ln.split(",")[0] for ln in lines] == ["tracking: 3/10 frames", "tracking: 6/10 frames",
                                                 "tracking: 9/10 frames",
                                                 "tracking: 10/10 frames"]
    assert lines[0] == "tracking: 3/10 frames, 1.0 fps, 7 s left conf 0.90"
    assert "\r" not in log.getvalue()
    off = io.StringIO()
    with Progress(3, "x", stream=off, enabled=False, log_every=0.0) as p:
        p.advance(3)
    assert off.getvalue() == ""


def test_a_callable_note_is_made_only_for_the_lines_written(monkeypatch):
    clock = _Clock(monkeypatch)
    log, calls = io.StringIO(), []

    def note():
        calls.append(clock.t)
        return f"at {clock.t:.0f}"

    with Progress(10, "tracking", stream=log, log_every=4.0) as p:
        for _ in range(10):
            clock.t += 1.0
            p.advance(note=note)
    assert calls == [4.0, 8.0, 10.0]
    assert [ln.rsplit(" ", 2)[-2:] for ln in log.getvalue().splitlines()] == \
        [["at", "4"], ["at", "8"], ["at", "10"]]


def test_compile_notice_only_on_a_cold_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = tmp_path / "handtrack"
    (pkg / "model" / "__pycache__").mkdir(parents=True)
    assert numba_cache_is_cold(pkg)
    assert "compiling the numba kernels" in compile_notice(pkg)
    (pkg / "model" / "__pycache__" / "kernels.f-10.py311.nbi").write_bytes(b"")
    assert not numba_cache_is_cold(pkg) and compile_notice(pkg) is None
    cache = tmp_path / "nbcache"
    (cache / "x").mkdir(parents=True)
    (cache / "x" / "k.nbi").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    assert not numba_cache_is_cold(tmp_path / "empty")
