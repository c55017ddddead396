"""structlog, configured once: a console renderer on a terminal, JSON lines otherwise."""

from __future__ import annotations

import logging
import sys
from typing import IO

import structlog

_configured = False


class _CurrentStderr:
    """Writes to whatever ``sys.stderr`` is at the time of the call (it may be replaced
    after logging is configured, by a test harness or a daemon wrapper)."""

    def write(self, text: str) -> int:
        return sys.stderr.write(text)

    def flush(self) -> None:
        sys.stderr.flush()

    def isatty(self) -> bool:
        return sys.stderr.isatty()


def configure_logging(level: str = "info", stream: IO[str] | None = None,
                      json: bool | None = None) -> None:
    """Configure structlog for the process; later calls are ignored.

    ``json=None`` picks JSON lines unless ``stream`` is a terminal.
    """
    global _configured
    if _configured:
        return
    stream = stream if stream is not None else _CurrentStderr()
    if json is None:
        json = not (hasattr(stream, "isatty") and stream.isatty())
    shared = [
        structlog.contextvars.merge_contextvars,
        structlog.processors.add_log_level,
        structlog.processors.TimeStamper(fmt="iso", utc=True),
    ]
    if json:
        renderer: list = [structlog.processors.dict_tracebacks,
                          structlog.processors.JSONRenderer()]
    else:
        renderer = [structlog.dev.ConsoleRenderer()]
    structlog.configure(
        processors=shared + renderer,
        wrapper_class=structlog.make_filtering_bound_logger(
            logging.getLevelNamesMapping()[level.upper()]),
        logger_factory=structlog.WriteLoggerFactory(file=stream),
        cache_logger_on_first_use=False,
    )
    _configured = True


def get_logger(**bind: object) -> structlog.typing.FilteringBoundLogger:
    """A logger with ``bind`` attached to every line."""
    return structlog.get_logger().bind(**bind)
