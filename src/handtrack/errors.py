"""Errors the user can act on.

Every reader and command raises :class:`InputError` for bad input: a one-line
message naming the file, the field and what is wrong. The command line turns
it into that line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import os


class InputError(Exception):
    """Bad input from the user: a file, a field or a value that is wrong.

    Parameters
    ----------
    message : str
        What is wrong, in one line.
    path : str or os.PathLike, optional
        The file concerned; prefixed to the message.
    field : str, optional
        The field of the file concerned (``cameras.cam0.K``), after the path.
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None,
                 field: str | None = None):
        self.path = None if path is None else os.fspath(path)
        self.field = field
        self.detail = message
        parts = []
        if self.path is not None:
            parts.append(self.path)
        if field:
            parts.append(field)
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)
