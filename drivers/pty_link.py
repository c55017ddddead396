"""A pseudo-terminal that an emulator serves behind a stable symlink (Klipper style), so
the real drivers talk to it through a real tty; ``unplug`` / ``replug`` close and
recreate it behind the same path."""

from __future__ import annotations

import os
import pty
import termios
import tty
from pathlib import Path


class PtyLink:
    """The emulator's end (``master`` fd) of a pty whose slave is linked at ``path``."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.master: int | None = None
        self.slave_name = ""
        self.open()

    def open(self) -> None:
        master, slave = pty.openpty()
        tty.setraw(slave)                         # no echo, no line discipline
        attrs = termios.tcgetattr(slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        self.slave_name = os.ttyname(slave)
        os.close(slave)                           # the driver opens it by name
        tmp = self.path.with_name(self.path.name + ".new")
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        tmp.symlink_to(self.slave_name)
        os.replace(tmp, self.path)
        os.set_blocking(master, False)
        self.master = master

    def write(self, data: bytes) -> None:
        if self.master is None:
            return
        try:
            os.write(self.master, data)
        except (BlockingIOError, OSError):
            pass                                  # nobody reading: the bytes are lost

    def read(self) -> bytes:
        if self.master is None:
            return b""
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def unplug(self) -> None:
        """Close the pty and remove the link, as a pulled USB cable does."""
        if self.master is not None:
            os.close(self.master)
            self.master = None
        if self.path.is_symlink():
            self.path.unlink()

    def replug(self) -> None:
        self.unplug()
        self.open()

    def close(self) -> None:
        self.unplug()
