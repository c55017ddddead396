"""MCAP files for a Foxglove context: ``recordings/<UTC start time>.mcap`` in the state
dir, rotated by size and age, the oldest deleted beyond a total size. Chunks are closed at
least every ``flush_s``: a crash or kill -9 loses only the chunk being written, and the
file stays readable up to its last complete chunk (:mod:`robot_app.recording.reader`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import foxglove
import structlog
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from robot_app.config import RecordingSection

log = structlog.get_logger("recording")

SUFFIX = ".mcap"
#: a chunk this large (uncompressed, bytes) is closed even before ``flush_s``
CHUNK_BYTES = 4 << 20


def recording_files(folder: Path) -> list[Path]:
    """The folder's recordings, oldest first (their names are their UTC start times)."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix == SUFFIX and p.is_file())


class McapRecorder:
    """Records ``context``'s channels into ``folder``. Call :meth:`tick` from the loop
    (it flushes and rotates when due, cheaply otherwise) and :meth:`close` at the end.
    ``on_new_file(path)`` runs after each new file opens, so the caller can write what a
    file must hold from its start (the map, static transforms). A recording that cannot
    be written (a full disk) is given up with a warning; the robot runs on."""

    def __init__(self, folder: Path, cfg: RecordingSection, context: foxglove.Context,
                 wall: Callable[[], float] = time.time,
                 on_new_file: Callable[[Path], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.folder = Path(folder)
        self.cfg = cfg
        self.context = context
        self.wall = wall                 # names the files (UTC)
        self.clock = clock               # times flushes and rotation (a clock step of
        #                                  the wall's must not stop them)
        self.on_new_file = on_new_file
        self.path: Path | None = None
        self.error: str | None = None
        self.files_opened = 0
        self._writer = None
        self._opened_s = 0.0
        self._flushed_s = 0.0

    def _options(self) -> MCAPWriteOptions:
        comp = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4,
                "none": None}[self.cfg.compression]
        return MCAPWriteOptions(compression=comp, chunk_size=CHUNK_BYTES, profile="",
                                compression_threads=0)

    def _new_name(self, now: float) -> Path:
        base = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(now))
        path, k = self.folder / f"{base}{SUFFIX}", 1
        while path.exists():
            path, k = self.folder / f"{base}-{k}{SUFFIX}", k + 1
        return path

    def open(self) -> Path | None:
        """Begin a new file (closing the current one); None when it cannot be made."""
        self._close_writer()
        self.path = None                 # the file just closed may be pruned too
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.prune(keep_bytes=int(self.cfg.max_total_mb * 1e6))
            path = self._new_name(self.wall())
            self._writer = foxglove.open_mcap(path, context=self.context,
                                              writer_options=self._options())
        except (OSError, RuntimeError) as exc:       # the SDK raises these for its I/O
            self._give_up(f"cannot open a recording in {self.folder}: {exc}")
            return None
        self.path = path
        self.files_opened += 1
        self._opened_s = self._flushed_s = self.clock()
        log.info("recording", path=str(path))
        if self.on_new_file is not None:
            self.on_new_file(path)
        return path

    def tick(self, hold: bool = False) -> None:
        """Flush every ``flush_s``; rotate past ``max_file_mb`` or ``max_file_age_s``,
        unless ``hold`` (a probe under way keeps its file)."""
        if self._writer is None:
            return
        now = self.clock()
        if now - self._flushed_s < self.cfg.flush_s:
            return
        self._flushed_s = now
        try:
            self._writer.flush()
            size = self.path.stat().st_size
        except (OSError, RuntimeError) as exc:
            self._give_up(f"cannot write {self.path}: {exc}")
            return
        if not hold and (size >= self.cfg.max_file_mb * 1e6
                         or now - self._opened_s >= self.cfg.max_file_age_s):
            self.open()

    def prune(self, keep_bytes: int) -> list[Path]:
        """Delete the oldest recordings (never the open one) until the rest take at most
        ``keep_bytes``; 0 keeps every one. Returns what was deleted."""
        if keep_bytes <= 0:
            return []
        files, sizes = [], {}
        for p in recording_files(self.folder):
            if p == self.path:
                continue
            try:
                sizes[p] = p.stat().st_size
                files.append(p)
            except OSError:              # gone meanwhile (someone cleaned up)
                continue
        total = sum(sizes.values())
        gone = []
        for p in files:
            if total <= keep_bytes:
                break
            try:
                p.unlink()
            except OSError:
                continue
            total -= sizes[p]
            gone.append(p)
        if gone:
            log.info("recordings deleted", files=[p.name for p in gone],
                     max_total_mb=self.cfg.max_total_mb)
        return gone

    def _give_up(self, why: str) -> None:
        self.error = why
        log.warning("recording stopped", why=why)
        self._writer = None

    def _close_writer(self) -> None:
        w, self._writer = self._writer, None
        if w is not None:
            try:
                w.close()
            except (OSError, RuntimeError) as exc:
                log.warning("recording not closed cleanly", path=str(self.path), error=str(exc))

    def close(self) -> None:
        """Finish the current file (its summary and footer)."""
        self._close_writer()
