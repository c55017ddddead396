"""Mutating every kind of input file and feeding each mutant to the command that reads
it: the result is exit 0 (a mutant that is still valid), or exit 2 with a clear one-line
``robot-app: error:`` naming the file; never a traceback, never a hang (each case runs
under a timeout). A store that is refused stays byte-identical."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent.parent
NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")
EVIL_NUMBERS = [b"1e308", b"-1e308", b"nan", b"inf", b"-1", b"0", b"1e-320", b'"x"',
                b"99999999999999999999", b"[]", b"true"]


class Hang(Exception):
    pass


def mutants(data: bytes, rng: np.random.Generator, n: int) -> Iterator[tuple[str, bytes]]:
    """``n`` mutants of ``data``: cut short, bits flipped, a line dropped or doubled, a
    number made huge, NaN, negative, a string, a list or a boolean."""
    lines = data.split(b"\n")
    numbers = list(NUMBER.finditer(data))
    for _ in range(n):
        op = rng.integers(0, 5)
        if op == 0 and len(data) > 1:
            k = int(rng.integers(0, len(data)))
            yield f"cut at byte {k}", data[:k]
        elif op == 1 and data:
            b = bytearray(data)
            for _ in range(int(rng.integers(1, 4))):
                i = int(rng.integers(0, len(b)))
                b[i] ^= 1 << int(rng.integers(0, 8))
            yield "bits flipped", bytes(b)
        elif op == 2 and len(lines) > 1:
            k = int(rng.integers(0, len(lines)))
            yield f"line {k + 1} dropped", b"\n".join(lines[:k] + lines[k + 1:])
        elif op == 3 and len(lines) > 1:
            k = int(rng.integers(0, len(lines)))
            yield f"line {k + 1} doubled", b"\n".join(lines[:k + 1] + lines[k:])
        elif numbers:
            m = numbers[int(rng.integers(0, len(numbers)))]
            evil = EVIL_NUMBERS[int(rng.integers(0, len(EVIL_NUMBERS)))]
            yield (f"number at byte {m.start()} -> {evil.decode()}",
                   data[:m.start()] + evil + data[m.end():])
        else:
            yield "emptied", b""


@dataclass
class Outcome:
    kind: str
    mutation: str
    code: int | None
    error: str = ""
    problem: str | None = None          # None: as expected

    def to_json(self) -> dict:
        return {"kind": self.kind, "mutation": self.mutation, "code": self.code,
                "error": self.error[:300], "problem": self.problem}


def run_cli(argv: list[str], timeout_s: float) -> tuple[int | None, str, str | None]:
    """``robot-app ARGV`` in this process: (exit code, stderr, a traceback's last line
    or "hang" when it escaped or overran)."""
    from robot_app.cli import main

    def alarm(_sig, _frame):
        raise Hang()

    err = io.StringIO()
    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
        return code, err.getvalue(), None
    except Hang:
        return None, err.getvalue(), f"hang: more than {timeout_s:g} s"
    except SystemExit as exc:                       # argparse's own usage errors
        return int(exc.code or 0), err.getvalue(), None
    except BaseException as exc:                    # noqa: BLE001 - the defect to report
        return None, err.getvalue(), f"{type(exc).__name__}: {exc}"[:300]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def judge(kind: str, mutation: str, code, stderr: str, escaped: str | None,
          names: tuple[str, ...]) -> Outcome:
    """Exit 0, or exit 2 with one ``robot-app: error:`` line naming one of ``names``."""
    lines = [x for x in stderr.strip().splitlines() if x.startswith("robot-app")]
    error = lines[-1] if lines else stderr.strip()[-300:]
    o = Outcome(kind, mutation, code, error)
    if escaped is not None:
        o.problem = escaped
    elif code not in (0, 2):
        o.problem = f"exit {code}"
    elif code == 2 and not error.startswith("robot-app"):
        o.problem = "no robot-app: error: line"
    elif code == 2 and not any(n in error for n in names):
        o.problem = f"the error does not name {' or '.join(names)}"
    return o


@dataclass
class Kind:
    """One kind of file: where its pristine copy is made, the file to mutate in it, and
    the command line that reads it (given the work folder)."""

    name: str
    make: Callable[[Path], Path]                  # work folder -> the file to mutate
    argv: Callable[[Path, Path], list[str]]       # (work, file) -> command line
    names: Callable[[Path], tuple[str, ...]] = lambda f: (f.name,)
    #: what an error may name instead of the file: the command's own arguments that a
    #: still-valid mutant makes wrong (a start that now lies in a wall)
    also: tuple[str, ...] = ()


def _copy(src: Path) -> Callable[[Path], Path]:
    def make(work: Path) -> Path:
        dst = work / src.name
        shutil.copy(src, dst)
        return dst
    return make


def _map_pair(which: str) -> Callable[[Path], Path]:
    def make(work: Path) -> Path:
        for suffix in (".yaml", ".pgm"):
            shutil.copy(REPO / "robot_app" / "data" / "maps" / f"office{suffix}",
                        work / f"office{suffix}")
        return work / f"office.{which}"
    return make


def _objects(work: Path) -> Path:
    _map_pair("yaml")(work)
    p = work / "objects.json"
    p.write_text(json.dumps([
        {"id": "box", "polygon": [[2.8, 2.2], [3.2, 2.2], [3.2, 2.6], [2.8, 2.6]],
         "tag": {"static_friction_n": 6.0, "dynamic_friction_n": 5.5, "fixed": False,
                 "fall": False, "explorations": 1, "failures": 0}},
        {"id": "bin", "circle": {"x": 1.5, "y": 1.0, "r": 0.15}}], indent=1))
    return p


def _small_log(work: Path) -> Path:
    src = Path(REPO.parent / "shared" / "logs" / "breezyslam_exp2.dat")
    p = work / "run.dat"
    p.write_bytes(b"\n".join(src.read_bytes().split(b"\n")[:40]) + b"\n")
    return p


def kinds(probe_folder: Path | None = None) -> list[Kind]:
    """The file kinds the campaign mutates; the probe folder's kinds when one is given
    (a small recorded probe), the log's when ../shared is there."""
    out = [
        Kind("map yaml", _map_pair("yaml"),
             lambda w, f: ["route", str(w / "office.yaml"), "--from", "1.0", "1.0",
                           "--to", "2.0", "1.0"],
             lambda f: ("office.yaml", "office.pgm"), ("start (", "goal (")),
        Kind("map pgm", _map_pair("pgm"),
             lambda w, f: ["route", str(w / "office.yaml"), "--from", "1.0", "1.0",
                           "--to", "2.0", "1.0"],
             lambda f: ("office.pgm", "office.yaml"), ("start (", "goal (")),
        Kind("robot config", _copy(REPO / "config" / "robot.toml"),
             lambda w, f: ["--config", str(f), "graph", str(REPO / "robot_app" / "data" /
                                                          "maps" / "office.yaml"),
                           "--out", str(w / "out")]),
        Kind("scene", _copy(REPO / "config" / "scenes" / "two_rooms.toml"),
             lambda w, f: ["sim", str(f), "--drive", "0.1 0 0.3", "--fps", "0",
                           "--out", str(w / "out")]),
        Kind("objects json", _objects,
             lambda w, f: ["plan", str(w / "office.yaml"), "--objects", str(f), "--from",
                           "1.0", "1.0", "--to", "2.0", "1.0", "--out", str(w / "out")]),
    ]
    if (REPO.parent / "shared" / "logs" / "breezyslam_exp2.dat").is_file():
        out.append(Kind("rover log", _small_log,
                        lambda w, f: ["map-log", str(f), "--format", "rover",
                                      "--out", str(w / "out")]))
    if probe_folder is not None:
        for name in ("camera.toml", "foam.toml", "probe.toml", "frames.csv",
                     "odometry.csv"):
            def make(work: Path, name=name) -> Path:
                shutil.copytree(probe_folder, work / "probe")
                return work / "probe" / name
            out.append(Kind(f"probe {name}", make,
                            lambda w, f: ["tag", str(w / "probe"), "--out", str(w / "out")],
                            lambda f: (f.name, "probe")))
    return out


