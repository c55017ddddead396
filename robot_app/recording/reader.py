"""Reading recordings back, including one a crash or kill -9 cut short: the messages up to
its last complete chunk (what ``mcap recover`` would keep), and whether the end was cut."""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from robot_app.errors import RobotAppError

try:
    from zstandard import ZstdError as _ZSTD_ERROR
except ImportError:                                 # no zstd chunks can be read either
    _ZSTD_ERROR = RuntimeError


class RecordingError(RobotAppError):
    """A recording cannot be read."""


@dataclass
class Recorded:
    """One message: its topic, schema name and encoding, log time (ns) and bytes."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    encoding: str
    log_time_ns: int
    data: bytes

    def json(self) -> dict:
        """The message as a JSON object (channels with JSON encoding);
        :class:`RecordingError` when it is not one."""
        try:
            doc = json.loads(self.data)
        except (ValueError, UnicodeDecodeError) as exc:
            raise RecordingError(f"a {self.topic} message is not JSON ({exc})") from None
        if not isinstance(doc, dict):
            raise RecordingError(f"a {self.topic} message is not a JSON object")
        return doc


@dataclass
class ReadResult:
    messages: list[Recorded] = field(default_factory=list)
    truncated: str | None = None       # why reading stopped before the file's end


def iter_recording(path: str | os.PathLike[str], result: ReadResult | None = None
                   ) -> Iterator[Recorded]:
    """The file's messages in file order (chunks decompressed as they come). A cut-short
    end stops the iteration and is noted in ``result.truncated``; a file that is not MCAP
    at all raises :class:`RecordingError`."""
    p = Path(path)
    try:
        fh = open(p, "rb")
    except OSError as exc:
        raise RecordingError(f"{p}: cannot open ({exc.strerror or exc})") from None
    with fh:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        reader = StreamReader(fh, skip_magic=False, emit_chunks=False)
        count = records = 0
        try:
            for rec in reader.records:
                records += 1              # the header first: then it is an MCAP file
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None:
                        continue
                    sc = schemas.get(ch.schema_id)
                    count += 1
                    yield Recorded(ch.topic, sc.name if sc else "", sc.encoding if sc else "",
                                   sc.data if sc else b"", ch.message_encoding,
                                   rec.log_time, rec.data)
        except (McapError, EOFError, ValueError, OSError, struct.error, RuntimeError,
                _ZSTD_ERROR) as exc:                # lz4 and zstd say a bad chunk so
            if records == 0:
                raise RecordingError(f"{p}: not an MCAP recording ({exc})") from None
            if result is not None:
                result.truncated = f"{type(exc).__name__}: {exc}"


def read_recording(path: str | os.PathLike[str], topics: set[str] | None = None
                   ) -> ReadResult:
    """Every message (of ``topics``, when given) of a recording, cut short or not."""
    res = ReadResult()
    for m in iter_recording(path, res):
        if topics is None or m.topic in topics:
            res.messages.append(m)
    return res
