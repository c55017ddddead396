"""The robot's memory of objects: footprints, haptic tags and explorations (SQLite).

WAL mode and one transaction per change, so a process killed mid-write loses nothing
that was committed and leaves nothing half-written. The file carries an application id
and a schema version (``user_version``); older schemas are migrated in place, a file
that is corrupt, foreign (another program's database) or newer than this code is a clear
error and is never overwritten. Tags attach to an object identity and, when the object
has one, to its visual class; an exploration refines both.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sqlite3
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from robot_app.errors import RobotAppError
from robot_app.haptic_tag import HapticTag, TagError

APPLICATION_ID = 0x52424854          # "RBHT"
SCHEMA_VERSION = 2


class StoreError(RobotAppError):
    """The store file cannot be used as it is."""


def _damage_named(method):
    """SQLite's own errors from a damaged file (what a quick check at open cannot see:
    a page found broken only when read) become a :class:`StoreError` naming the file."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: the database is damaged ({exc}); it was left as "
                             f"it is") from None
    return wrapper


@dataclass(frozen=True)
class StoredObject:
    id: str
    footprint: list[tuple[float, float]]     # polygon in map coordinates (m)
    visual_class: str | None
    tag: HapticTag | None


TABLES = {"objects", "tags", "explorations"}
SCHEMA_V2 = """
CREATE TABLE objects (id TEXT PRIMARY KEY, footprint TEXT NOT NULL, visual_class TEXT);
CREATE TABLE tags (owner TEXT PRIMARY KEY, tag TEXT NOT NULL, samples TEXT NOT NULL,
                   updated_s REAL NOT NULL);
CREATE TABLE explorations (seq INTEGER PRIMARY KEY AUTOINCREMENT,
                           object_id TEXT NOT NULL REFERENCES objects(id),
                           t_s REAL NOT NULL, tag TEXT NOT NULL, failed INTEGER NOT NULL);
"""


def _migrate_1_to_2(db: sqlite3.Connection) -> None:
    """Version 1 kept one tag per object (tags.object_id, no samples) and no classes."""
    db.execute("ALTER TABLE objects ADD COLUMN visual_class TEXT")
    db.execute("ALTER TABLE tags RENAME TO tags_v1")
    db.execute("CREATE TABLE tags (owner TEXT PRIMARY KEY, tag TEXT NOT NULL, "
               "samples TEXT NOT NULL, updated_s REAL NOT NULL)")
    for object_id, tag_json, updated in db.execute(
            "SELECT object_id, tag, updated_s FROM tags_v1").fetchall():
        tag = HapticTag.from_json(json.loads(tag_json))
        db.execute("INSERT INTO tags VALUES (?, ?, ?, ?)",
                   (f"object:{object_id}", json.dumps(tag.to_json()),
                    json.dumps(tag.samples), updated))
    db.execute("DROP TABLE tags_v1")
    db.execute("ALTER TABLE explorations ADD COLUMN failed INTEGER NOT NULL DEFAULT 0")


MIGRATIONS = {1: _migrate_1_to_2}


