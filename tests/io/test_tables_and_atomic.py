"""Generic CSV tables and atomic writes."""

from __future__ import annotations

import csv
import os
import stat

import numpy as np
import pytest

from handtrack.errors import InputError
from handtrack.io.atomic import atomic_open, atomic_write_bytes, atomic_write_text
from handtrack.io.poses import format_value, read_table_csv, write_table_csv


def test_table_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    values = rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-12, 12, size=(50, 3))
    rows = [[i, f"name,{i}", *v] for i, v in enumerate(values)]
    rows[3][2] = np.nan
    rows[4][3] = None
    p = write_table_csv(tmp_path / "poses.csv", ["frame", "label", "a", "b", "c"], rows)
    header, got = read_table_csv(p, required=["frame", "a"])
    assert header == ["frame", "label", "a", "b", "c"]
    assert [r[1] for r in got] == [f"name,{i}" for i in range(50)]  # quoted, not split
    assert got[3][2] == "" and got[4][3] == ""
    back = np.array([[float(c) if c else np.nan for c in r[2:]] for r in got])
    expect = values.copy()
    expect[3, 0] = np.nan
    expect[4, 1] = np.nan
    np.testing.assert_array_equal(back, expect)  # bit-exact, NaN where empty


def test_format_value():
    assert format_value(np.int64(7)) == "7"
    assert format_value(np.float32(0.1)) == repr(float(np.float32(0.1)))
    assert format_value(float("inf")) == "inf"
    assert format_value(True) == "true"
    assert format_value("a") == "a"


def test_table_ragged_row_refused_and_nothing_written(tmp_path):
    with pytest.raises(ValueError, match="row 1 has 1 values, the header has 2"):
        write_table_csv(tmp_path / "t.csv", ["a", "b"], [[1, 2], [3]])
    assert list(tmp_path.iterdir()) == []


def test_read_table_errors(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("a,b\n1,2\n3\n")
    with pytest.raises(InputError, match="1 values, the header has 2 columns") as e:
        read_table_csv(p)
    assert e.value.field == "line 3" and e.value.path == str(p)
    p.write_text("a,a\n1,2\n")
    with pytest.raises(InputError, match="appears twice"):
        read_table_csv(p)
    p.write_text("a,b\n")
    with pytest.raises(InputError, match="no column 'frame'"):
        read_table_csv(p, required=["frame"])


def test_atomic_write_replaces_and_keeps_umask_permissions(tmp_path):
    p = tmp_path / "new" / "f.txt"
    atomic_write_text(p, "one\r\ntwo\n")
    assert p.read_bytes() == b"one\r\ntwo\n"  # newlines as given
    atomic_write_bytes(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    assert sorted(x.name for x in p.parent.iterdir()) == ["f.txt"]


def test_atomic_open_error_keeps_old_file_and_removes_temp(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_open(p, "w", newline="") as f:
        csv.writer(f).writerow(["new", "half"])
        f.flush()
        assert len(list(tmp_path.iterdir())) == 2  # the temp file sits next to it
        raise RuntimeError("disk full")
    assert p.read_text() == "old\n"
    assert [x.name for x in tmp_path.iterdir()] == ["f.csv"]
