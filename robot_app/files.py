"""Reading input files with errors that name the file."""

from __future__ import annotations

import os
from pathlib import Path

from robot_app.errors import RobotAppError


def read_text(path: str | os.PathLike[str], error: type[RobotAppError], what: str) -> str:
    """The UTF-8 text of ``path``; a missing or unreadable file raises ``error`` naming
    the file and ``what`` it was meant to be (e.g. "map file")."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what} ({exc})") from None


def read_json(path: str | os.PathLike[str], error: type[RobotAppError], what: str):
    """The parsed JSON of ``path``; unreadable or invalid JSON raises ``error`` naming
    the file."""
    import json

    try:
        return json.loads(read_text(path, error, what))
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON ({exc})") from None
