"""Fuzzing the command port of a running process (fake drivers, simulated clock): random
and mutated lines, each must get exactly one reply; the process stays in a state of its
machine and answers STATUS; the motors never move without a valid DRIVE or a behaviour
that drives."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VALID = ["STATUS", "HELP", "STOP", "RESET", "DRIVE V=0.1 W=0.2 T=0.5", "DRIVE V=-0.1 W=0",
         "MAPPING START", "MAPPING STOP", "MAP SAVE NAME=fuzz", "MAP LOAD NAME=fuzz",
         "POSE X=1 Y=2 A=0.5", "TAGS", "TAGS ID=chair", "GOTO X=1 Y=1", "EXPLORE",
         "PROBE ID=x", "SHUTDOWN"]
NASTY = ["nan", "inf", "-inf", "1e309", "0x10", "", "=", "==", "../../etc", "\x00", "é",
         "\u202e", "V=1", "🙂", " " * 10, "\t", "T=1e9", "W=-1e308", "NAME=" + "a" * 300]


def random_line(rng: np.random.Generator) -> bytes:
    """A valid line mutated 0-3 times, raw random bytes, or random printable text."""
    kind = rng.integers(0, 4)
    if kind == 0:
        return rng.integers(0, 256, int(rng.integers(0, 120)), dtype=np.uint8).tobytes()
    if kind == 1:
        return bytes(rng.integers(32, 127, int(rng.integers(0, 60)), dtype=np.uint8))
    line = VALID[int(rng.integers(0, len(VALID)))]
    for _ in range(int(rng.integers(0, 4))):
        pos = int(rng.integers(0, len(line) + 1))
        op = rng.integers(0, 5)
        if op == 0:
            line = line[:pos] + chr(int(rng.integers(1, 0x2FF))) + line[pos:]
        elif op == 1:
            line = line[:pos] + line[pos + 1:]
        elif op == 2:
            line = line.swapcase()
        elif op == 3:
            line = line[:pos] + NASTY[int(rng.integers(0, len(NASTY)))] + line[pos:]
        else:
            line = line + " " + line
    return line.encode("utf-8", "surrogatepass")


@dataclass
class LineFuzz:
    lines: int = 0
    replies_ok: int = 0
    refused: int = 0
    moved_without_drive: int = 0
    status_failures: int = 0


def fuzz_lines(proc, n: int, seed: int = 0, run_for=None) -> LineFuzz:
    """``n`` lines into ``proc`` (a Process on fakes); the shutdown it may be told to do is
    taken back by keeping the line out (a test of its own covers SHUTDOWN)."""
    from robot_app.process.machine import state_names
    rng = np.random.default_rng(seed)
    res = LineFuzz()
    valid_states = set(state_names())
    robot = proc.robot
    for _ in range(n):
        line = random_line(rng)
        if line.strip().upper().startswith(b"SHUTDOWN"):
            continue
        replies: list[str] = []
        robot.listeners.append(replies.append)
        try:
            reply = robot.handle_line(proc.reactor.monotonic(), line)
        finally:
            robot.listeners.remove(replies.append)
        res.lines += 1
        ours = [r for r in replies if not r.startswith("//")]
        assert len(ours) == 1 and ours[0] == reply, (line, replies)
        res.replies_ok += reply.startswith("ok")
        res.refused += reply.startswith("!!")
        assert robot.state in valid_states, (line, robot.state)
        if run_for is not None:
            run_for(proc, 0.02)
        driving = robot.state.startswith(("teleop", "navigate", "explore"))
        if proc.base.cmd != (0.0, 0.0) and not driving:
            res.moved_without_drive += 1
    if not robot.handle_line(proc.reactor.monotonic(), b"STATUS").startswith("ok"):
        res.status_failures += 1
    return res
