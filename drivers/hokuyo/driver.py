"""The Hokuyo URG-04LX driver (pyserial, SCIP 2.0).

:meth:`HokuyoLaser.open` starts a reader thread that connects (switch to SCIP 2.0, read
VV, PP (the beam geometry) and II, switch the laser on), starts the continuous ``MD``
stream and keeps the newest scan for :meth:`~HokuyoLaser.latest`, which never blocks.
Every line's check character is verified; a corrupt reply is dropped and counted, a
stalled stream is reset (QT, RS) and restarted, a lost or absent port is a fault
(``fault`` says which) and is reopened when it returns.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import serial
import structlog

from drivers.hokuyo.scip import (
    STATUS,
    Reply,
    ScipError,
    SensorSpec,
    command_line,
    parse_reply,
    parse_scan,
    ranges_m,
    scan_command,
    split_replies,
)
from drivers.interfaces import LaserError, LaserScan
from drivers.sections import LaserSection

BAUD = 115200              # the URG-04LX's USB link ignores it; RS-232 models use it
CLUSTER = 1                # steps merged into one range (1: every step)
REPLY_TIMEOUT_S = 1.0      # a request unanswered this long is an error (s)
RECONNECT_S = 0.5          # pause between attempts to reopen a lost port (s)


class HokuyoLaser:
    """Implements :class:`drivers.interfaces.Laser`; the ``[laser]`` section gives the
    port, the step range and the stall timeout."""

    def __init__(self, section: LaserSection, clock: Callable[[], float] = time.monotonic, *,
                 baud: int = BAUD, cluster: int = CLUSTER,
                 reply_timeout_s: float = REPLY_TIMEOUT_S,
                 reconnect_s: float = RECONNECT_S) -> None:
        self.section = section
        self.clock = clock
        self.baud = baud
        self.cluster = cluster
        self.reply_timeout_s = reply_timeout_s
        self.reconnect_s = reconnect_s
        self.log = structlog.get_logger().bind(driver="hokuyo", port=section.port)
        self.spec: SensorSpec | None = None
        self.info: dict[str, str] = {}
        self.fault: str | None = "not connected"
        self.counters = {"scans": 0, "corrupt": 0, "resets": 0, "reconnects": 0}
        self._port: serial.Serial | None = None
        self._buf = bytearray()
        self._latest: LaserScan | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False

    # --- the Laser interface ------------------------------------------------------------

    def open(self) -> None:
        """Start the reader thread: it connects, streams, and reconnects by itself; an
        absent port is reported in ``fault``, never raised."""
        if self._thread is not None or self._closed:
            return
        self._thread = threading.Thread(target=self._run, name="hokuyo-reader", daemon=True)
        self._thread.start()

    def latest(self) -> LaserScan | None:
        """The newest streamed scan (None before the first); never blocks."""
        return self._latest

    def close(self) -> None:
        """Stop the reader, switch the laser off, close the port; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self._port is not None:
            try:
                self._port.write(command_line("QT"))
                self._port.close()
            except (serial.SerialException, OSError):
                pass
        self._port = None

    # --- connection (inside the reader thread) ------------------------------------------

    def _connect(self) -> None:
        """Open the port and run the connect sequence; raises :class:`LaserError`."""
        port = self.section.port
        try:
            self._port = serial.Serial(port, self.baud, timeout=0.05, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LaserError(f"cannot open {port}: {exc}") from None
        self._buf.clear()
        self._request("SCIP2.0", allow_any=True)
        self.info = self._request("VV").values()
        self.spec = SensorSpec.from_pp(self._request("PP").values())
        self.info.update(self._request("II").values())
        self._laser_on()
        self.log.info("laser connected", model=self.spec.model)

    def _laser_on(self) -> None:
        r = self._request("BM")
        if not r.ok():
            raise LaserError(f"{self.section.port}: BM failed with status {r.status}")

    # --- request / reply ---------------------------------------------------------------

    def _read_reply(self, timeout: float) -> Reply:
        end = self.clock() + timeout
        while True:
            for block in split_replies(self._buf):
                try:
                    return parse_reply(block)
                except ScipError as exc:
                    self.counters["corrupt"] += 1
                    self.log.warning("corrupt reply dropped", error=str(exc))
            if self.clock() > end:
                raise LaserError(f"{self.section.port}: no reply within {timeout} s")
            try:
                data = self._port.read(self._port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError) as exc:
                raise LaserError(f"lost connection to {self.section.port}: {exc}") from None
            self._buf += data

    def _request(self, cmd: str, allow_any: bool = False) -> Reply:
        if self._port is None:
            raise LaserError(f"{self.section.port}: not connected")
        self._port.write(command_line(cmd))
        end = self.clock() + self.reply_timeout_s
        while True:
            r = self._read_reply(max(0.0, end - self.clock()))
            if r.echo.split(";")[0] == cmd or r.echo == cmd:
                return r
            if allow_any and r.command == cmd[:2]:
                return r

    # --- the stream ------------------------------------------------------------------------

    def _to_scan(self, r: Reply) -> LaserScan:
        s = parse_scan(r)
        rng, valid = ranges_m(s)
        steps = np.arange(s.start, s.end + 1, max(s.cluster, 1))[:len(rng)]
        return LaserScan(ranges_m=rng, angles_rad=self.spec.angle(steps), t_s=self.clock(),
                         stamp_s=s.timestamp_ms / 1000.0, valid=valid)

    def _start_md(self) -> None:
        sec = self.section
        self._port.write(scan_command("MD", sec.first_step, sec.last_step, self.cluster, 0, 0))

    def _set_fault(self, why: str) -> None:
        if why != self.fault:
            self.log.warning("laser fault", fault=why)
        self.fault = why

    def _run(self) -> None:
        last_scan = self.clock()
        while not self._stop.is_set():
            try:
                if self._port is None:
                    self._connect()
                    self.counters["reconnects"] += 1
                    self._start_md()
                    last_scan = self.clock()
                try:
                    data = self._port.read(self._port.in_waiting or 1)
                except (serial.SerialException, OSError, TypeError) as exc:
                    raise LaserError(f"lost connection to {self.section.port}: {exc}") from None
                self._buf += data
                for block in split_replies(self._buf):
                    try:
                        r = parse_reply(block)
                    except ScipError as exc:
                        self.counters["corrupt"] += 1
                        self.log.warning("corrupt scan line", error=str(exc))
                        continue
                    if r.command != "MD":
                        continue
                    if r.status == "99":
                        self._latest = self._to_scan(r)
                        self.counters["scans"] += 1
                        last_scan = self.clock()
                        if self.fault is not None:
                            self.log.info("laser scans flowing", cleared=self.fault)
                            self.fault = None
                    elif r.status != "00":
                        raise LaserError(f"{self.section.port}: MD failed with status "
                                         f"{r.status} ({STATUS.get(r.status, 'unknown')})")
                if self.clock() - last_scan > self.section.stall_s:
                    self._set_fault(f"scan stream from {self.section.port} stalled")
                    self.counters["resets"] += 1
                    self._port.write(command_line("QT") + command_line("RS"))
                    time.sleep(0.05)
                    self._buf.clear()
                    self._port.reset_input_buffer()
                    self._laser_on()
                    self._start_md()
                    last_scan = self.clock()
            except (LaserError, ScipError) as exc:
                self._set_fault(str(exc))
                if self._port is not None:
                    try:
                        self._port.close()
                    except (serial.SerialException, OSError):
                        pass
                self._port = None
                self._stop.wait(self.reconnect_s)
