"""Exploration survives kill -9: the robot's process on the simulator (a real subprocess,
driven over its command pty) is killed in the middle of an exploration; after a restart,
EXPLORE continues from the store: the object whose tag was acknowledged is not probed
again and its tag is still there."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from robot_app.cli_run import send_line
from robot_app.mapping.localise import grid_from_segments
from robot_app.statedir import StateDir
from sim.sim_scene import load_sim_scene

REPO = Path(__file__).resolve().parent.parent
OFFICE = REPO / "config" / "scenes" / "office.toml"
FIRST, SECOND = "obj_3.0_2.4", "obj_2.0_0.6"        # the stool, the paper bin


def _config(tmp_path: Path) -> Path:
    text = (REPO / "config" / "robot.toml").read_text()
    for drv in ("kobuki", "hokuyo", "usb"):
        text = text.replace(f'driver = "{drv}"', 'driver = "sim"', 1)
    text = text.replace("fps = 30.0", "fps = 20.0", 1)
    cfg = tmp_path / "robot.toml"
    cfg.write_text(text)
    return cfg


def _start(cfg: Path, state: Path) -> subprocess.Popen:
    tty = state / "robot.tty"
    if tty.is_symlink():
        tty.unlink()                 # a killed process leaves its link behind
    p = subprocess.Popen([sys.executable, "-m", "robot_app", "--config", str(cfg), "run",
                          "--state-dir", str(state), "--sim", str(OFFICE)], cwd=REPO,
                         stdout=subprocess.DEVNULL, stderr=open(state.parent / "run.log", "a"))
    try:
        end = time.monotonic() + 30
        while not tty.exists():
            assert p.poll() is None and time.monotonic() < end
            time.sleep(0.05)
        while '"state":"idle"' not in send_line(str(tty), "STATUS"):
            assert time.monotonic() < end
            time.sleep(0.1)
        s = load_sim_scene(OFFICE).start
        assert send_line(str(tty), "MAP LOAD NAME=office").startswith("ok")
        assert send_line(str(tty), f"POSE X={s.x} Y={s.y} A={s.theta}").startswith("ok")
    except BaseException:
        p.kill()                     # a start that failed leaves no robot running behind
        p.wait(10)
        raise
    return p


def _tags(tty: str) -> dict:
    reply = send_line(tty, "TAGS")
    assert reply.startswith("ok "), reply
    return {o["id"]: o["tag"] for o in json.loads(reply[3:])}


def test_kill_9_in_the_middle_of_exploring_loses_no_acknowledged_tag(tmp_path):
    cfg, state = _config(tmp_path), tmp_path / "state"
    sc = load_sim_scene(OFFICE)
    StateDir(state).save_map(grid_from_segments(sc.walls, sc.objects), "office")
    tty = str(state / "robot.tty")
    p = _start(cfg, state)
    try:
        assert send_line(tty, f"EXPLORE IDS={FIRST},{SECOND}").startswith("ok exploring 2")
        end = time.monotonic() + 240
        while FIRST not in _tags(tty):
            assert time.monotonic() < end and p.poll() is None
            time.sleep(0.2)
        p.send_signal(signal.SIGKILL)                  # mid-way to the second object
        p.wait(10)
    finally:
        if p.poll() is None:
            p.kill()
    p = _start(cfg, state)
    try:
        acknowledged = _tags(tty)
        assert acknowledged[FIRST] is not None and not acknowledged[FIRST]["fixed"]
        reply = send_line(tty, f"EXPLORE IDS={FIRST},{SECOND}")
        assert reply.startswith("ok exploring 2"), reply
        end = time.monotonic() + 240
        while SECOND not in _tags(tty):
            assert time.monotonic() < end and p.poll() is None
            time.sleep(0.2)
        tags = _tags(tty)
        assert tags[FIRST]["explorations"] == 1        # not probed again
        assert tags[SECOND] is not None
        assert send_line(tty, "SHUTDOWN").startswith("ok")
        assert p.wait(90) == 0          # it finishes writing the probe recordings first
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
    # the second probe's recording is complete; the first one's is complete too, or was
    # still being written when the process was killed and stays under ".partial"
    done = [d.name for d in (state / "probes").iterdir() if not d.name.endswith(".partial")]
    assert any(n.startswith(SECOND) for n in done)
    assert all(n.startswith((FIRST, SECOND)) for n in os.listdir(state / "probes"))
    assert StateDir(state).probe_count() == len(done)
