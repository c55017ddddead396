"""SIGKILL at random moments during exploration: the robot's process on the simulator (a
real subprocess, driven over its command pty) is killed, restarted and told to explore
on, again and again; after every restart the store opens and every tag acknowledged on
the port before the kill is there, with at least the explorations it had."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent.parent
OFFICE = REPO / "config" / "scenes" / "office.toml"


def sim_config(folder: Path) -> Path:
    """The shipped configuration on the simulator's drivers, without the live view."""
    text = (REPO / "config" / "robot.toml").read_text()
    for drv in ("kobuki", "hokuyo", "usb"):
        text = text.replace(f'driver = "{drv}"', 'driver = "sim"', 1)
    text = text.replace("fps = 30.0", "fps = 20.0", 1)
    head, _, tail = text.partition("[viewer]")
    cfg = folder / "robot.toml"
    cfg.write_text(head + "[viewer]" + tail.replace("enabled = true", "enabled = false", 1))
    return cfg


def start(cfg: Path, state: Path, log: Path) -> subprocess.Popen:
    """The process, up and idle, its map loaded and its pose set."""
    from robot_app.cli_run import send_line
    from sim.sim_scene import load_sim_scene
    tty = state / "robot.tty"
    if tty.is_symlink():
        tty.unlink()                       # a killed process leaves its link behind
    p = subprocess.Popen([sys.executable, "-m", "robot_app", "--config", str(cfg), "run",
                          "--state-dir", str(state), "--sim", str(OFFICE)], cwd=REPO,
                         stdout=subprocess.DEVNULL, stderr=open(log, "a"))
    end = time.monotonic() + 60
    while not tty.exists():
        if p.poll() is not None or time.monotonic() > end:
            raise RuntimeError(f"the robot did not come up (see {log})")
        time.sleep(0.05)
    while '"state":"idle"' not in send_line(str(tty), "STATUS"):
        if time.monotonic() > end:
            raise RuntimeError(f"the robot did not reach idle (see {log})")
        time.sleep(0.1)
    s = load_sim_scene(OFFICE).start
    send_line(str(tty), "MAP LOAD NAME=office")
    send_line(str(tty), f"POSE X={s.x} Y={s.y} A={s.theta}")
    return p


def tags(tty: str) -> dict[str, dict]:
    from robot_app.cli_run import send_line
    reply = send_line(tty, "TAGS")
    if not reply.startswith("ok "):
        raise RuntimeError(f"TAGS: {reply}")
    return {o["id"]: o["tag"] for o in json.loads(reply[3:]) if o["tag"] is not None}


@dataclass
class KillReport:
    kills: int = 0
    restarts_ok: int = 0
    tags_acknowledged: int = 0
    tags_kept: int = 0
    lost: list[str] = field(default_factory=list)


def _check(tty: str, seen: dict[str, int], rep: KillReport, label: str) -> dict[str, dict]:
    """After a restart: every tag ``seen`` before the kill is there, with at least the
    explorations it had then; returns the tags now."""
    now = tags(tty)
    rep.restarts_ok += 1
    for oid, n in seen.items():
        if oid in now and now[oid]["explorations"] >= n:
            rep.tags_kept += 1
        else:
            rep.lost.append(f"{label}: {oid}")
    rep.tags_acknowledged += len(seen)
    return now


def kill_campaign(work: Path, kills: int, seed: int = 0, max_wait_s: float = 12.0,
                  progress: Callable[[str], None] | None = None) -> KillReport:
    """``kills`` SIGKILLs, each after a random 1..``max_wait_s`` s of exploring."""
    from robot_app.cli_run import send_line
    from robot_app.mapping.localise import grid_from_segments
    from robot_app.statedir import StateDir
    from sim.sim_scene import load_sim_scene
    rng = np.random.default_rng(seed)
    work.mkdir(parents=True, exist_ok=True)
    cfg, state = sim_config(work), work / "state"
    sc = load_sim_scene(OFFICE)
    StateDir(state).save_map(grid_from_segments(sc.walls, sc.objects), "office")
    tty = str(state / "robot.tty")
    rep = KillReport()
    seen: dict[str, int] = {}
    for k in range(kills):
        p = start(cfg, state, work / "run.log")
        try:
            now = _check(tty, seen, rep, f"kill {k}")
            # explore on; once all are known, again from the start
            again = " AGAIN=1" if len(now) >= 7 else ""
            send_line(tty, "EXPLORE" + again)
            time.sleep(float(rng.uniform(1.0, max_wait_s)))
            seen = {oid: t["explorations"] for oid, t in tags(tty).items()}
            p.send_signal(signal.SIGKILL)
            p.wait(10)
            rep.kills += 1
            if progress is not None:
                progress(f"kills: {k + 1}/{kills}, {len(seen)} tags acknowledged")
        finally:
            if p.poll() is None:
                p.kill()
    p = start(cfg, state, work / "run.log")
    try:
        _check(tty, seen, rep, "last")
        send_line(tty, "SHUTDOWN")
        p.wait(20)
    finally:
        if p.poll() is None:
            p.kill()
    return rep
