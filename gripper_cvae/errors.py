"""The one exception type for user mistakes (bad gripper folders, bad assets, bad options).

The CLI catches :class:`GripperError` and prints its message without a traceback, so
every message must say where the problem is (file, field, value) and how to fix it.
"""

from __future__ import annotations

from pathlib import Path


class GripperError(Exception):
    """A problem the user can fix: the message names the file/field and the fix."""

    def __init__(self, message: str, file: str | Path | None = None, field: str | None = None):
        where = ""
        if file is not None:
            where = f"{file}"
            if field:
                where += f", field '{field}'"
            where += ": "
        elif field:
            where = f"field '{field}': "
        super().__init__(where + message)
        self.file = None if file is None else Path(file)
        self.field = field
