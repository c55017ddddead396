"""The command port: a line protocol on a serial device, or on a pty that the process
creates and links at ``<state dir>/robot.tty`` (as Klipper links ``/tmp/printer``).

A reader thread splits the bytes into lines. A ``STOP`` line is acted on at once, in the
reader thread (the motors are zeroed even while the loop is busy in a planner call), and
then queued like every other line for the loop thread, which answers it. Replies are
written by the loop thread; a reply nobody reads is dropped, never waited for.
"""

from __future__ import annotations

import os
import re
import select
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import serial
import structlog

from drivers.pty_link import PtyLink
from robot_app.process.commands import MAX_LINE

log = structlog.get_logger("command_port")
_SPLIT = re.compile(rb"\r\n|\r|\n")


class Transport(Protocol):
    name: str

    def fileno(self) -> int: ...
    def read(self) -> bytes: ...
    def write(self, data: bytes) -> None: ...
    def close(self) -> None: ...


class PtyTransport:
    """A pty whose slave is linked at ``link``. The process keeps the slave open itself,
    so that reads do not fail while no client is attached; a client that attaches
    flushes what was written before it came (``robot-app send`` does)."""

    def __init__(self, link: str | os.PathLike[str]) -> None:
        self._link = PtyLink(link)
        self.name = str(self._link.path)
        self._slave = os.open(self._link.slave_name, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)

    def fileno(self) -> int:
        return self._link.master

    def read(self) -> bytes:
        return os.read(self._link.master, 4096)

    def write(self, data: bytes) -> None:
        os.write(self._link.master, data)

    def close(self) -> None:
        try:
            os.close(self._slave)
        except OSError:
            pass
        self._link.close()


class SerialTransport:
    """A serial device (``[commands] port``), e.g. a USB serial adapter or a UART."""

    def __init__(self, port: str, baud: int) -> None:
        self.name = port
        self._ser = serial.Serial(port, baud, timeout=0, write_timeout=0, exclusive=True)

    def fileno(self) -> int:
        return self._ser.fileno()

    def read(self) -> bytes:
        return self._ser.read(self._ser.in_waiting or 1)

    def write(self, data: bytes) -> None:
        self._ser.write(data)

    def close(self) -> None:
        self._ser.close()


def is_stop(raw: bytes) -> bool:
    """Whether a raw line is the emergency STOP (case-insensitive, parameters ignored)."""
    words = raw.split()
    return bool(words) and words[0].upper() == b"STOP"


class CommandPort:
    """Lines from ``transport`` to ``on_line(raw)`` (called in the reader thread: it must
    only post to the loop); ``on_emergency()`` runs in the reader thread for STOP."""

    def __init__(self, transport: Transport, on_line: Callable[[bytes], None],
                 on_emergency: Callable[[], None]) -> None:
        self.transport = transport
        self.on_line = on_line
        self.on_emergency = on_emergency
        self.dropped_replies = 0
        self._buf = bytearray()
        self._discarding = False
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def name(self) -> str:
        return self.transport.name

    def open(self) -> CommandPort:
        self._thread = threading.Thread(target=self._run, name="command-port", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self.transport.close()

    def write_line(self, text: str) -> None:
        """Send one line; dropped (and counted) when nobody reads the port."""
        data = (text + "\n").encode("utf-8", "replace")
        with self._write_lock:
            try:
                self.transport.write(data)
            except (OSError, serial.SerialException):
                self.dropped_replies += 1

    def feed(self, data: bytes) -> None:
        """Split ``data`` into lines (CR, LF or CRLF end a line); blank lines are
        ignored; an over-long line is passed on once, cut, so it is answered once."""
        self._buf += data
        while True:
            m = _SPLIT.search(self._buf)
            if m is None:
                if len(self._buf) > MAX_LINE + 1:
                    if not self._discarding:
                        self._deliver(bytes(self._buf[:MAX_LINE + 1]))
                    self._discarding = True
                    del self._buf[:]
                return
            line = bytes(self._buf[:m.start()])
            del self._buf[:m.end()]
            if self._discarding:
                self._discarding = False
                continue
            if line.strip():
                self._deliver(line)

    def _deliver(self, line: bytes) -> None:
        if is_stop(line):
            try:
                self.on_emergency()
            except Exception:
                log.exception("emergency stop handler failed")
        self.on_line(line)

    def _run(self) -> None:
        fd = self.transport.fileno()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([fd], [], [], 0.2)
                if not ready:
                    continue
                data = self.transport.read()
            except (BlockingIOError, InterruptedError):
                continue
            except (OSError, serial.SerialException, ValueError) as exc:
                if self._stop.is_set():
                    return
                log.warning("command port read failed", port=self.name, error=str(exc))
                self._stop.wait(0.5)
                continue
            if data:
                self.feed(data)


def open_transport(port: str, baud: int, state_tty: Path) -> Transport:
    """The configured serial device, or a pty linked at ``state_tty`` when ``port`` is
    ``"pty"``."""
    if port != "pty":
        return SerialTransport(port, baud)
    return PtyTransport(state_tty)
