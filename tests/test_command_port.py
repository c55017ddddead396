"""The command port: line splitting, the out-of-band STOP, and the pty it links."""

import os
import select
import threading
import time

from robot_app.process.command_port import CommandPort, PtyTransport, is_stop
from robot_app.process.commands import MAX_LINE


class _Null:
    name = "null"

    def fileno(self):
        return -1

    def read(self):
        return b""

    def write(self, data):
        pass

    def close(self):
        pass


def _port():
    lines, stops = [], []
    p = CommandPort(_Null(), lines.append, lambda: stops.append(len(lines)))
    return p, lines, stops


def test_lines_split_on_any_line_end_and_blank_lines_are_skipped():
    p, lines, _ = _port()
    p.feed(b"STATUS\r\nHE")
    p.feed(b"LP\n\n\rDRIVE V=0.1 W=0\r")
    assert lines == [b"STATUS", b"HELP", b"DRIVE V=0.1 W=0"]


def test_an_overlong_line_is_passed_on_once_and_the_rest_discarded():
    p, lines, _ = _port()
    p.feed(b"X" * 300)
    p.feed(b"Y" * 300 + b"\nSTATUS\n")
    assert len(lines) == 2 and len(lines[0]) == MAX_LINE + 1 and lines[1] == b"STATUS"


def test_stop_acts_before_the_line_is_queued():
    p, lines, stops = _port()
    p.feed(b"drive v=1 w=0\nstop\n")
    assert stops == [1] and lines[-1] == b"stop"
    assert is_stop(b"  Stop  now") and not is_stop(b"STOPPED") and not is_stop(b"")


def test_the_pty_is_linked_and_carries_lines_both_ways(tmp_path):
    link = tmp_path / "robot.tty"
    got = []
    done = threading.Event()
    port = CommandPort(PtyTransport(link), lambda raw: (got.append(raw), done.set()),
                       lambda: None).open()
    try:
        assert link.is_symlink() and os.path.exists(os.readlink(link))
        fd = os.open(link, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(fd, b"STATUS\n")
            assert done.wait(5.0) and got == [b"STATUS"]
            port.write_line("ok fine")
            buf = b""
            end = time.monotonic() + 5.0
            while not buf.endswith(b"\n") and time.monotonic() < end:
                if select.select([fd], [], [], 0.5)[0]:
                    buf += os.read(fd, 100)
            assert buf == b"ok fine\n"
        finally:
            os.close(fd)
        # with no client attached a reply is dropped or buffered, never blocking
        for _ in range(2000):
            port.write_line("// nobody listens")
    finally:
        port.close()
    assert not link.exists()


def test_a_serial_device_serves_as_the_command_port(tmp_path):
    """[commands] port names a serial device: here a pty's slave stands in for a USB serial
    adapter, the test writing on its master as the operator's terminal would."""
    from drivers.pty_link import PtyLink
    from robot_app.process.command_port import SerialTransport, open_transport
    far = PtyLink(tmp_path / "adapter")
    got = []
    done = threading.Event()
    transport = open_transport(str(far.path), 115200, tmp_path / "unused.tty")
    assert isinstance(transport, SerialTransport)
    port = CommandPort(transport, lambda raw: (got.append(raw), done.set()),
                       lambda: None).open()
    try:
        far.write(b"HELP\r\n")
        assert done.wait(5.0) and got == [b"HELP"]
        port.write_line("ok listed")
        buf, end = b"", time.monotonic() + 5.0
        while not buf.endswith(b"\n") and time.monotonic() < end:
            buf += far.read()
            time.sleep(0.01)
        assert buf == b"ok listed\n"
        assert not (tmp_path / "unused.tty").exists()
    finally:
        port.close()
        far.close()
