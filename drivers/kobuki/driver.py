"""The Kobuki base driver (pyserial): feedback in, Base Control out, safety on the host.

:meth:`KobukiBase.open` starts a reader thread that owns the port: it opens it (and
reopens it when it is lost, reporting the fault meanwhile), hunts frames, decodes them,
integrates odometry and, as the reference driver does, sends the current Base Control
after every feedback packet. :meth:`~KobukiBase.latest` hands out the newest feedback
without blocking. Safety lives here, below the state machine: zero velocity when no
command came for ``cmd_timeout_s`` (default 0.6 s), at once while a bumper, cliff or
wheel drop is active (until the next command after it clears), and on :meth:`close`.
:meth:`drive` and :meth:`stop` may be called from any thread; frames are written whole,
one at a time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import serial
import structlog

from drivers.interfaces import BaseFeedback
from drivers.kobuki import protocol as kp
from drivers.kobuki.odometry import Odometry
from drivers.sections import BaseSection

BAUD = 115200            # the Kobuki's fixed rate
RESEND_S = 0.1           # the current command is sent again at least this often (s)
WRITE_TIMEOUT_S = 0.2    # a frame that cannot be written this fast: the port is lost


class KobukiBase:
    """Implements :class:`drivers.interfaces.Base` for a Kobuki on a serial port; the
    ``[base]`` section gives the port and the timings."""

    def __init__(self, section: BaseSection, clock: Callable[[], float] = time.monotonic, *,
                 baud: int = BAUD, resend_s: float = RESEND_S) -> None:
        self.section = section
        self.clock = clock
        self.baud = baud
        self.resend_s = resend_s
        self.log = structlog.get_logger().bind(driver="kobuki", port=section.port)
        self.fault: str | None = "not connected"
        self.versions: dict[str, str] = {}
        self.gains: dict | None = None
        self.counters = {"frames": 0, "garbage": 0, "bad_checksums": 0, "malformed": 0,
                         "reconnects": 0}
        self._port: serial.Serial | None = None
        self._finder = kp.PacketFinder()
        self._odom = Odometry()
        self._feedback: BaseFeedback | None = None
        self._cmd = (0.0, 0.0)
        self._cmd_t = -1e9
        self._safety_latched = False
        self._last_rx = -1e9
        self._last_tx = -1e9
        self._extras: list[bytes] = []
        self._leds = {led: "off" for led in kp.LEDS}
        self._lock = threading.Lock()            # the command, the feedback, the extras
        self._tx_lock = threading.Lock()         # one frame on the wire at a time
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False

    # --- the Base interface -------------------------------------------------------------

    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        """Command (v m/s, omega rad/s); refresh it faster than ``cmd_timeout_s``."""
        with self._lock:
            self._cmd = (float(v_m_s), float(omega_rad_s))
            self._cmd_t = self.clock()
            # a command releases the stop only once the bumper, cliff or drop has cleared:
            # one sent while it is still pressed (a behaviour that has not seen it yet)
            # must not drive on into it
            if self._feedback is None or not self._feedback.safety_stop:
                self._safety_latched = False
        self._send_command()

    def stop(self) -> None:
        with self._lock:
            self._cmd = (0.0, 0.0)
            self._cmd_t = self.clock()
        self._send_command()

    def latest(self) -> BaseFeedback | None:
        """The newest feedback (None before the first); never blocks."""
        with self._lock:
            return self._feedback

    def sound(self, name: str) -> None:
        """Play a sound sequence (``protocol.SOUND_SEQUENCES``) with the next frame."""
        self.send(kp.sound_sequence(name))

    def led(self, which: str, colour: str) -> None:
        """Set ``led1`` or ``led2`` to off, red, green or orange (the other keeps its
        colour: the register holds both)."""
        kp.check_led(which, colour)
        with self._lock:
            self._leds[which] = colour
            leds = dict(self._leds)
        self.send(kp.outputs(**leds))

    @property
    def connected(self) -> bool:
        return self._port is not None and self.fault is None

    # --- extras ----------------------------------------------------------------------------

    def send(self, sub_payload: bytes) -> None:
        """Queue a command sub-payload (sound, LEDs, gains, ...) for the next write."""
        with self._lock:
            self._extras.append(sub_payload)

    # --- life cycle -------------------------------------------------------------------

    def open(self) -> None:
        """Start the reader thread; it opens the port and reopens it when lost (``fault``
        says why there is no feedback meanwhile). Never raises for an absent port."""
        if self._thread is not None or self._closed:
            return
        self._thread = threading.Thread(target=self._run, name="kobuki-reader", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Send zero velocity, stop the reader, close the port; idempotent."""
        if self._closed:
            return
        self._closed = True
        with self._lock:
            self._cmd = (0.0, 0.0)
            self._cmd_t = self.clock()
        self._send_command(force=True)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self._close_port()

    # --- inside the reader thread -------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._port is None:
                if not self._open():
                    self._stop.wait(self.section.reconnect_s)
                    continue
            try:
                data = self._port.read(self._port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError) as exc:
                self._lost(f"lost connection to {self.section.port}: {exc}")
                continue
            now = self.clock()
            for payload in self._finder.feed(data):
                self._handle(payload, now)
            self.counters["garbage"] = self._finder.garbage
            self.counters["bad_checksums"] = self._finder.bad_checksums
            if now - self._last_rx > self.section.feedback_timeout_s:
                if self.fault is None:
                    self.fault = f"no feedback from {self.section.port} for " \
                                 f"{now - self._last_rx:.1f} s"
                    self.log.warning("feedback stalled", fault=self.fault)
            if now - self._last_tx > self.resend_s:
                self._send_command()

    def _open(self) -> bool:
        try:
            self._port = serial.Serial(self.section.port, self.baud, timeout=0.05,
                                       write_timeout=WRITE_TIMEOUT_S, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            msg = f"cannot open {self.section.port}: {exc}"
            if self.fault != msg:
                self.log.warning("base port unavailable", error=str(exc))
            self.fault = msg
            return False
        self._finder = kp.PacketFinder()
        self._odom = Odometry()
        self._last_rx = self.clock()
        self.send(kp.request_extra())
        self.send(kp.get_gains())
        self.log.info("base port open")
        return True

    def _lost(self, why: str) -> None:
        if self._port is None:
            return                     # the other thread noticed first
        self.fault = why
        self.counters["reconnects"] += 1
        self.log.warning("base connection lost", fault=why)
        self._close_port()

    def _close_port(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except (serial.SerialException, OSError):
                pass
        self._port = None

    def _handle(self, payload: bytes, now: float) -> None:
        try:
            subs, _ = kp.decode_payload(payload)
        except kp.FrameError as exc:
            self.counters["malformed"] += 1
            self.log.warning("malformed sub-payload", error=str(exc))
            return
        self.counters["frames"] += 1
        self._last_rx = now
        if self.fault is not None and self._port is not None:
            self.log.info("base feedback flowing", cleared=self.fault)
            self.fault = None
        for key in ("hardware_version", "firmware_version"):
            if key in subs:
                self.versions[key.split("_")[0]] = subs[key]["version"]
        if "unique_id" in subs:
            self.versions["udid"] = subs["unique_id"]["udid"]
        if "controller_info" in subs:
            self.gains = subs["controller_info"]
        basic = subs.get("basic_sensor_data")
        if basic is None:
            return
        inertial = subs.get("inertial", {})
        pose = self._odom.update(basic["left_encoder"], basic["right_encoder"],
                                 int(round(basic["timestamp_s"] * 1000)),
                                 inertial.get("angle_rad"))
        fb = BaseFeedback(t_s=now, stamp_s=basic["timestamp_s"], odometry=pose,
                          wheel_speed_m_s=self._odom.speeds,
                          gyro_heading_rad=pose.theta,
                          gyro_rate_rad_s=inertial.get("angle_rate_rad_s", 0.0),
                          bumpers=frozenset(basic["bumpers"]),
                          cliffs=frozenset(basic["cliffs"]),
                          wheel_drops=frozenset(basic["wheel_drops"]),
                          buttons=frozenset(basic["buttons"]), battery_v=basic["battery_v"],
                          charger=basic["charger"], charging_source=basic["charging_source"])
        with self._lock:
            self._feedback = fb
            if fb.safety_stop and not self._safety_latched:
                self._safety_latched = True
                self.log.warning("safety stop", bumpers=sorted(fb.bumpers),
                                 cliffs=sorted(fb.cliffs), wheel_drops=sorted(fb.wheel_drops))
        self._send_command()

    def _current(self) -> tuple[float, float]:
        with self._lock:
            if self._safety_latched:
                return 0.0, 0.0
            if self.clock() - self._cmd_t > self.section.cmd_timeout_s:
                return 0.0, 0.0
            return self._cmd

    def _send_command(self, force: bool = False) -> None:
        """Write the current command (and queued extras) as one frame; from any thread."""
        with self._tx_lock:
            port = self._port
            if port is None:
                return
            with self._lock:
                extras, self._extras = self._extras, []
            payload = kp.base_control(*self._current()) + b"".join(extras)
            try:
                port.write(kp.frame(payload))
                self._last_tx = self.clock()
                return
            except (serial.SerialException, OSError, TypeError) as exc:
                error = exc
        if not force:
            self._lost(f"lost connection to {self.section.port}: {error}")
