"""The robot's state directory: what it keeps across restarts.

::

    <state dir>/
      tags.sqlite            haptic tags and objects (robot_app.store.TagStore)
      maps/NAME.yaml + .pgm  maps in map_saver form
      probes/<object>-<time>/  probe recordings
      robot.tty              the command port's pty (a link; only while running)

Every file is written to a temporary file, fsynced and renamed, so a crash at any moment
leaves the old file or the new one. Under systemd the directory is ``$STATE_DIRECTORY``.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from robot_app.errors import MapError, RobotAppError
from robot_app.names import RULE_TEXT, is_file_name
from robot_app.planning.grid import OccupancyGrid
from robot_app.planning.mapio import load_map, save_map
from robot_app.store import TagStore


class StateDirError(RobotAppError):
    """The state directory cannot be used."""


def resolve_state_dir(given: str | None, env: Mapping[str, str] | None = None) -> Path:
    """``--state-dir`` if given, else systemd's ``$STATE_DIRECTORY`` (the first of its
    colon-separated list), else ``$XDG_STATE_HOME/robot-app`` (``~/.local/state``)."""
    env = os.environ if env is None else env
    if given:
        return Path(given)
    if env.get("STATE_DIRECTORY"):
        return Path(env["STATE_DIRECTORY"].split(":")[0])
    base = env.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "robot-app"


def check_name(kind: str, name: str) -> str:
    """A map or object name fit for a file name: letters, digits, '_', '-', '.', at most
    64 characters, not starting with '.' or '-'."""
    if not is_file_name(name):
        raise StateDirError(f"{kind} name {name!r}: must be {RULE_TEXT}")
    return name


class StateDir:
    """The folder and its parts; creating it is the only thing the constructor does."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        try:
            for d in (self.root, self.maps, self.probes):
                d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StateDirError(f"state directory {self.root}: cannot be created "
                                f"({exc.strerror or exc})") from None
        if not os.access(self.root, os.W_OK):
            raise StateDirError(f"state directory {self.root}: not writable by this user")

    @property
    def maps(self) -> Path:
        return self.root / "maps"

    @property
    def probes(self) -> Path:
        return self.root / "probes"

    @property
    def tty(self) -> Path:
        return self.root / "robot.tty"

    @property
    def store_path(self) -> Path:
        return self.root / "tags.sqlite"

    def open_store(self) -> TagStore:
        return TagStore(self.store_path)

    def map_names(self) -> list[str]:
        return sorted(p.stem for p in self.maps.glob("*.yaml"))

    def probe_count(self) -> int:
        """Complete probe recordings (one cut short by a crash stays ``.partial``)."""
        return sum(1 for p in self.probes.iterdir()
                   if p.is_dir() and not p.name.endswith(".partial"))

    def prune_probes(self, max_bytes: int) -> list[str]:
        """Delete the oldest complete probe recordings (by the time they were finished)
        until those left take at most ``max_bytes`` of disk; the newest always stays, and
        one still being written (``.partial``) is never touched. The tags they gave stay
        in the store: a recording is only for replaying the probe. Returns the names
        deleted; ``max_bytes`` 0 keeps everything."""
        if max_bytes <= 0:
            return []
        done = [p for p in self.probes.iterdir() if p.is_dir() and not p.name.endswith(
            ".partial")]
        sized = sorted(((p.stat().st_mtime, p, sum(f.stat().st_size for f in p.rglob("*")
                                                   if f.is_file())) for p in done),
                       key=lambda t: (t[0], t[1].name))
        total = sum(n for _, _, n in sized)
        removed = []
        for _, path, n in sized[:-1]:
            if total <= max_bytes:
                break
            shutil.rmtree(path, ignore_errors=True)
            total -= n
            removed.append(path.name)
        return removed

    def save_map(self, grid: OccupancyGrid, name: str) -> Path:
        """``maps/NAME.yaml`` and ``NAME.pgm``, replacing an older map of that name."""
        return save_map(grid, self.maps / f"{check_name('map', name)}.yaml")

    def load_map(self, name: str) -> OccupancyGrid:
        path = self.maps / f"{check_name('map', name)}.yaml"
        if not path.exists():
            known = ", ".join(self.map_names()) or "none saved yet"
            raise MapError(f"no map {name!r} in {self.maps} (maps: {known})")
        return load_map(path)
