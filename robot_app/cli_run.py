"""``robot-app run`` (the robot's process), ``robot-app send`` (a client for its command
port) and ``robot-app diagram`` (its state machine as Mermaid)."""

from __future__ import annotations

import argparse
import sys
import termios
import time
from pathlib import Path

import serial

from robot_app.errors import RobotAppError
from robot_app.statedir import resolve_state_dir

EXIT_REFUSED = 1
EXIT_NO_ANSWER = 2


def cmd_run(args: argparse.Namespace, cfg) -> int:
    from robot_app.process.run import run
    return run(cfg, args.state_dir, args.sim, args.real_time)


def send_line(port: str, line: str, timeout_s: float = 5.0) -> str:
    """Send one line to a command port and return its reply (``ok ...`` or ``!! ...``);
    ``// `` lines that come before it are skipped. Raises RobotAppError."""
    if "\n" in line or "\r" in line:
        raise RobotAppError("send: the line must not contain line ends")
    try:
        ser = serial.Serial(port, 115200, timeout=0.05, exclusive=False)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise RobotAppError(f"send: cannot open {port} ({exc}); is robot-app run "
                            f"running?") from None
    try:
        try:
            termios.tcflush(ser.fileno(), termios.TCIFLUSH)  # replies sent before we came
        except (termios.error, OSError):
            ser.reset_input_buffer()
        ser.write(line.encode("utf-8") + b"\n")
        buf = b""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            buf += ser.read(4096)
            while b"\n" in buf:
                raw, _, buf = buf.partition(b"\n")
                text = raw.decode("utf-8", "replace").rstrip("\r")
                if text.startswith("ok") or text.startswith("!!"):
                    return text
        raise RobotAppError(f"send: no reply from {port} within {timeout_s:g} s")
    finally:
        ser.close()


def cmd_send(args: argparse.Namespace, cfg) -> int:
    port = args.port or str(resolve_state_dir(args.state_dir) / "robot.tty")
    try:
        reply = send_line(port, args.line, args.timeout)
    except RobotAppError as exc:
        print(f"robot-app: error: {exc}", file=sys.stderr)
        return EXIT_NO_ANSWER
    print(reply)
    return 0 if reply.startswith("ok") else EXIT_REFUSED


def cmd_diagram(args: argparse.Namespace, cfg) -> int:
    from robot_app.process.machine import mermaid
    text = mermaid()
    if args.out:
        try:
            Path(args.out).write_text(text + "\n", encoding="utf-8")
        except OSError as exc:
            raise RobotAppError(f"{args.out}: cannot write ({exc})") from None
        print(f"diagram: wrote {args.out}")
    else:
        print(text)
    return 0


def add_commands(sub) -> None:
    r = sub.add_parser("run", help="the robot's process: state machine, drivers, command "
                       "port (the systemd service runs this)")
    r.add_argument("--state-dir", help="where tags, maps and probes are kept (default: "
                   "$STATE_DIRECTORY, else ~/.local/state/robot-app)")
    r.add_argument("--sim", metavar="SCENE", help="run on the simulator's drivers in this "
                   "scene file (config/scenes/*.toml)")
    r.add_argument("--real-time", action="store_true", help="with --sim: pace the "
                   "simulation to the wall clock (default: as fast as it can)")
    r.set_defaults(func=cmd_run)
    s = sub.add_parser("send", help="send one line to a running robot's command port and "
                       "print the reply (exit 0 on ok, 1 on !!)")
    s.add_argument("line", metavar="LINE", help='e.g. "STATUS" or "DRIVE V=0.1 W=0 T=2"')
    s.add_argument("--port", help="the port (default: <state dir>/robot.tty)")
    s.add_argument("--state-dir", help="the running robot's state directory")
    s.add_argument("--timeout", type=float, default=5.0, help="seconds to wait (default 5)")
    s.set_defaults(func=cmd_send)
    d = sub.add_parser("diagram", help="the state machine as a Mermaid state diagram")
    d.add_argument("--out", help="write it to this file (default: stdout)")
    d.set_defaults(func=cmd_diagram)
