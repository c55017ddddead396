"""The process as systemd sees it: READY, STATUS on every state change, watchdog pings
from the loop itself (and none once the loop hangs), SIGTERM, exit codes."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from robot_app.process.reactor import WallTime
from tests.process_helpers import fake_process

REPO = Path(__file__).resolve().parent.parent


def _collect(sock: socket.socket, out: list, stop: threading.Event) -> None:
    sock.settimeout(0.05)
    while not stop.is_set():
        try:
            out.append((time.monotonic(), sock.recv(4096).decode()))
        except TimeoutError:
            pass
        except OSError:
            return
    sock.setblocking(False)               # what arrived before the stop is read too
    while True:
        try:
            out.append((time.monotonic(), sock.recv(4096).decode()))
        except OSError:
            return


def test_ready_status_and_watchdog_pings_that_stop_when_the_loop_hangs(tmp_path):
    addr = str(tmp_path / "notify")
    rx = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    rx.bind(addr)
    got: list[tuple[float, str]] = []
    stop = threading.Event()
    collector = threading.Thread(target=_collect, args=(rx, got, stop), daemon=True)
    collector.start()
    watchdog_s = 0.4
    env = {"NOTIFY_SOCKET": addr, "WATCHDOG_USEC": str(int(watchdog_s * 1e6))}
    proc = fake_process(tmp_path, env=env, time_source=WallTime())
    runner = threading.Thread(target=proc.reactor.run, daemon=True)
    runner.start()
    try:
        time.sleep(1.0)
        hang_from = time.monotonic()
        proc.reactor.post(lambda now: time.sleep(1.2), name="a hung planner")
        time.sleep(1.5)
        hang_to = hang_from + 1.2
        proc.reactor.post(lambda now: proc.robot.fire("shutdown"))
        runner.join(5.0)
    finally:
        proc.close()
        stop.set()
        collector.join(2.0)
        rx.close()
    texts = [m for _, m in got]
    assert texts.index("READY=1\nSTATUS=state idle") < texts.index("STATUS=state shutdown")
    assert "STATUS=state boot" in texts and texts[-1] == "STOPPING=1"
    pings = [t for t, m in got if m == "WATCHDOG=1"]
    before = [t for t in pings if t < hang_from]
    assert len(before) >= 2
    during = [t for t in pings if hang_from + 0.05 < t < hang_to - 0.05]
    assert during == []                                  # a hung loop does not ping
    assert any(t > hang_to for t in pings)


def test_the_loop_pings_the_watchdog_twice_per_watchdog_sec(tmp_path):
    """On the loop's own (simulated) clock, so a busy host cannot blur it: the pings are
    half WatchdogSec apart, from the first tick on."""
    addr = str(tmp_path / "notify")
    rx = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    rx.bind(addr)
    proc = fake_process(tmp_path, env={"NOTIFY_SOCKET": addr, "WATCHDOG_USEC": "2000000"})
    loop_times = []
    ping = proc.notifier.watchdog

    def stamped():
        loop_times.append(proc.reactor.monotonic())
        return ping()

    proc.notifier.watchdog = stamped          # the robot's own timer calls it
    try:
        end = proc.reactor.monotonic() + 10.0
        while proc.reactor.monotonic() < end:
            proc.reactor.run_once()
    finally:
        proc.close()
        rx.close()
    gaps = [b - a for a, b in zip(loop_times, loop_times[1:], strict=False)]
    assert len(loop_times) >= 10 and max(gaps) <= 1.0 + 0.01


def _wait_for(path: Path, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists():
            return True
        time.sleep(0.05)
    return False


def _fake_config(tmp_path: Path) -> Path:
    text = (REPO / "config" / "robot.toml").read_text()
    for drv in ("kobuki", "hokuyo", "usb"):
        text = text.replace(f'driver = "{drv}"', 'driver = "fake"', 1)
    cfg = tmp_path / "robot.toml"
    cfg.write_text(text)
    return cfg


def test_sigterm_stops_the_motors_closes_the_store_and_exits_0(tmp_path):
    state = tmp_path / "state"
    cmd = [sys.executable, "-m", "robot_app", "--config", str(_fake_config(tmp_path)), "run",
           "--state-dir", str(state)]
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=os.environ | {"PYTHONUNBUFFERED": "1"})
    try:
        assert _wait_for(state / "robot.tty"), p.stderr.read1().decode() if p.poll() else ""
        from robot_app.cli_run import send_line
        end = time.monotonic() + 10
        while "idle" not in send_line(str(state / "robot.tty"), "STATUS"):
            assert time.monotonic() < end
            time.sleep(0.1)
        p.send_signal(signal.SIGTERM)
        assert p.wait(10) == 0
    finally:
        if p.poll() is None:
            p.kill()
    err = p.stderr.read().decode()
    assert "shutting down" in err and "Traceback" not in err
    assert (state / "tags.sqlite").exists() and not (state / "robot.tty").exists()


def test_a_config_error_exits_78_naming_the_key(tmp_path):
    cfg = _fake_config(tmp_path)
    cfg.write_text(cfg.read_text().replace("budget_s = 0.02", "budget_s = -1"))
    r = subprocess.run([sys.executable, "-m", "robot_app", "--config", str(cfg), "run",
                        "--state-dir", str(tmp_path / "s")], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 78
    assert "[process] budget_s = -1" in r.stderr and "must be above 0" in r.stderr
