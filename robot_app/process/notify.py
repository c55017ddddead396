"""sd_notify(3) without libsystemd: service state messages to systemd.

systemd passes the address of its notification socket in ``$NOTIFY_SOCKET``; a message
is one ``AF_UNIX``/``SOCK_DGRAM`` datagram of newline-separated ``KEY=VALUE`` lines
(``READY=1``, ``STATUS=...``, ``WATCHDOG=1``, ``STOPPING=1``). An address starting with
``/`` is a filesystem socket, one starting with ``@`` a Linux abstract socket (the ``@``
stands for a leading NUL byte). Without ``$NOTIFY_SOCKET`` the process is not run by a
``Type=notify`` unit and every call here does nothing.

Notifications are advisory: a failure to send is logged once at debug level and never
raised, so the robot keeps running when systemd (or a test harness) is not listening.

The watchdog: with ``WatchdogSec=`` in the unit, systemd sets ``$WATCHDOG_USEC`` (the
timeout, in microseconds) and ``$WATCHDOG_PID``; the process must send ``WATCHDOG=1``
more often than that, and :func:`watchdog_interval_s` says how often (half the timeout,
in seconds, as sd_watchdog_enabled(3) recommends).
"""

from __future__ import annotations

import os
import re
import socket
from collections.abc import Mapping

from robot_app.log import get_logger

__all__ = ["Notifier", "watchdog_interval_s"]

# what systemd writes: plain decimal digits (int() would also take " 10", "1_0", "+10")
_DIGITS = re.compile(r"[0-9]+")


def _socket_address(value: str) -> str | None:
    """The ``AF_UNIX`` address for a ``$NOTIFY_SOCKET`` value, or None when it names no
    socket this module can use (empty, relative, or a ``vsock:`` address)."""
    if value.startswith("/"):
        return value
    if value.startswith("@") and len(value) > 1:
        return "\0" + value[1:]
    return None


def _one_line(value: object) -> str:
    """A field's value as one line: a newline would start a new assignment."""
    return " ".join(str(value).splitlines())


def watchdog_interval_s(env: Mapping[str, str] | None = None,
                        pid: int | None = None) -> float | None:
    """How often to send ``WATCHDOG=1``, in seconds: half the watchdog timeout.

    Follows sd_watchdog_enabled(3): the timeout is ``$WATCHDOG_USEC``, a positive whole
    number of **microseconds**; when ``$WATCHDOG_PID`` is set, the watchdog applies only
    to the process with that pid (``pid``, default :func:`os.getpid`), so a child that
    inherited the environment does not ping. Returns None when no watchdog applies to
    this process: the variables are unset, unparsable, zero, or name another pid.
    ``env`` defaults to :data:`os.environ`. ``WatchdogSec=10`` gives 5.0.
    """
    env = os.environ if env is None else env
    usec_text = env.get("WATCHDOG_USEC")
    if not usec_text:
        return None
    pid_text = env.get("WATCHDOG_PID")
    if pid_text:
        if not _DIGITS.fullmatch(pid_text):
            return None
        if int(pid_text) != (os.getpid() if pid is None else pid):
            return None
    if not _DIGITS.fullmatch(usec_text):
        return None
    usec = int(usec_text)
    if usec == 0:
        return None
    return usec / 2 / 1_000_000


class Notifier:
    """Sends service notifications to systemd; does nothing when not run by systemd.

    Built from an environment mapping (default :data:`os.environ`), read once here. The
    socket is opened on the first send and kept; ``timeout_s`` bounds how long one send
    may block (seconds) if systemd's queue is full. No method raises on a failed send;
    each returns True when the datagram went out, False otherwise (including the no-op
    case), and callers may ignore it.
    """

    def __init__(self, env: Mapping[str, str] | None = None, *,
                 timeout_s: float = 1.0) -> None:
        env = os.environ if env is None else env
        self._raw_address = env.get("NOTIFY_SOCKET", "")
        self._address = _socket_address(self._raw_address)
        self._watchdog_env = {k: env[k] for k in ("WATCHDOG_USEC", "WATCHDOG_PID") if k in env}
        self._timeout_s = timeout_s
        self._sock: socket.socket | None = None
        self._logged_failure = False
        if self._raw_address and self._address is None:
            self._log_failure_once("unsupported NOTIFY_SOCKET address")

    @property
    def enabled(self) -> bool:
        """True when ``$NOTIFY_SOCKET`` names a socket to send to."""
        return self._address is not None

    def watchdog_interval_s(self) -> float | None:
        """Seconds between ``WATCHDOG=1`` pings (half ``$WATCHDOG_USEC``), or None when
        no watchdog applies to this process; from the environment given at construction,
        checked at each call (a forked child, whose pid is not ``$WATCHDOG_PID``, gets
        None); see :func:`watchdog_interval_s`."""
        return watchdog_interval_s(self._watchdog_env)

    def send(self, **fields: object) -> bool:
        """Send one datagram with ``KEY=VALUE`` lines, in the order given.

        Values are converted with :func:`str` and joined into one line each, e.g.
        ``send(READY=1, STATUS="idle")``. Unknown keys are ignored by systemd; private
        ones should start with ``X_``.
        """
        if self._address is None or not fields:
            return False
        payload = "\n".join(f"{key}={_one_line(value)}" for key, value in fields.items())
        try:
            if self._sock is None:
                sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                sock.settimeout(self._timeout_s)
                self._sock = sock
            self._sock.sendto(payload.encode("utf-8"), self._address)
        except OSError as exc:
            self._log_failure_once("sd_notify send failed", error=str(exc))
            return False
        return True

    def ready(self, status: str | None = None) -> bool:
        """``READY=1``: start-up finished (the drivers are up); with an optional
        ``STATUS=`` in the same datagram."""
        if status is None:
            return self.send(READY=1)
        return self.send(READY=1, STATUS=status)

    def status(self, text: str) -> bool:
        """``STATUS=<text>``: one line shown by ``systemctl status`` (newlines in
        ``text`` become spaces)."""
        return self.send(STATUS=text)

    def watchdog(self) -> bool:
        """``WATCHDOG=1``: the keep-alive ping; send it every
        :meth:`watchdog_interval_s` seconds from the main event loop."""
        return self.send(WATCHDOG=1)

    def stopping(self) -> bool:
        """``STOPPING=1``: the process has begun shutting down."""
        return self.send(STOPPING=1)

    def close(self) -> None:
        """Close the socket (a later send opens it again)."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _log_failure_once(self, event: str, **kw: object) -> None:
        if self._logged_failure:
            return
        self._logged_failure = True
        get_logger(component="notify").debug(event, notify_socket=self._raw_address, **kw)
