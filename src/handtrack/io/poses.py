"""Generic CSV tables (the tracker's poses, per-frame statistics...).

:func:`write_table_csv` writes a header and rows atomically, numbers with the
shortest text that reads back exactly; :func:`read_table_csv` reads one back
as text. The joint tables of the spec have their own reader and writer in
:mod:`handtrack.io.joints`.
"""

from __future__ import annotations

import csv
import io
import math
from numbers import Integral, Real
from pathlib import Path

import numpy as np

from handtrack.errors import InputError
from handtrack.io.atomic import atomic_write_text

__all__ = ["format_value", "read_table_csv", "read_table_lines", "write_table_csv"]


def format_value(value) -> str:
    """One CSV cell.

    ``None`` and NaN are empty; ints as ints; other reals with the shortest
    text that reads back as the same float64 (``repr``); ``inf`` as ``inf``;
    anything else with ``str``.
    """
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, Integral):
        return str(int(value))
    if isinstance(value, Real):
        x = float(value)
        if math.isnan(x):
            return ""
        return repr(x)
    return str(value)


def write_table_csv(path, header, rows) -> Path:
    """Write a CSV table atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The destination file (folder created if needed).
    header : sequence of str
        Column names.
    rows : iterable of sequences, or 2-D array
        One sequence of ``len(header)`` values per row, each written with
        :func:`format_value` (None/NaN empty, floats exact).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        When a row does not have ``len(header)`` values.
    """
    header = [str(h) for h in header]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    n = len(header)
    for i, row in enumerate(rows):
        cells = [format_value(v) for v in row]
        if len(cells) != n:
            raise ValueError(f"row {i} has {len(cells)} values, the header has {n}")
        w.writerow(cells)
    return atomic_write_text(path, buf.getvalue())


def read_table_csv(path, required=()) -> tuple[list[str], list[list[str]]]:
    """Read a CSV table as text.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    required : sequence of str
        Columns that must be in the header.

    Returns
    -------
    header : list of str
    rows : list of list of str
        Each of ``len(header)`` cells (blank lines skipped).

    Raises
    ------
    InputError
        When the file is missing or empty, a required column is missing, a
        column name repeats, or a row has the wrong number of cells (the
        message names the line).
    """
    header, rows, _ = read_table_lines(path, required)
    return header, rows


def read_table_lines(path, required=(), prefix=()) -> tuple[list[str], list[list[str]],
                                                             list[int]]:
    """As :func:`read_table_csv`, also returning each row's line number (1-based).

    ``prefix``: columns the header must start with, in this order.
    """
    path = Path(path)
    text = _read_text(path)
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise InputError("empty file (expected a header line)", path, "line 1") from None
    except csv.Error as exc:
        raise InputError(f"not valid CSV: {exc}", path, "line 1") from None
    header = [h.strip() for h in header]
    if prefix and tuple(header[:len(prefix)]) != tuple(prefix):
        raise InputError(f"the header must start with {','.join(prefix)}, got "
                         f"{','.join(header[:len(prefix)])!r}", path, "line 1")
    for i, h in enumerate(header):
        if not h:
            raise InputError(f"column {i + 1} of the header has no name", path, "line 1")
    for i, h in enumerate(header):
        if h in header[:i]:
            raise InputError(f"column {h!r} appears twice in the header", path, "line 1")
    for r in required:
        if r not in header:
            raise InputError(f"no column {r!r} in the header", path, "line 1")
    rows, lines = [], []
    try:
        for row in reader:
            if not row:
                continue
            if len(row) != len(header):
                raise InputError(f"{len(row)} values, the header has {len(header)} columns",
                                 path, f"line {reader.line_num}")
            rows.append(row)
            lines.append(reader.line_num)
    except csv.Error as exc:
        raise InputError(f"not valid CSV: {exc}", path, f"line {reader.line_num}") from None
    return header, rows, lines


def _read_text(path: Path) -> str:
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            return f.read()
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except IsADirectoryError:
        raise InputError("is a folder, expected a CSV file", path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", path) from None
    except UnicodeDecodeError:
        raise InputError("not a text file (expected CSV)", path) from None