@dataclass
class Campaign:
    outcomes: list[Outcome] = field(default_factory=list)

    @property
    def problems(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.problem]

    def per_kind(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for o in self.outcomes:
            out[o.kind] = out.get(o.kind, 0) + 1
        return out


def mutate_files(work: Path, per_kind: int, seed: int = 0, timeout_s: float = 20.0,
                 probe_folder: Path | None = None,
                 progress: Callable[[str], None] | None = None) -> Campaign:
    """``per_kind`` mutants of each kind, each in a fresh folder under ``work``."""
    rng = np.random.default_rng(seed)
    camp = Campaign()
    for kind in kinds(probe_folder):
        base = work / kind.name.replace(" ", "_")
        base.mkdir(parents=True, exist_ok=True)
        ref = base / "ref"
        ref.mkdir(exist_ok=True)
        data = kind.make(ref).read_bytes()
        for k, (what, mutant) in enumerate(mutants(data, rng, per_kind)):
            case = base / f"case{k}"
            case.mkdir()
            f = kind.make(case)
            f.write_bytes(mutant)
            code, err, escaped = run_cli(kind.argv(case, f), timeout_s)
            camp.outcomes.append(judge(kind.name, what, code, err, escaped,
                                       kind.names(f) + kind.also))
            shutil.rmtree(case, ignore_errors=True)
        if progress is not None:
            bad = sum(1 for o in camp.outcomes if o.kind == kind.name and o.problem)
            progress(f"files: {kind.name}: {per_kind} mutants, {bad} problems")
    return camp


def make_store(path: Path) -> None:
    """A store with a few objects and tags, as exploration leaves one (WAL folded in)."""
    from robot_app.haptic_tag import HapticTag
    from robot_app.store import TagStore
    st = TagStore(path)
    for k, (f, fixed) in enumerate([(6.0, False), (25.0, True), (1.4, False)]):
        oid = f"obj_{k}"
        st.add_object(oid, [(k, 0.0), (k + 0.4, 0.0), (k + 0.4, 0.4), (k, 0.4)])
        st.record_exploration(oid, HapticTag(static_friction_n=f, fixed=fixed, fall=False,
                                             explorations=1, failures=0), t_s=100.0 + k)
    st.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    st.close()


def mutate_store(work: Path, n: int, seed: int = 0) -> Campaign:
    """``n`` mutants of a store file: opening it and reading every object either works
    or raises :class:`StoreError` naming the file (the store refused at open, or the
    damaged row reported when read), and the file stays byte-identical (a store refused
    at open leaves nothing beside it either)."""
    from robot_app.store import StoreError, TagStore
    rng = np.random.default_rng(seed)
    camp = Campaign()
    work.mkdir(parents=True, exist_ok=True)
    ref = work / "store_ref.sqlite"
    make_store(ref)
    data = ref.read_bytes()
    for k, (what, mutant) in enumerate(mutants(data, rng, n)):
        p = work / f"store{k}.sqlite"
        p.write_bytes(mutant)
        o = Outcome("store", what, 0)
        opened = False
        try:
            st = TagStore(p)
            opened = True
            try:
                for ob in st.objects():
                    st.tag_for(ob.id)
            finally:
                st.close()
        except StoreError as exc:
            o.code, o.error = 2, str(exc)
            if str(p) not in str(exc):
                o.problem = "the error does not name the store"
            elif p.read_bytes() != mutant:
                o.problem = "a refused store was changed"
            elif not opened and any(p.with_name(p.name + s).exists()
                                    for s in ("-wal", "-shm")):
                o.problem = "a refused store left -wal/-shm beside it"
        except Exception as exc:                    # noqa: BLE001 - the defect to report
            o.code, o.problem = None, f"{type(exc).__name__}: {exc}"[:300]
        camp.outcomes.append(o)
        for s in ("", "-wal", "-shm"):
            p.with_name(p.name + s).unlink(missing_ok=True)
    return camp


def small_probe(work: Path, frames: int = 16) -> Path:
    """A short real probe folder (the simulator's, at half the camera's size), cut to its
    first ``frames`` frames: the probe kinds' pristine copy."""
    from robot_app.config import DEFAULT_CAMERA, load_config
    from robot_app.perception.camera import load_camera, save_camera
    from robot_app.process.sim_probe import sim_probe
    cam = work / "half_camera.toml"
    save_camera(load_camera(DEFAULT_CAMERA).scaled(0.5), cam)
    folder = work / "probe_full"
    sim_probe(REPO / "config" / "scenes" / "two_rooms.toml", "bin", folder, load_config(),
              camera=str(cam))
    out = work / "probe_small"
    (out / "frames").mkdir(parents=True)
    for name in ("camera.toml", "foam.toml", "probe.toml", "odometry.csv"):
        shutil.copy(folder / name, out / name)
    rows = (folder / "frames.csv").read_text().splitlines()[:frames + 1]
    (out / "frames.csv").write_text("\n".join(rows) + "\n")
    for row in rows[1:]:
        name = row.split(",")[0]
        shutil.copy(folder / "frames" / name, out / "frames" / name)
    shutil.rmtree(folder)
    return out
