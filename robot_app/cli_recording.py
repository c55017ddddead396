"""``robot-app replay RECORDING.mcap [--viewer]``: what a recording holds (JSON), and with
``--viewer`` the recording served to Foxglove at its original pace, on the live view's
address, for looking at yesterday's run."""

from __future__ import annotations

import argparse
import json
import sys
import time

import foxglove

from robot_app.errors import RobotAppError
from robot_app.recording.reader import RecordingError
from robot_app.recording.replay import Replayer, summary


def cmd_replay(args: argparse.Namespace, cfg) -> int:
    info = summary(args.recording)
    if info["messages"] == 0:
        raise RecordingError(f"{args.recording}: no messages")
    if args.picture:
        from robot_app.recording.picture import run_picture
        from robot_app.render import write_png
        info["picture"] = str(write_png(args.picture, run_picture(args.recording)))
    if args.viewer:
        ctx = foxglove.Context()
        host = args.host or cfg.viewer.host
        port = cfg.viewer.port if args.port is None else args.port
        try:
            server = foxglove.start_server(name="robot-app replay", host=host, port=port,
                                           context=ctx)
        except (OSError, RuntimeError) as exc:
            raise RobotAppError(f"replay: cannot listen on {host}:{port}: {exc}") from None
        print(f"replay: serving {args.recording} on ws://{host}:{server.port} "
              f"({info['duration_s']:.1f} s at {args.speed:g}x); open it in Foxglove",
              file=sys.stderr)
        try:
            time.sleep(args.wait)        # time for a viewer to connect before the start
            total = info["messages"]
            sent = Replayer(ctx).play(
                args.recording, args.speed,
                progress=lambda n, t: print(f"replay: {n}/{total} messages, {t:.1f} s",
                                            file=sys.stderr))
            info["sent"] = sent
        finally:
            server.stop()
    print(json.dumps(info))
    return 0


def _speed(text: str) -> float:
    v = float(text)
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{text}: a speed factor is 0 (at once) or above")
    return v


def add_commands(sub) -> None:
    r = sub.add_parser("replay", help="what a recording holds; with --viewer, serve it to "
                       "Foxglove at its original pace")
    r.add_argument("recording", metavar="RECORDING.mcap")
    r.add_argument("--viewer", action="store_true",
                   help="serve it on the live view's address ([viewer] host and port)")
    r.add_argument("--host", help="listen here instead of [viewer] host")
    r.add_argument("--port", type=int, help="... and on this port (0: any free one)")
    r.add_argument("--speed", type=_speed, default=1.0,
                   help="times the original pace (default 1; 0: as fast as it goes)")
    r.add_argument("--picture", metavar="PNG", help="also draw the run: the foam overlay at "
                   "its largest force, the force and the machine's state over time")
    r.add_argument("--wait", type=float, default=2.0,
                   help="seconds to wait for a viewer before playing (default 2)")
    r.set_defaults(func=cmd_replay)
