"""Progress of long work on a terminal: items done, rate, time left.

Quiet when the stream is not a terminal (CI, pipes, files), so logs stay clean.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress display.

    Parameters
    ----------
    total : int
        Items to do (frames).
    label : str
        What is being done (``"tracking"``).
    unit : str
        The items' name, for the rate (``"frames"`` -> ``"12.3 fps"`` shown as
        ``frames/s`` unless ``unit == "frames"``).
    stream : file, optional
        Where to write; ``sys.stderr`` by default.
    enabled : bool, optional
        Force on or off; by default on only when ``stream`` is a terminal.

    Examples
    --------
    >>> with Progress(len(frames), "tracking") as p:
    ...     for f in frames:
    ...         work(f)
    ...         p.advance()
    """

    def __init__(self, total: int, label: str, unit: str = "frames", stream=None,
                 enabled: bool | None = None):
        self.total = int(total)
        self.label = label
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.done = 0
        self._t0 = time.perf_counter()
        self._last = 0.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    @property
    def rate(self) -> float:
        """Items per second so far."""
        dt = time.perf_counter() - self._t0
        return self.done / dt if dt > 0 else 0.0

    def advance(self, n: int = 1, note: str = "") -> None:
        """Count ``n`` more items done and redraw (at most 10 times a second)."""
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and self.done < self.total:
            return
        self._last = now
        rate = self.rate
        unit = "fps" if self.unit == "frames" else f"{self.unit}/s"
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        msg = (f"\r{self.label}: {self.done}/{self.total} {self.unit}, {rate:.1f} {unit}"
               f", {left:.0f} s left {note}")
        self.stream.write(msg[:120].ljust(80))
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False
