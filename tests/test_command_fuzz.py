"""The command port fuzzed: random and mutated lines, split into random chunks, always
get exactly one reply each, and the process never fails on them."""

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_app.process.command_port import CommandPort
from tests.process_helpers import fake_process, run_for

VALID = ["STATUS", "HELP", "STOP", "RESET", "DRIVE V=0.1 W=0.2 T=0.5", "DRIVE V=-0.1 W=0",
         "MAPPING START", "MAPPING STOP", "MAP SAVE NAME=fuzz", "MAP LOAD NAME=fuzz",
         "POSE X=1 Y=2 A=0.5", "TAGS", "TAGS ID=chair"]
NASTY = ["nan", "inf", "-inf", "1e309", "0x10", "", "=", "==", "../../etc", "\x00", "é",
         "\u202e", "V=1", "🙂", " " * 10, "\t"]


@st.composite
def mutated(draw):
    line = draw(st.sampled_from(VALID))
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["insert", "delete", "case", "nasty", "repeat"]))
        pos = draw(st.integers(0, len(line)))
        if op == "insert":
            line = line[:pos] + draw(st.text(max_size=4)) + line[pos:]
        elif op == "delete":
            line = line[:pos] + line[pos + 1:]
        elif op == "case":
            line = line.swapcase()
        elif op == "nasty":
            line = line[:pos] + draw(st.sampled_from(NASTY)) + line[pos:]
        else:
            line = line + " " + line
    return line.encode("utf-8", "surrogatepass")


LINES = st.one_of(mutated(), st.binary(max_size=300),
                  st.text(max_size=40).map(lambda t: t.encode("utf-8", "surrogatepass")))


@pytest.fixture(scope="module")
def proc(tmp_path_factory):
    p = fake_process(tmp_path_factory.mktemp("fuzz"))
    run_for(p, 0.5)
    yield p
    p.close()


def _one_reply_each(proc, lines: list[bytes]) -> None:
    if proc.robot.state == "shutdown":
        return
    for raw in lines:
        if proc.robot.state == "shutdown":
            break
        reply = proc.robot.handle_line(proc.reactor.monotonic(), raw)
        assert reply.startswith("ok") or reply.startswith("!! "), reply
        assert "\n" not in reply and "\r" not in reply
        run_for(proc, 0.03)
    assert proc.reactor.stats.errors == 0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lines=st.lists(LINES.filter(lambda b: b"SHUTDOWN" not in b.upper()), max_size=8))
def test_random_and_mutated_lines_get_one_reply_each(proc, lines):
    _one_reply_each(proc, lines)


@settings(max_examples=150, deadline=None)
@given(data=st.lists(st.binary(max_size=120), max_size=12), cuts=st.lists(st.integers(0, 60)))
def test_the_port_delivers_each_line_once_however_the_bytes_are_split(data, cuts):
    lines, stops = [], []
    port = CommandPort(None, lines.append, lambda: stops.append(1))
    stream = b"\n".join(data) + b"\n"
    i = 0
    for c in cuts:
        port.feed(stream[i:i + c])
        i += c
    port.feed(stream[i:])
    expect = [x for x in re.split(rb"\r\n|\r|\n", stream) if x.strip()]
    # an over-long line is delivered once, cut; the others as they were
    assert len(lines) == len(expect)
    for got, want in zip(lines, expect, strict=True):
        assert got == want or (len(want) > 257 and got == want[:257])


def test_the_campaigns_line_fuzzer_finds_no_defect_in_its_lines(tmp_path):
    """The reliability campaign's own fuzzer (bench/reliability.py runs 10^5): one reply
    per line, a state of the machine after each, no motion without a drive, STATUS
    answering at the end."""
    from robot_app.reliability.commands import fuzz_lines
    from tests.process_helpers import run_until
    proc = fake_process(tmp_path)
    try:
        run_until(proc, lambda: proc.robot.state == "idle")
        r = fuzz_lines(proc, 600, seed=9, run_for=run_for)
    finally:
        proc.close()
    assert r.lines > 550 and r.refused > 300 and r.replies_ok > 15
    assert r.moved_without_drive == 0 and r.status_failures == 0
