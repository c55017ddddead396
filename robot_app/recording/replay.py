"""Serving a recording to Foxglove at its original pace (``robot-app replay``): each
recorded channel is advertised as it was (topic, schema, encoding) and each message sent
at its log time, scaled by ``speed``."""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import foxglove

from robot_app.recording.reader import ReadResult, Recorded, iter_recording


def summary(path: str | os.PathLike[str]) -> dict:
    """What a recording holds: per topic its schema and message count, its time span
    (Unix s) and, for one cut short, why reading stopped."""
    res = ReadResult()
    counts: Counter[str] = Counter()
    schemas: dict[str, str] = {}
    first = last = None
    for m in iter_recording(path, res):
        counts[m.topic] += 1
        schemas.setdefault(m.topic, m.schema_name)
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = m.log_time_ns if last is None else max(last, m.log_time_ns)
    return {"recording": str(path), "messages": sum(counts.values()),
            "start_s": None if first is None else first / 1e9,
            "duration_s": 0.0 if first is None else (last - first) / 1e9,
            "topics": {t: {"schema": schemas[t], "messages": n}
                       for t, n in sorted(counts.items())},
            "truncated": res.truncated}


class Replayer:
    """Logs a recording's messages on channels of ``context`` (the live view's)."""

    def __init__(self, context: foxglove.Context) -> None:
        self.context = context
        self.channels: dict[tuple[str, str, str], foxglove.Channel] = {}

    def _channel(self, m: Recorded) -> foxglove.Channel:
        key = (m.topic, m.schema_name, m.encoding)
        ch = self.channels.get(key)
        if ch is None:
            schema = foxglove.Schema(name=m.schema_name, encoding=m.schema_encoding,
                                     data=m.schema_data) if m.schema_name else None
            ch = foxglove.Channel(m.topic, schema=schema, message_encoding=m.encoding,
                                  context=self.context)
            self.channels[key] = ch
        return ch

    def play(self, path: str | os.PathLike[str], speed: float = 1.0,
             sleep: Callable[[float], None] = time.sleep,
             clock: Callable[[], float] = time.monotonic,
             progress: Callable[[int, float], None] | None = None) -> int:
        """Send every message at its pace (``speed`` times the original; 0: at once) and
        return how many were sent. Messages keep their recorded log times."""
        t0_rec = t0_wall = None
        sent = 0
        for m in iter_recording(Path(path)):
            if t0_rec is None:
                t0_rec, t0_wall = m.log_time_ns, clock()
            if speed > 0:
                due = t0_wall + (m.log_time_ns - t0_rec) / 1e9 / speed
                wait = due - clock()
                if wait > 0:
                    sleep(wait)
            self._channel(m).log(m.data, log_time=m.log_time_ns)
            sent += 1
            if progress is not None and sent % 500 == 0:
                progress(sent, (m.log_time_ns - t0_rec) / 1e9)
        return sent
