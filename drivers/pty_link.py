"""A pseudo-terminal that an emulator serves behind a stable symlink (Klipper style), so
the real drivers talk to it through a real tty; ``unplug`` / ``replug`` close and
recreate it behind the same path."""

from __future__ import annotations

import os
import pty
import termios
import threading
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


class PtyEmulator:
    """What both protocol emulators share: a pty behind a link, a loop thread, and the
    faults a test or the CLI injects. Subclasses set ``STREAM_FAULTS`` (faults applied to
    the next bytes sent) and implement :meth:`_run`; ``_on_replug`` resets their state."""

    STREAM_FAULTS: tuple[str, ...] = ()
    NAME = "emulator"

    def __init__(self, path: str) -> None:
        self.link = PtyLink(path)
        self.path = str(self.link.path)
        self._faults: list[str] = []
        self._stalled = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def inject(self, fault: str) -> None:
        """'stall', 'resume', 'unplug', 'replug', or one of ``STREAM_FAULTS``."""
        with self._lock:
            if fault == "stall":
                self._stalled = True
            elif fault == "resume":
                self._stalled = False
            elif fault == "unplug":
                self.link.unplug()
            elif fault == "replug":
                self.link.replug()
                self._on_replug()
            elif fault in self.STREAM_FAULTS:
                self._faults.append(fault)
            else:
                known = ", ".join(("stall", "resume", "unplug", "replug") + self.STREAM_FAULTS)
                raise ValueError(f"unknown fault {fault!r} (known: {known})")

    def _on_replug(self) -> None:
        pass

    def _run(self) -> None:
        raise NotImplementedError

    def start(self):
        self._thread = threading.Thread(target=self._run, name=self.NAME, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self.link.close()
