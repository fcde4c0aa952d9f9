"""YAML reading and field checks shared by the readers of :mod:`handtrack.io`.

Every check raises :class:`~handtrack.errors.InputError` with the file, the
field (dotted path, ``cameras.cam0.K``) and a one-line message.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import yaml

from handtrack.errors import InputError


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-5`` (no dot) as a float.

    PyYAML follows YAML 1.1, where ``1e-5`` is a string; people write it for
    distortion terms, so it is read as the number it looks like.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)$""", re.X),
    list("-+0123456789"),
)


def load_yaml(path, what: str) -> dict:
    """Read a YAML file whose top level is a mapping.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        What the file should be (``"sequence.yaml"``), for messages.

    Returns
    -------
    dict
    """
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.load(f, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except IsADirectoryError:
        raise InputError(f"is a folder, expected a {what} file", path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", path) from None
    except UnicodeDecodeError:
        raise InputError(f"not a text file (expected {what})", path) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InputError(f"not valid YAML: {problem}{where}", path) from None
    if not isinstance(data, dict):
        got = "an empty file" if data is None else f"a {type(data).__name__}"
        raise InputError(f"expected a YAML mapping of fields ({what}), got {got}", path)
    return data


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def join(field: str, key) -> str:
    """``join('cameras', 'cam0') == 'cameras.cam0'``."""
    return f"{field}.{key}" if field else str(key)


def require(data: dict, key: str, path, field: str = ""):
    """``data[key]``, or an InputError naming the missing field."""
    if key not in data or data[key] is None:
        raise InputError("missing", path, join(field, key))
    return data[key]


def mapping(value, path, field: str, name: str) -> dict:
    """Check that ``value`` is a mapping."""
    if not isinstance(value, dict):
        raise InputError(f"{name} must be a mapping, got {_describe(value)}", path, field)
    return value


def number(value, path, field: str, name: str) -> float:
    """A finite number (not a bool), as float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number, got {_describe(value)}", path, field)
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite, got {value}", path, field)
    return x


def positive(value, path, field: str, name: str) -> float:
    """A finite number > 0."""
    x = number(value, path, field, name)
    if x <= 0:
        raise InputError(f"{name} must be positive, got {value}", path, field)
    return x


def integer(value, path, field: str, name: str, minimum: int | None = None) -> int:
    """An int (not a bool, not a float), optionally >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{name} must be an integer, got {_describe(value)}", path, field)
    if minimum is not None and value < minimum:
        raise InputError(f"{name} must be >= {minimum}, got {value}", path, field)
    return int(value)


def choice(value, options, path, field: str, name: str):
    """One of ``options``."""
    if value not in options:
        shown = " | ".join("null" if o is None else str(o) for o in options)
        raise InputError(f"{name} must be one of {shown}, got {_describe(value)}", path, field)
    return value


def vector(value, n: int, path, field: str, name: str) -> np.ndarray:
    """A list of ``n`` finite numbers, as float array of shape (n,)."""
    if not isinstance(value, (list, tuple)):
        raise InputError(f"{name} must be a list of {n} numbers, got {_describe(value)}",
                         path, field)
    if len(value) != n:
        raise InputError(f"{name} must have {n} numbers, got {len(value)}", path, field)
    return np.array([number(v, path, field, f"{name}[{i}]") for i, v in enumerate(value)])


def matrix(value, rows: int, cols: int, path, field: str, name: str) -> np.ndarray:
    """A list of ``rows`` lists of ``cols`` finite numbers, shape (rows, cols)."""
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(r, (list, tuple)) for r in value):
        raise InputError(f"{name} must be {rows}x{cols} (a list of {rows} lists), "
                         f"got {_describe(value)}", path, field)
    lengths = {len(r) for r in value}
    if len(value) != rows or lengths != {cols}:
        if len(lengths) == 1:
            got = f"{len(value)}x{lengths.pop()}"
        elif not lengths:
            got = "an empty list"
        else:
            got = "rows of lengths " + ", ".join(str(len(r)) for r in value)
        raise InputError(f"{name} must be {rows}x{cols}, got {got}", path, field)
    return np.array([[number(v, path, field, f"{name}[{i}][{j}]") for j, v in enumerate(r)]
                     for i, r in enumerate(value)])


# --- writing ---------------------------------------------------------------------------

def fmt_float(x) -> str:
    """Shortest text that reads back as exactly ``x``, and as a float in YAML 1.1.

    ``1e-07`` is a string in YAML 1.1, so it is written ``1.0e-07``.
    """
    x = float(x)
    if x.is_integer() and abs(x) < 1e16:
        return repr(x)  # "30.0"
    text = repr(x)
    if "e" in text and "." not in text:
        text = text.replace("e", ".0e", 1)
    return text


def fmt_list(values) -> str:
    """``[1.0, 2.5]`` (flow style), each number as :func:`fmt_float`."""
    return "[" + ", ".join(fmt_float(v) for v in values) + "]"


def fmt_matrix(rows) -> str:
    """``[[1.0, 0.0], [0.0, 1.0]]``."""
    return "[" + ", ".join(fmt_list(r) for r in rows) + "]"


def fmt_str(text: str, flow: bool = False) -> str:
    """A YAML scalar that reads back as the string ``text`` (quoted only if needed).

    ``flow=True`` for a scalar inside ``[...]``, where ``,[]{}:`` need quotes too.
    """
    if "\n" not in text and "#" not in text and not (flow and any(c in text for c in ",[]{}:")):
        try:
            if yaml.load(text, Loader=_Loader) == text:
                return text
        except yaml.YAMLError:
            pass
    return json.dumps(text, ensure_ascii=False)  # a JSON string is a YAML double-quoted one


def dump_extra(extra: dict) -> str:
    """Unknown fields to keep, as block YAML ('' when empty)."""
    if not extra:
        return ""
    return yaml.safe_dump(extra, default_flow_style=False, sort_keys=False, allow_unicode=True)
