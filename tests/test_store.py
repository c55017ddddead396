"""Haptic tags and their SQLite store: refinement, migration, corruption, kill -9."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from robot_app.haptic_tag import HapticTag, TagError
from robot_app.store import APPLICATION_ID, StoreError, TagStore

BOX = [(0.0, 0.0), (0.4, 0.0), (0.4, 0.4), (0.0, 0.4)]


def test_undefined_is_not_zero_and_json_round_trips():
    t = HapticTag(static_friction_n=8.1, deformability=0.0, fixed=False)
    doc = t.to_json()
    assert doc == {"static_friction_n": 8.1, "deformability": 0.0, "fixed": False,
                   "explorations": 0, "failures": 0}
    back = HapticTag.from_json(doc)
    assert back.dynamic_friction_n is None and back.deformability == 0.0
    assert back == t


@pytest.mark.parametrize("doc,message", [
    ({"static_friction_n": "heavy"}, r"static_friction_n = 'heavy': must be a finite number"),
    ({"fixed": "yes"}, r"fixed = 'yes': must be true, false or absent"),
    ({"deformability": 1.5}, r"deformability = 1.5: must be 0 to 1"),
    ({"explorations": 1, "failures": 2}, r"failures = 2: must not exceed explorations = 1"),
    ({"primitive": "blob"}, r"primitive = 'blob'"),
    ({"weight": 3}, r"unknown key\(s\) weight"),
    ({"frames": -2}, r"frames = -2: must be a count"),
    ({"travel_m": float("nan")}, r"travel_m = nan: must be a finite distance"),
])
def test_bad_tags_name_the_key(doc, message):
    with pytest.raises(TagError, match=message):
        HapticTag.from_json(doc, "objects[2].tag")


def test_the_evidence_travels_with_the_tag_and_adds_up():
    t = HapticTag(static_friction_n=8.1, fixed=False, explorations=1, frames=40,
                  travel_m=0.031)
    assert HapticTag.from_json(t.to_json()) == t
    old = HapticTag.from_json({"static_friction_n": 8.1, "explorations": 1})  # before it
    assert old.frames == 0 and old.travel_m == 0.0 and "frames" not in old.to_json()
    both = HapticTag().refine(t).refine(HapticTag(static_friction_n=7.9, frames=25,
                                                  travel_m=0.02))
    assert both.frames == 65 and both.travel_m == pytest.approx(0.051)


def test_refinement_keeps_running_means_and_votes():
    t = HapticTag()
    t = t.refine(HapticTag(static_friction_n=8.0, dynamic_friction_n=7.0, fixed=False))
    t = t.refine(HapticTag(static_friction_n=9.0, fixed=False))      # no motion phase
    t = t.refine(HapticTag(static_friction_n=10.0, dynamic_friction_n=8.0, fixed=True),
                 failed=True)
    assert t.static_friction_n == pytest.approx(9.0)
    assert t.dynamic_friction_n == pytest.approx(7.5)               # over 2 measurements
    assert t.fixed is False and t.explorations == 3 and t.failures == 1
    assert t.deceleration_s is None
    assert t.success_probability == pytest.approx(3 / 5)


def test_store_objects_tags_classes_and_history(tmp_path):
    s = TagStore(tmp_path / "tags.db")
    s.add_object("stool", BOX, visual_class="stool")
    s.add_object("stool2", BOX, visual_class="stool")
    assert s.tag_for("stool") is None
    s.record_exploration("stool", HapticTag(static_friction_n=8.0, fixed=False), t_s=1.0)
    s.record_exploration("stool", HapticTag(static_friction_n=9.0, fixed=False), t_s=2.0)
    assert s.tag_for("stool").static_friction_n == pytest.approx(8.5)
    assert s.tag_for("stool").explorations == 2
    # the never-probed stool2 inherits the class tag
    assert s.tag_for("stool2").static_friction_n == pytest.approx(8.5)
    assert [t for t, *_ in s.history("stool")] == [1.0, 2.0]
    s.close()
    again = TagStore(tmp_path / "tags.db")
    assert again.object("stool").tag.explorations == 2
    assert again.object("stool").footprint == BOX
    with pytest.raises(StoreError, match="no object 'ghost'"):
        again.record_exploration("ghost", HapticTag())
    journal = again.db.execute("PRAGMA journal_mode").fetchone()[0]
    assert journal == "wal"


def test_migration_from_version_1(tmp_path):
    p = tmp_path / "old.db"
    db = sqlite3.connect(p)
    db.executescript("""
        CREATE TABLE objects (id TEXT PRIMARY KEY, footprint TEXT NOT NULL);
        CREATE TABLE tags (object_id TEXT PRIMARY KEY, tag TEXT NOT NULL, updated_s REAL);
        CREATE TABLE explorations (seq INTEGER PRIMARY KEY AUTOINCREMENT, object_id TEXT,
                                   t_s REAL, tag TEXT);
    """)
    db.execute("INSERT INTO objects VALUES ('bin', ?)", (json.dumps(BOX),))
    db.execute("INSERT INTO tags VALUES ('bin', ?, 5.0)",
               (json.dumps({"static_friction_n": 1.5, "explorations": 2}),))
    db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    db.execute("PRAGMA user_version = 1")
    db.commit()
    db.close()
    s = TagStore(p)
    assert s.db.execute("PRAGMA user_version").fetchone()[0] == 2
    tag = s.tag_for("bin")
    assert tag.static_friction_n == 1.5 and tag.explorations == 2
    refined = s.record_exploration("bin", HapticTag(static_friction_n=1.2))
    assert refined.static_friction_n == pytest.approx((1.5 * 2 + 1.2) / 3)


@pytest.mark.parametrize("kind", ["corrupt", "foreign", "newer", "no_tables"])
def test_bad_files_are_errors_and_untouched(tmp_path, kind):
    p = tmp_path / "tags.db"
    if kind == "corrupt":
        p.write_bytes(b"SQLite format 3\x00" + os.urandom(3000))
    else:
        db = sqlite3.connect(p)
        db.execute("CREATE TABLE songs (title TEXT)")
        if kind in ("newer", "no_tables"):
            db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            db.execute(f"PRAGMA user_version = {99 if kind == 'newer' else 2}")
        db.commit()
        db.close()
    before = p.read_bytes()
    message = {"corrupt": "not a readable SQLite database|damaged",
               "foreign": "a database of another program", "newer": "newer than",
               "no_tables": "a robot-app store without its table.s. explorations, objects, "
                            "tags"}[kind]
    with pytest.raises(StoreError, match=message):
        TagStore(p)
    assert p.read_bytes() == before
    assert sorted(q.name for q in tmp_path.iterdir()) == ["tags.db"]     # no -wal, -shm


@pytest.mark.parametrize("column, value, message", [
    ("tag", "{not json", r"tags\[object:bin\].tag is not valid JSON"),
    ("tag", '{"fixed": 3}', r"tags\[object:bin\].tag: .*fixed"),
    ("samples", "[]", r"tags\[object:bin\].samples must be a JSON object"),
    ("footprint", "[[0, 0], [1]]", r"objects\[bin\].footprint must be 3 or more finite"),
    ("footprint", "nope", r"objects\[bin\].footprint is not valid JSON"),
])
def test_a_damaged_row_is_reported_by_row_and_left_as_it_is(tmp_path, column, value, message):
    p = tmp_path / "tags.db"
    s = TagStore(p)
    s.add_object("bin", [(0, 0), (1, 0), (1, 1)])
    s.record_exploration("bin", HapticTag(static_friction_n=1.5))
    table, key = ("objects", "id = 'bin'") if column == "footprint" else \
        ("tags", "owner = 'object:bin'")
    s.db.execute(f"UPDATE {table} SET {column} = ? WHERE {key}", (value,))
    for call in (lambda: s.objects(), lambda: s.object("bin")):
        with pytest.raises(StoreError, match=message):
            call()
    got = s.db.execute(f"SELECT {column} FROM {table} WHERE {key}").fetchone()[0]
    assert got == value
    s.close()


CHILD = r"""
import sys
sys.path.insert(0, {repo!r})
from robot_app.haptic_tag import HapticTag
from robot_app.store import TagStore
s = TagStore({path!r})
s.add_object("bin", [(0, 0), (1, 0), (1, 1)])
print("ready", flush=True)
i = 0
while True:
    s.record_exploration("bin", HapticTag(static_friction_n=1.0 + i % 5))
    i += 1
"""


def test_nothing_is_lost_when_killed_mid_write(tmp_path):
    from tests.conftest import REPO
    p = tmp_path / "tags.db"
    child = subprocess.Popen([sys.executable, "-c", CHILD.format(repo=str(REPO), path=str(p))],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    time.sleep(0.4)                               # some hundreds of transactions in flight
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)
    s = TagStore(p)
    assert s.db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    rows = s.db.execute("SELECT COUNT(*) FROM explorations").fetchone()[0]
    assert rows > 10
    assert s.tag_for("bin").explorations == rows          # every committed change, whole
