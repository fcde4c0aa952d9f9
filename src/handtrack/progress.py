"""Progress of long work: items done, rate, time left.

On a terminal, one line redrawn in place. When the stream is not a terminal
(CI, a pipe, a file, a batch job) it is quiet unless ``log_every`` asks for a
plain line every so many seconds (and one at the last item): the commands ask
(:func:`log_every`: 5 s, or ``HANDTRACK_LOG_EVERY_S``), so a log shows the work
moving without a line per item. :func:`compile_notice` says, once, when the
first run will compile the numba kernels.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from pathlib import Path

__all__ = ["Progress", "log_every", "compile_notice", "numba_cache_is_cold"]


def log_every() -> float:
    """Seconds between the log lines of the commands' progress: 5, or ``HANDTRACK_LOG_EVERY_S``."""
    try:
        return float(os.environ.get("HANDTRACK_LOG_EVERY_S", "5"))
    except ValueError:
        return 5.0


def _text(note) -> str:
    """A progress note: the str itself, or what a callable note gives."""
    return note() if callable(note) else note


class Progress:
    """A progress display.

    Parameters
    ----------
    total : int or None
        Items to do (frames); None when unknown.
    label : str
        What is being done (``"tracking"``).
    unit : str
        The items' name, for the rate (``"frames"`` -> ``"12.3 fps"``, else
        ``"<unit>/s"``).
    stream : file, optional
        Where to write; ``sys.stderr`` by default.
    enabled : bool, optional
        False: nothing is written. Default: on (a redrawn line on a terminal;
        elsewhere the log lines when ``log_every`` is given).
    log_every : float, optional
        When ``stream`` is not a terminal: write a whole line
        (``tracking: 120/400 frames, 3.1 fps, 90 s left``) at most every this
        many seconds, and one at the last item; its rate and time left are
        those of the interval since the line before (a first item that
        compiles does not skew them). None: quiet in a log.
    done : int
        Items already done (a resumed run), counted in ``done`` and ``total``
        but not in the rate.

    Examples
    --------
    >>> with Progress(len(frames), "tracking") as p:
    ...     for f in frames:
    ...         work(f)
    ...         p.advance()
    """

    def __init__(self, total: int | None, label: str, unit: str = "frames", stream=None,
                 enabled: bool | None = None, log_every: float | None = None, done: int = 0):
        self.total = None if total is None else int(total)
        self.label = label
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.log_every = log_every
        self.enabled = enabled is not False and (self.tty or log_every is not None)
        self.done = int(done)
        self._start_done = self.done
        self._t0 = time.perf_counter()
        self._last = self._t0 if not self.tty else 0.0
        self._last_done = self.done
        self._wrote = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    @property
    def rate(self) -> float:
        """Items per second so far (this run's)."""
        dt = time.perf_counter() - self._t0
        return (self.done - self._start_done) / dt if dt > 0 else 0.0

    def _line(self, note: str = "", rate: float | None = None) -> str:
        rate = self.rate if rate is None else rate
        unit = "fps" if self.unit == "frames" else f"{self.unit}/s"
        if self.total is None:
            return f"{self.label}: {self.done} {self.unit}, {rate:.1f} {unit} {note}".rstrip()
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        left_txt = f"{left:.0f} s left" if math.isfinite(left) else "time left unknown"
        return (f"{self.label}: {self.done}/{self.total} {self.unit}, {rate:.1f} {unit}, "
                f"{left_txt} {note}").rstrip()

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed pipe: progress is not worth a crash
            self.enabled = False
        self._wrote = True

    def advance(self, n: int = 1, note="") -> None:
        """Count ``n`` more items done; redraw (terminal, at most 10 times a second) or
        write a log line (every ``log_every`` seconds, and at the last item).

        ``note`` is a str, or a callable giving one, called only when a line
        is written (a note that costs something to make, e.g. medians)."""
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        finished = self.total is not None and self.done >= self.total
        if self.tty:
            if now - self._last < 0.1 and not finished:
                return
            self._last = now
            self._write("\r" + self._line(_text(note))[:120].ljust(80))
        elif now - self._last >= self.log_every or finished:
            # the rate of the last interval: the first items' (compiling) do not skew it
            rate = (self.done - self._last_done) / (now - self._last) if now > self._last \
                else None
            self._last, self._last_done = now, self.done
            self._write(self._line(_text(note), rate) + "\n")

    def close(self) -> None:
        """End the display (the terminal's line)."""
        if self.enabled and self.tty and self._wrote:
            self._write("\n")
        self.enabled = False


#: The modules whose numba kernels the tracking compiles on its first run.
_KERNEL_MODULES = ("model/kernels.py", "model/constraints.py", "fit/lm.py", "fit/energy.py",
                   "cloud/nearest.py")


def _cache_dirs(source: Path) -> list[Path]:
    """Where numba may cache the kernels of ``source``: NUMBA_CACHE_DIR when set, else
    the module's __pycache__, else (not writable) the user's cache folder."""
    folder = source.parent.resolve()
    # numba's subfolder of a cache root: <folder name>_<sha1 of the folder's path>
    sub = f"{folder.name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        return [Path(root) / sub]
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    return [folder / "__pycache__", user / sub]


def numba_cache_is_cold(package_dir=None) -> bool:
    """Whether the first run will compile numba kernels (none cached yet).

    For each kernel module of the package, numba's index file
    (``<module>.*.nbi``, beside it in ``__pycache__``, or where numba keeps it
    under ``$NUMBA_CACHE_DIR`` or the user's cache) must exist and be at
    least as new as the module's source (an edited module compiles again). A
    folder without those modules: any index file beside its modules or under
    ``$NUMBA_CACHE_DIR`` counts.
    """
    root = Path(package_dir) if package_dir is not None else Path(__file__).resolve().parent
    sources = [root / rel for rel in _KERNEL_MODULES if (root / rel).is_file()]
    if not sources:
        if any(root.glob("*/__pycache__/*.nbi")) or any(root.glob("__pycache__/*.nbi")):
            return False
        cache = os.environ.get("NUMBA_CACHE_DIR")
        return not (cache and any(Path(cache).rglob("*.nbi")))
    for src in sources:
        try:
            mtime = src.stat().st_mtime
            fresh = any(p.stat().st_mtime >= mtime for folder in _cache_dirs(src)
                        for p in folder.glob(f"{src.stem}.*.nbi"))
        except OSError:
            fresh = False
        if not fresh:
            return True
    return False


def compile_notice(package_dir=None) -> str | None:
    """The line to print once before the first run's work; None when the kernels are cached."""
    if not numba_cache_is_cold(package_dir):
        return None
    return ("first run: compiling the numba kernels (about a minute, once; "
            "later runs load them from the cache)")