class TagStore:
    """Open (or create) the store at ``path``."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        fresh = not self.path.exists() or self.path.stat().st_size == 0
        try:
            # one owner at a time, but not always the thread that opened it: the loop
            # opens it while booting and the process may close it on its way out
            self.db = sqlite3.connect(self.path, isolation_level=None, timeout=5.0,
                                      check_same_thread=False)
            self.db.execute("PRAGMA foreign_keys = ON")
            app_id = self.db.execute("PRAGMA application_id").fetchone()[0]
            version = self.db.execute("PRAGMA user_version").fetchone()[0]
            tables = [r[0] for r in self.db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")]
        except sqlite3.DatabaseError as exc:
            db = getattr(self, "db", None)
            if db is not None:
                db.close()               # no -wal or -shm left beside a file it refused
            raise StoreError(f"{self.path}: not a readable SQLite database ({exc}); it was "
                             f"left untouched") from None
        if fresh or (not tables and app_id == 0):
            self._create()
            return
        if app_id != APPLICATION_ID:
            self.db.close()
            raise StoreError(f"{self.path}: a database of another program (application id "
                             f"{app_id:#x}, tables {', '.join(tables) or 'none'}); it was left "
                             f"untouched")
        if version > SCHEMA_VERSION:
            self.db.close()
            raise StoreError(f"{self.path}: schema version {version} is newer than this "
                             f"robot-app ({SCHEMA_VERSION}); it was left untouched")
        missing = sorted(TABLES - set(tables))
        if missing and version >= SCHEMA_VERSION:
            self.db.close()
            raise StoreError(f"{self.path}: a robot-app store without its table(s) "
                             f"{', '.join(missing)}; it was left untouched")
        try:
            check = self.db.execute("PRAGMA quick_check").fetchone()[0]
        except sqlite3.DatabaseError as exc:     # too damaged even to be checked
            check = str(exc)
        if check != "ok":
            self.db.close()
            raise StoreError(f"{self.path}: the database is damaged ({check}); it was left "
                             f"untouched")
        self.db.execute("PRAGMA journal_mode = WAL")
        while version < SCHEMA_VERSION:
            with self._transaction():
                MIGRATIONS[version](self.db)
                version += 1
                self.db.execute(f"PRAGMA user_version = {version}")

    def _create(self) -> None:
        self.db.execute("PRAGMA journal_mode = WAL")
        with self._transaction():
            for stmt in SCHEMA_V2.strip().split(";"):
                if stmt.strip():
                    self.db.execute(stmt)
            self.db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            self.db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    class _Tx:
        def __init__(self, store: TagStore) -> None:
            self.store = store

        def __enter__(self) -> sqlite3.Connection:
            self.store.db.execute("BEGIN IMMEDIATE")
            return self.store.db

        def __exit__(self, exc_type, *_: object) -> None:
            self.store.db.execute("ROLLBACK" if exc_type else "COMMIT")
            if not exc_type:
                self.store.revision += 1

    #: counts this connection's committed writes: a reader that kept the last value it saw
    #: knows whether to read the objects again
    revision = 0

    def _transaction(self) -> TagStore._Tx:
        return TagStore._Tx(self)

    def close(self) -> None:
        self.db.close()

    # --- objects ----------------------------------------------------------------------

    @_damage_named
    def add_object(self, object_id: str, footprint: list[tuple[float, float]],
                   visual_class: str | None = None) -> None:
        """Add an object, or update its footprint (it was moved) and class."""
        if len(footprint) < 3:
            raise StoreError(f"object {object_id!r}: a footprint needs 3 or more points")
        with self._transaction() as db:
            db.execute("INSERT INTO objects VALUES (?, ?, ?) ON CONFLICT(id) DO UPDATE SET "
                       "footprint = excluded.footprint, visual_class = excluded.visual_class",
                       (object_id, json.dumps([list(map(float, p)) for p in footprint]),
                        visual_class))

    def _json(self, where: str, text: Any) -> Any:
        """A stored JSON column, or :class:`StoreError` naming the row (left as it is)."""
        try:
            return json.loads(text)
        except (TypeError, ValueError) as exc:
            raise StoreError(f"{self.path}: {where} is not valid JSON ({exc}); the row was "
                             f"left as it is") from None

    def _tag(self, owner: str) -> HapticTag | None:
        row = self.db.execute("SELECT tag, samples FROM tags WHERE owner = ?",
                              (owner,)).fetchone()
        if row is None:
            return None
        try:
            tag = HapticTag.from_json(self._json(f"tags[{owner}].tag", row[0]), owner)
        except TagError as exc:
            raise StoreError(f"{self.path}: tags[{owner}].tag: {exc}; the row was left as "
                             f"it is") from None
        samples = self._json(f"tags[{owner}].samples", row[1])
        if not isinstance(samples, dict):
            raise StoreError(f"{self.path}: tags[{owner}].samples must be a JSON object; the "
                             f"row was left as it is")
        return replace(tag, samples=samples)

    @_damage_named
    def object(self, object_id: str) -> StoredObject:
        row = self.db.execute("SELECT footprint, visual_class FROM objects WHERE id = ?",
                              (object_id,)).fetchone()
        if row is None:
            raise StoreError(f"no object {object_id!r} in {self.path}")
        where = f"objects[{object_id}].footprint"
        pts = self._json(where, row[0])
        if not isinstance(pts, list) or len(pts) < 3 or not all(
                isinstance(p, list) and len(p) == 2 and all(
                    isinstance(v, int | float) and not isinstance(v, bool)
                    and math.isfinite(v) for v in p) for p in pts):
            raise StoreError(f"{self.path}: {where} must be 3 or more finite [x, y] points; "
                             f"the row was left as it is")
        return StoredObject(object_id, [tuple(p) for p in pts], row[1],
                            self.tag_for(object_id))

    @_damage_named
    def objects(self) -> list[StoredObject]:
        return [self.object(r[0]) for r in self.db.execute("SELECT id FROM objects ORDER BY id")]

    @_damage_named
    def tag_for(self, object_id: str) -> HapticTag | None:
        """The object's own tag, else its visual class's tag, else None (unknown)."""
        own = self._tag(f"object:{object_id}")
        if own is not None:
            return own
        row = self.db.execute("SELECT visual_class FROM objects WHERE id = ?",
                              (object_id,)).fetchone()
        return self._tag(f"class:{row[0]}") if row and row[0] else None

    @_damage_named
    def class_tag(self, visual_class: str) -> HapticTag | None:
        return self._tag(f"class:{visual_class}")

    # --- explorations -------------------------------------------------------------

    @_damage_named
    def record_exploration(self, object_id: str, measured: HapticTag, failed: bool = False,
                           t_s: float | None = None) -> HapticTag:
        """Store one exploration and refine the object's (and its class's) tag, in one
        transaction. Returns the object's refined tag."""
        t_s = time.time() if t_s is None else t_s
        with self._transaction() as db:
            row = db.execute("SELECT visual_class FROM objects WHERE id = ?",
                             (object_id,)).fetchone()
            if row is None:
                raise StoreError(f"no object {object_id!r} in {self.path}: add it first")
            db.execute("INSERT INTO explorations (object_id, t_s, tag, failed) "
                       "VALUES (?, ?, ?, ?)", (object_id, t_s, json.dumps(measured.to_json()),
                                               int(failed)))
            owners = [f"object:{object_id}"] + ([f"class:{row[0]}"] if row[0] else [])
            refined = None
            for owner in owners:
                old = self._tag(owner) or HapticTag()
                new = old.refine(measured, failed)
                db.execute("INSERT INTO tags VALUES (?, ?, ?, ?) ON CONFLICT(owner) DO UPDATE "
                           "SET tag = excluded.tag, samples = excluded.samples, "
                           "updated_s = excluded.updated_s",
                           (owner, json.dumps(new.to_json()), json.dumps(new.samples), t_s))
                refined = refined or new
            return refined

    @_damage_named
    def history(self, object_id: str) -> list[tuple[float, HapticTag, bool]]:
        return [(t, HapticTag.from_json(json.loads(tag)), bool(f)) for t, tag, f in
                self.db.execute("SELECT t_s, tag, failed FROM explorations WHERE object_id = ?"
                                " ORDER BY seq", (object_id,))]
