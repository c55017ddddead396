"""The operator's line protocol: checking a raw line, parsing it, typed parameters, and a
dispatcher that turns every line into exactly one reply.

A line is ``NAME [WORD ...] [KEY=VALUE ...]``, case-insensitive, at most
:data:`MAX_LINE` bytes, UTF-8 without control characters. Replies are ``ok [data]`` or
``!! message``; asynchronous lines start with ``// ``. A handler returns the reply's data
(a string, or a structure sent as one line of JSON) or raises :class:`CommandError`.
"""

from __future__ import annotations

import json
import math
import unicodedata
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

MAX_LINE = 256          # bytes, without the line end
_REQUIRED = object()


class CommandError(Exception):
    """A line the robot refuses; the text is the reply after ``!! ``."""


def check_line(raw: bytes) -> str:
    """The text of one raw line (without its ``\\n``), or CommandError saying what is
    wrong with it: too long, not UTF-8, or holding control characters."""
    if raw.endswith(b"\r"):
        raw = raw[:-1]
    if len(raw) > MAX_LINE:
        raise CommandError(f"line of {len(raw)} bytes: at most {MAX_LINE} bytes a line")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CommandError(f"line is not UTF-8 text (byte {raw[exc.start]:#04x} at "
                           f"column {exc.start + 1})") from None
    for i, ch in enumerate(text):
        if ch == "\t":
            continue
        if unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn"):
            raise CommandError(f"line has control character U+{ord(ch):04X} at column "
                               f"{i + 1}")
    return text.replace("\t", " ")


@dataclass
class Command:
    """A parsed line: the command name and words upper-cased, parameters by upper-cased
    key with their values as typed."""

    line: str
    name: str
    words: list[str] = field(default_factory=list)
    params: dict[str, str] = field(default_factory=dict)

    def _raw(self, key: str, default: Any) -> str | None:
        if key in self.params:
            return self.params[key]
        if default is _REQUIRED:
            raise CommandError(f"{self.name}: parameter {key}= is required")
        return None

    def get_float(self, key: str, default: Any = _REQUIRED, *, minval: float | None = None,
                  maxval: float | None = None, above: float | None = None) -> float | None:
        raw = self._raw(key, default)
        if raw is None:
            return default
        try:
            value = float(raw)
        except ValueError:
            raise CommandError(f"{self.name}: {key}={raw}: must be a number") from None
        if not math.isfinite(value):
            raise CommandError(f"{self.name}: {key}={raw}: must be finite")
        if minval is not None and value < minval:
            raise CommandError(f"{self.name}: {key}={raw}: must be at least {minval:g}")
        if maxval is not None and value > maxval:
            raise CommandError(f"{self.name}: {key}={raw}: must be at most {maxval:g}")
        if above is not None and not value > above:
            raise CommandError(f"{self.name}: {key}={raw}: must be above {above:g}")
        return value

    def get_str(self, key: str, default: Any = _REQUIRED) -> str | None:
        raw = self._raw(key, default)
        return default if raw is None else raw

    def word(self, choices: tuple[str, ...]) -> str:
        """The one word after the command name, one of ``choices``."""
        if len(self.words) != 1 or self.words[0] not in choices:
            got = " ".join(self.words) or "nothing"
            raise CommandError(f"{self.name}: expected one of {' | '.join(choices)}, got {got}")
        return self.words[0]

    def no_words(self) -> None:
        if self.words:
            raise CommandError(f"{self.name}: unexpected {' '.join(self.words)} (parameters "
                               f"are KEY=VALUE)")

    def check_params(self, known: tuple[str, ...]) -> None:
        """Every parameter given is one the command takes."""
        unknown = sorted(set(self.params) - set(known))
        if unknown:
            names = ", ".join(f"{k}=" for k in known) or "none"
            raise CommandError(f"{self.name}: unknown parameter {', '.join(unknown)} "
                               f"(known: {names})")


def parse(text: str) -> Command | None:
    """A checked line as a :class:`Command`; None for a blank line."""
    parts = text.split()
    if not parts:
        return None
    cmd = Command(text, parts[0].upper())
    for p in parts[1:]:
        if "=" in p:
            key, _, value = p.partition("=")
            key = key.upper()
            if not key or not key.isidentifier():
                raise CommandError(f"{cmd.name}: {p!r}: parameters are KEY=VALUE")
            if key in cmd.params:
                raise CommandError(f"{cmd.name}: parameter {key}= given twice")
            if value == "":
                raise CommandError(f"{cmd.name}: parameter {key}= has no value")
            cmd.params[key] = value
        elif cmd.params:
            raise CommandError(f"{cmd.name}: {p!r} after the parameters: words come first, "
                               f"then KEY=VALUE")
        else:
            cmd.words.append(p.upper())
    return cmd


@dataclass(frozen=True)
class Entry:
    handler: Callable[[Command], Any]
    usage: str
    help: str
    params: tuple[str, ...] = ()


class Dispatcher:
    """Commands by name; :meth:`handle` answers any line with exactly one reply."""

    def __init__(self) -> None:
        self.commands: dict[str, Entry] = {}

    def register(self, name: str, handler: Callable[[Command], Any], usage: str,
                 help: str, params: tuple[str, ...] = ()) -> None:
        if not name.isupper() or not name.replace("_", "").isalpha():
            raise ValueError(f"command name {name!r}: upper-case letters and '_' only")
        self.commands[name] = Entry(handler, usage, help, params)

    def help(self) -> dict[str, str]:
        return {n: f"{e.usage}: {e.help}" for n, e in sorted(self.commands.items())}

    def handle(self, raw: bytes) -> str:
        """The one reply line (without line end) to ``raw``."""
        try:
            cmd = parse(check_line(raw))
            if cmd is None:
                return "ok"
            entry = self.commands.get(cmd.name)
            if entry is None:
                raise CommandError(f"unknown command {cmd.name[:32]!r} (commands: "
                                   f"{', '.join(sorted(self.commands))})")
            cmd.check_params(entry.params)
            data = entry.handler(cmd)
        except CommandError as exc:
            return "!! " + _one_line(str(exc))
        if data is None or data == "":
            return "ok"
        if isinstance(data, str):
            return "ok " + _one_line(data)
        return "ok " + json.dumps(data, separators=(",", ":"), default=str)


def _one_line(text: str) -> str:
    return " ".join(text.split())
