"""Probes out of a recording: the ``probe`` channels hold each probe's small files, its
frames (PNG, as the probe folder has them) and odometry, so a probe folder is rebuilt
byte for byte and replayed as one (``robot-app tag RECORDING.mcap --object ID``)."""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from robot_app.recording.channels import PROBE_FRAMES, PROBE_ODOMETRY, TOPICS
from robot_app.recording.reader import RecordingError, iter_recording


@dataclass
class RecordedProbe:
    object_id: str
    folder: str
    files: dict[str, str]
    frames: list[tuple[str, float, bytes]] = field(default_factory=list)
    odometry: list[tuple[float, float, float, float]] = field(default_factory=list)
    complete: bool = False


def _frame_id(frame_id: str) -> tuple[str, str, float] | None:
    """(probe folder, frame name, t_s) from a probe frame's ``<folder>/<name>@<t_s>``."""
    head, _, t = frame_id.rpartition("@")
    obj, _, name = head.rpartition("/")
    try:
        return obj, name, float(t)
    except ValueError:
        return None


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    v = shift = 0
    while True:
        if i >= len(buf):
            raise ValueError("varint runs past the message")
        b = buf[i]
        v |= (b & 0x7F) << shift
        i += 1
        if not b & 0x80:
            return v, i
        shift += 7


def _image_fields(data: bytes) -> tuple[str, bytes]:
    """(frame_id, image bytes) of a protobuf-encoded foxglove.CompressedImage (fields:
    1 timestamp, 2 data, 3 format, 4 frame_id). The SDK encodes its schemas but does not
    decode them, and this is all a probe needs of one."""
    fields: dict[int, bytes] = {}
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            _, i = _varint(data, i)
        elif wire == 2:
            n, i = _varint(data, i)
            fields[number] = data[i:i + n]
            i += n
        elif wire in (1, 5):
            i += 8 if wire == 1 else 4
        else:
            raise ValueError(f"protobuf wire type {wire} in a CompressedImage")
    return fields.get(4, b"").decode("utf-8", "replace"), fields.get(2, b"")


def probes_in(path: str | os.PathLike[str]) -> list[RecordedProbe]:
    """Every probe the recording holds, in order (the last may be incomplete)."""
    found: list[RecordedProbe] = []
    current: RecordedProbe | None = None
    by_folder: dict[str, RecordedProbe] = {}
    try:
        for m in iter_recording(path):
            if m.topic == TOPICS["probe"]:
                doc = m.json()
                folder = str(doc.get("folder", ""))
                if doc.get("event") == "start":
                    files = doc.get("files", {})
                    current = RecordedProbe(str(doc.get("object", "")), folder,
                                            dict(files) if isinstance(files, dict) else {})
                    found.append(current)
                    by_folder[folder] = current
                elif doc.get("event") == "end" and folder in by_folder:
                    by_folder[folder].complete = True
            elif m.topic == PROBE_ODOMETRY and current is not None:
                d = m.json()
                current.odometry.append(tuple(float(d[k]) for k in
                                              ("t_s", "x_m", "y_m", "theta_rad")))
            elif m.topic == PROBE_FRAMES and found:
                fid, png = _image_fields(m.data)
                parsed = _frame_id(fid)
                if parsed is not None:
                    # frames come from the writer thread, maybe after the next probe
                    # began: their folder says whose they are
                    folder, name, t = parsed
                    if folder in by_folder:
                        by_folder[folder].frames.append((name, t, png))
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingError(f"{path}: a probe message is not as the recorder writes it "
                             f"({type(exc).__name__}: {exc})") from None
    return found


def extract_probe(path: str | os.PathLike[str], object_id: str, out: Path,
                  which: int = -1) -> Path:
    """Write the probe of ``object_id`` (its ``which``-th, the last by default) from the
    recording as a probe folder ``out``; :class:`RecordingError` names what is missing."""
    probes = [p for p in probes_in(path) if p.object_id == object_id]
    if not probes:
        others = sorted({p.object_id for p in probes_in(path)})
        raise RecordingError(f"{path}: no probe of {object_id!r} in the recording (probes "
                             f"of: {', '.join(others) or 'none'}; the 'probe' channel may "
                             f"have been off)")
    try:
        probe = probes[which]
    except IndexError:
        raise RecordingError(f"{path}: {len(probes)} probe(s) of {object_id!r}, no number "
                             f"{which}") from None
    if not probe.complete or not probe.frames:
        raise RecordingError(f"{path}: the probe of {object_id!r} was cut short "
                             f"({len(probe.frames)} frames recorded)")
    try:
        return _write_probe(path, probe, object_id, out)
    except OSError as exc:
        raise RecordingError(f"{out}: cannot write the probe folder ({exc})") from None


def _write_probe(path, probe: RecordedProbe, object_id: str, out: Path) -> Path:
    (out / "frames").mkdir(parents=True, exist_ok=True)
    for name, text in probe.files.items():
        if "/" in name or name.startswith("."):
            raise RecordingError(f"{path}: probe file name {name!r} is not a plain name")
        (out / name).write_text(text, encoding="utf-8")
    frames = sorted(probe.frames)
    for name, _t, png in frames:
        (out / "frames" / name).write_bytes(png)
    with open(out / "frames.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "t_s"])
        for name, t, _png in frames:
            w.writerow([name, f"{t:.6f}"])
    with open(out / "odometry.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "x_m", "y_m", "theta_rad"])
        for row in probe.odometry:
            w.writerow([f"{v:.6f}" for v in row])
    (out / "source.json").write_text(json.dumps({"recording": str(path),
                                                 "object": object_id,
                                                 "folder": probe.folder}), encoding="utf-8")
    return out
