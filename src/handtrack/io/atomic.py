"""Atomic writes: a file is either the old one or the complete new one.

Every writer of the project goes through these helpers: the data goes to a
temporary file in the destination's folder (same file system), which then
replaces the destination with :func:`os.replace`. A reader never sees a
half-written file, and an error while writing leaves the destination as it was
and removes the temporary file.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

__all__ = ["atomic_open", "atomic_write_bytes", "atomic_write_text"]


def _open_temp(dest: Path) -> tuple[int, Path]:
    """Create a new temporary file next to ``dest``; return (fd, path).

    ``os.open`` with mode 0o666 lets the umask decide the permissions, as for
    a file made by ``open(dest, 'w')`` (``tempfile`` would make it 0o600).
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        tmp = dest.with_name(f".{dest.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 32 random bits
            continue


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", encoding: str | None = "utf-8",
                newline: str | None = None):
    """Open ``path`` for writing, atomically.

    Use as a context manager; the file appears under its name only when the
    block ends without an exception. The parent folder is created if needed.

    Parameters
    ----------
    path : str or os.PathLike
        The destination file.
    mode : {'w', 'wb'}
        Text or binary.
    encoding : str, optional
        Text encoding (text mode only).
    newline : str, optional
        As for :func:`open` (text mode only); ``''`` for the :mod:`csv` module.

    Yields
    ------
    file object
        Writable file, to be written and not closed by the caller.

    Examples
    --------
    >>> with atomic_open(tmp / "a.txt") as f:   # doctest: +SKIP
    ...     f.write("hello\\n")
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _open_temp(dest)
    try:
        if mode == "wb":
            f = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding=encoding, newline=newline)
    except BaseException:
        os.close(fd)
        _remove(tmp)
        raise
    try:
        with f:
            yield f
        os.replace(tmp, dest)
    except BaseException:
        _remove(tmp)
        raise


def _remove(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (newlines written as given).

    Parameters
    ----------
    path : str or os.PathLike
        The destination file; its folder is created if needed.
    text : str
        The whole content.
    encoding : str
        Text encoding.

    Returns
    -------
    Path
        ``path``.
    """
    with atomic_open(path, "w", encoding=encoding, newline="") as f:
        f.write(text)
    return Path(path)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The destination file; its folder is created if needed.
    data : bytes-like
        The whole content.

    Returns
    -------
    Path
        ``path``.
    """
    with atomic_open(path, "wb") as f:
        f.write(data)
    return Path(path)
