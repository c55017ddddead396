"""sd_notify over a fake notification socket: what arrives, and what never raises."""

from __future__ import annotations

import os
import socket
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
import structlog

from robot_app.process.notify import Notifier, watchdog_interval_s


def _receiver(address: str) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(address)
    s.settimeout(2.0)
    return s


@pytest.fixture
def path_socket(tmp_path: Path) -> Iterator[tuple[str, socket.socket]]:
    """A bound datagram socket in tmp_path and the NOTIFY_SOCKET value naming it."""
    path = str(tmp_path / "notify")
    s = _receiver(path)
    yield path, s
    s.close()


@pytest.fixture
def abstract_socket() -> Iterator[tuple[str, socket.socket]]:
    """A bound abstract datagram socket and its '@name' NOTIFY_SOCKET value."""
    name = f"robot-app-test-{uuid.uuid4().hex}"
    s = _receiver("\0" + name)
    yield "@" + name, s
    s.close()


def _recv(s: socket.socket) -> str:
    return s.recv(4096).decode("utf-8")


@pytest.mark.parametrize("fixture", ["path_socket", "abstract_socket"])
def test_messages_arrive_as_datagrams(fixture: str, request: pytest.FixtureRequest) -> None:
    address, rx = request.getfixturevalue(fixture)
    n = Notifier({"NOTIFY_SOCKET": address})
    assert n.enabled
    assert n.ready()
    assert _recv(rx) == "READY=1"
    assert n.status("exploring")
    assert _recv(rx) == "STATUS=exploring"
    assert n.watchdog()
    assert _recv(rx) == "WATCHDOG=1"
    assert n.stopping()
    assert _recv(rx) == "STOPPING=1"
    n.close()


def test_ready_with_status_is_one_datagram(path_socket: tuple[str, socket.socket]) -> None:
    address, rx = path_socket
    n = Notifier({"NOTIFY_SOCKET": address})
    n.ready(status="drivers up")
    assert _recv(rx) == "READY=1\nSTATUS=drivers up"


def test_status_is_one_line(path_socket: tuple[str, socket.socket]) -> None:
    address, rx = path_socket
    n = Notifier({"NOTIFY_SOCKET": address})
    n.status("fault\nREADY=1\r\nmotor lost")
    assert _recv(rx) == "STATUS=fault READY=1 motor lost"


def test_send_keeps_field_order(path_socket: tuple[str, socket.socket]) -> None:
    address, rx = path_socket
    n = Notifier({"NOTIFY_SOCKET": address})
    assert n.send(STATUS="stuck", X_STATE="push.contact", ERRNO=5)
    assert _recv(rx) == "STATUS=stuck\nX_STATE=push.contact\nERRNO=5"
    assert not n.send()  # nothing to say: nothing sent


def test_no_socket_is_a_no_op(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    for n in (Notifier({}), Notifier()):
        assert not n.enabled
        assert not n.ready()
        assert not n.status("x")
        assert not n.watchdog()
        assert not n.stopping()
        n.close()


def test_reads_os_environ_by_default(monkeypatch: pytest.MonkeyPatch,
                                     path_socket: tuple[str, socket.socket]) -> None:
    address, rx = path_socket
    monkeypatch.setenv("NOTIFY_SOCKET", address)
    Notifier().watchdog()
    assert _recv(rx) == "WATCHDOG=1"


@pytest.mark.parametrize("value", ["relative/path", "vsock:2:1234", "@"])
def test_unusable_address_is_a_no_op(value: str) -> None:
    n = Notifier({"NOTIFY_SOCKET": value})
    assert not n.enabled
    assert not n.ready()


def test_dead_socket_does_not_raise(tmp_path: Path) -> None:
    n = Notifier({"NOTIFY_SOCKET": str(tmp_path / "nobody-listens")})
    assert n.enabled
    for _ in range(3):
        assert not n.ready()
        assert not n.watchdog()
    n.close()


def test_socket_that_goes_away_does_not_raise(tmp_path: Path) -> None:
    path = tmp_path / "notify"
    rx = _receiver(str(path))
    n = Notifier({"NOTIFY_SOCKET": str(path)})
    assert n.watchdog()
    rx.close()
    path.unlink()
    assert not n.watchdog()
    # a new listener at the same path (systemd re-executed) gets the next ping
    rx = _receiver(str(path))
    try:
        assert n.watchdog()
        assert _recv(rx) == "WATCHDOG=1"
    finally:
        rx.close()


def test_send_failure_is_logged_once_at_debug(tmp_path: Path) -> None:
    import logging
    n = Notifier({"NOTIFY_SOCKET": str(tmp_path / "nobody-listens")})
    # debug lines pass whatever level an earlier test in this worker configured
    saved = structlog.get_config()
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.DEBUG))
    try:
        with structlog.testing.capture_logs() as logs:
            for _ in range(5):
                n.watchdog()
    finally:
        structlog.configure(**saved)
    assert len(logs) == 1
    assert logs[0]["log_level"] == "debug" and "nobody-listens" in logs[0]["notify_socket"]


def test_abstract_dead_socket_does_not_raise() -> None:
    n = Notifier({"NOTIFY_SOCKET": f"@robot-app-absent-{uuid.uuid4().hex}"})
    assert not n.stopping()


# --- watchdog interval (sd_watchdog_enabled(3)) ---------------------------------------

def test_watchdog_10_s_pings_every_5_s() -> None:
    assert watchdog_interval_s({"WATCHDOG_USEC": "10000000"}) == 5.0
    env = {"WATCHDOG_USEC": "10000000", "WATCHDOG_PID": str(os.getpid())}
    assert watchdog_interval_s(env) == 5.0
    assert Notifier(env).watchdog_interval_s() == 5.0


def test_watchdog_for_another_pid_is_none() -> None:
    env = {"WATCHDOG_USEC": "10000000", "WATCHDOG_PID": str(os.getpid() + 1)}
    assert watchdog_interval_s(env) is None
    assert watchdog_interval_s(env, pid=os.getpid() + 1) == 5.0
    assert Notifier(env).watchdog_interval_s() is None


@pytest.mark.parametrize("env", [
    {},
    {"WATCHDOG_USEC": ""},
    {"WATCHDOG_USEC": "ten seconds"},
    {"WATCHDOG_USEC": "1.5e6"},
    {"WATCHDOG_USEC": "0"},
    {"WATCHDOG_USEC": "-10000000"},
    {"WATCHDOG_USEC": " 10000000"},
    {"WATCHDOG_USEC": "10_000_000"},
    {"WATCHDOG_USEC": "10000000", "WATCHDOG_PID": "me"},
])
def test_watchdog_unset_or_garbage_is_none(env: dict[str, str]) -> None:
    assert watchdog_interval_s(env) is None


def test_watchdog_reads_os_environ_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WATCHDOG_USEC", "3000000")
    monkeypatch.setenv("WATCHDOG_PID", str(os.getpid()))
    assert watchdog_interval_s() == 1.5
    monkeypatch.delenv("WATCHDOG_USEC")
    assert watchdog_interval_s() is None
