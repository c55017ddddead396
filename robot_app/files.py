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


def write_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` so that a crash at any moment leaves either the old file
    or the new one: a temporary file beside it, fsynced, renamed over it, and the folder
    fsynced so the rename itself survives a power cut. Raises OSError."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    return path


def read_json(path: str | os.PathLike[str], error: type[RobotAppError], what: str):
    """The parsed JSON of ``path``; unreadable or invalid JSON raises ``error`` naming
    the file."""
    import json

    try:
        return json.loads(read_text(path, error, what))
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON ({exc})") from None
