"""Reading calibration files: TOML, or the same keys in JSON (by the file's suffix).

The keys are documented formats that other tools write, so every reader checks names,
types and shapes and reports ``FILE: key: rule``.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from robot_app.errors import RobotAppError
from robot_app.files import read_text, write_atomic


class CalibrationError(RobotAppError):
    """A camera or foam calibration file is missing, malformed or inconsistent."""


def read_table(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The top-level table of a TOML (default) or JSON (``.json``) calibration file."""
    text = read_text(path, CalibrationError, "calibration file")
    try:
        doc = json.loads(text) if Path(path).suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CalibrationError(f"{path}: not valid {Path(path).suffix.lstrip('.') or 'TOML'}"
                               f" ({exc})") from None
    if not isinstance(doc, dict):
        raise CalibrationError(f"{path}: must hold a table of keys")
    return doc


class Fields:
    """Typed access to a calibration table; every read is remembered so that unknown keys
    can be reported."""

    def __init__(self, doc: dict[str, Any], where: str) -> None:
        self.doc = doc
        self.where = where
        self.used: set[str] = set()

    def _get(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.doc:
            if default is ...:
                raise CalibrationError(f"{self.where}: {key}: missing")
            return default
        return self.doc[key]

    def number(self, key: str, default: Any = ..., *, above: float | None = None,
               minval: float | None = None, maxval: float | None = None,
               why: str = "") -> float:
        v = self._get(key, default)
        if v is None:
            return v
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise CalibrationError(f"{self.where}: {key} = {v!r}: must be a finite number")
        if above is not None and not v > above:
            raise CalibrationError(f"{self.where}: {key} = {v}: must be above {above}")
        if minval is not None and v < minval:
            raise CalibrationError(f"{self.where}: {key} = {v}: must be at least {minval}")
        if maxval is not None and v > maxval:
            raise CalibrationError(f"{self.where}: {key} = {v}: must be at most {maxval}"
                                   + (f" ({why})" if why else ""))
        return float(v)

    def integer(self, key: str, *, above: int = 0) -> int:
        v = self._get(key)
        if isinstance(v, bool) or not isinstance(v, int) or not v > above:
            raise CalibrationError(f"{self.where}: {key} = {v!r}: must be an integer above "
                                   f"{above}")
        return int(v)

    def array(self, key: str, shape: tuple[int, ...] | None = None, default: Any = ...,
              ) -> np.ndarray:
        v = self._get(key, default)
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise CalibrationError(f"{self.where}: {key}: must be numbers") from None
        if arr.dtype == object or (shape is not None and arr.shape != shape):
            want = "x".join(map(str, shape)) if shape else "an array"
            raise CalibrationError(f"{self.where}: {key}: must be {want} numbers, got "
                                   f"shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise CalibrationError(f"{self.where}: {key}: must be finite numbers")
        return arr

    def text(self, key: str, default: Any = ...) -> str:
        v = self._get(key, default)
        if v is not None and not isinstance(v, str):
            raise CalibrationError(f"{self.where}: {key} = {v!r}: must be a string")
        return v

    def reject_unknown(self) -> None:
        extra = sorted(set(self.doc) - self.used)
        if extra:
            raise CalibrationError(f"{self.where}: unknown key(s) {', '.join(extra)} (known: "
                                   f"{', '.join(sorted(self.used))})")


def toml_value(v: Any) -> str:
    """A value as TOML text (numbers, strings, nested lists of numbers)."""
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float | np.floating | np.integer):
        return repr(float(v)) if isinstance(v, float | np.floating) else str(int(v))
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def write_toml(path: str | os.PathLike[str], items: dict[str, Any], header: str = "") -> Path:
    """Write a flat TOML table (atomically)."""
    path = Path(path)
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines += [f"{k} = {toml_value(v)}" for k, v in items.items()]
    if path.is_dir():
        raise CalibrationError(f"{path}: is a folder; give the file to write, such as "
                               f"{path / 'foam.toml'}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, ("\n".join(lines) + "\n").encode("utf-8"))
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path
