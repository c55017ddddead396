"""Every run recorded as MCAP: the channels a run writes (Foxglove schemas), rotation and
the total-size limit, a kill -9 leaving a readable file, channels switched off, and a
telemetry failure never stopping the robot."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import foxglove
import numpy as np
import pytest

from robot_app.config import ConfigError, load_config, parse_config
from robot_app.recording.channels import Channels
from robot_app.recording.probes import _image_fields
from robot_app.recording.reader import RecordingError, read_recording
from robot_app.recording.recorder import McapRecorder, recording_files
from tests.process_helpers import run_until, send, sim_process

REPO = Path(__file__).resolve().parent.parent
OFFICE = REPO / "config" / "scenes" / "office.toml"
TWO_ROOMS = REPO / "config" / "scenes" / "two_rooms.toml"


def _recordings(state: Path) -> list[Path]:
    return recording_files(state / "recordings")


def recorded_run(tmp_path: Path, seconds: float = 3.0) -> Path:
    """The recording of a process idling ``seconds`` (simulated) in the two-room scene."""
    from tests.process_helpers import run_for
    proc, _sim = sim_process(tmp_path, TWO_ROOMS)
    try:
        run_for(proc, seconds)
    finally:
        proc.close()
    return _recordings(tmp_path / "state")[0]


def test_a_run_records_the_documented_channels(tmp_path):
    proc, sim = sim_process(tmp_path, OFFICE, camera_fps=10.0)
    try:
        start = sim.scene.start
        assert send(proc, f"GOTO X={start.x + 0.8} Y={start.y}").startswith("ok")
        assert run_until(proc, lambda: proc.robot.state == "idle", 30.0)
        shape = proc.camera.latest().image.shape
    finally:
        proc.close()
    files = _recordings(tmp_path / "state")
    assert len(files) == 1 and files[0].name.endswith("Z.mcap")
    res = read_recording(files[0])
    assert res.truncated is None                       # closed cleanly: footer and all
    by_topic: dict[str, list] = {}
    for m in res.messages:
        by_topic.setdefault(m.topic, []).append(m)
    schemas = {t: ms[0].schema_name for t, ms in by_topic.items()}
    assert schemas["/scan"] == "foxglove.LaserScan"
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert schemas["/pose"] == "foxglove.PoseInFrame"
    assert schemas["/map"] == "foxglove.Grid"
    assert schemas["/route"] == schemas["/path"] == "foxglove.SceneUpdate"
    assert schemas["/camera/image"] == "foxglove.CompressedImage"
    assert schemas["/log"] == "foxglove.Log"
    # the laser runs at 10 Hz: about one scan per 0.1 s of the run
    span_s = (res.messages[-1].log_time_ns - res.messages[0].log_time_ns) / 1e9
    assert len(by_topic["/scan"]) >= 0.8 * span_s * 10
    # the map as a grid: one byte per cell, 0 free / 100 occupied / 255 unknown
    grid = proc.robot.ctx.current_map
    assert any(len(m.data) >= grid.shape[0] * grid.shape[1] for m in by_topic["/map"])
    # a camera frame is a JPEG of the camera's size
    _, jpeg = _image_fields(by_topic["/camera/image"][0].data)
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.shape == shape
    states = [m.json() for m in by_topic["/state"]]
    assert {"navigate.plan", "navigate.follow", "idle"} <= {s["state"] for s in states}
    commands = [m.json() for m in by_topic["/commands"]]
    goto = [c for c in commands if c["line"].startswith("GOTO")]
    assert goto and goto[0]["ok"] and goto[0]["reply"].startswith("ok")
    assert by_topic["/state"][0].schema_name == "robot_app.state"
    # times are Unix nanoseconds, near now
    assert abs(res.messages[0].log_time_ns / 1e9 - time.time()) < 600


def test_a_probe_is_recorded_and_replays_from_the_recording_to_the_same_tag(
        tmp_path, capsys):
    from robot_app.cli import main
    from robot_app.perception.camera import save_camera
    from tests.sensor_helpers import camera
    cam = tmp_path / "camera.toml"
    save_camera(camera().scaled(0.5), cam)
    state = tmp_path / "state"
    folder = tmp_path / "bin"
    from robot_app.process.sim_probe import sim_probe
    sim_probe(TWO_ROOMS, "bin", folder, load_config(), camera=str(cam), state_dir=state)
    rec = _recordings(state)[0]
    res = read_recording(rec, {"/foam/contacts", "/foam/overlay", "/probe"})
    contacts = [m.json() for m in res.messages if m.topic == "/foam/contacts"]
    assert max(c["force_n"] for c in contacts) > 0.5 and any(c["contacts"] for c in contacts)
    assert any(m.topic == "/foam/overlay" for m in res.messages)
    assert [m.json()["event"] for m in res.messages if m.topic == "/probe"] == ["start", "end"]
    capsys.readouterr()
    assert main(["tag", str(folder), "--out", str(tmp_path / "a")]) == 0
    from_folder = json.loads(capsys.readouterr().out)
    assert main(["tag", str(rec), "--object", "bin", "--out", str(tmp_path / "b")]) == 0
    from_recording = json.loads(capsys.readouterr().out)
    assert from_recording == from_folder
    assert (tmp_path / "b" / "timeline.png").is_file()
    # an object the recording did not probe is named with the ones it did
    assert main(["tag", str(rec), "--object", "vase"]) == 2
    err = capsys.readouterr().err
    assert "no probe of 'vase'" in err and "probes of: bin" in err


def _fake_wall(t0: float = 1.8e9):
    t = [t0]
    return (lambda: t[0]), t


def test_recordings_rotate_by_size_and_age_and_keep_to_the_total(tmp_path):
    cfg = load_config().recording
    import dataclasses
    cfg = dataclasses.replace(cfg, max_file_mb=0.05, max_file_age_s=10.0, max_total_mb=0.12,
                              flush_s=0.5)
    ctx = foxglove.Context()
    ch = Channels(ctx)
    wall, t = _fake_wall()
    rec = McapRecorder(tmp_path / "rec", cfg, ctx, wall, clock=wall)
    rec.open()
    noise = np.random.default_rng(0)
    for _i in range(400):              # 400 x ~680 floats of noise: about 1 MB raw
        t[0] += 0.05
        ch.log_scan(int(t[0] * 1e9), noise.uniform(0, 5, 682), np.linspace(-2, 2, 682))
        rec.tick()
    rec.close()
    files = recording_files(tmp_path / "rec")
    assert rec.files_opened > 3                         # rotated by size
    total = sum(p.stat().st_size for p in files)
    # the oldest went: what is left stays near the limit (the open file may pass it)
    assert total <= 0.12e6 + 0.05e6 * 2
    for p in files:
        r = read_recording(p)
        assert r.truncated is None and r.messages
    # by age: nothing big, but the clock passes max_file_age_s
    rec2 = McapRecorder(tmp_path / "age", cfg, ctx, wall, clock=wall)
    first = rec2.open()
    t[0] += 11.0
    rec2.tick()
    assert rec2.path != first and len(recording_files(tmp_path / "age")) == 2
    rec2.close()


def test_a_recording_that_cannot_be_written_is_given_up_and_named(tmp_path):
    blocker = tmp_path / "rec"
    blocker.write_text("a file where the folder should be")
    ctx = foxglove.Context()
    rec = McapRecorder(blocker, load_config().recording, ctx)
    assert rec.open() is None
    assert str(blocker) in rec.error
    rec.tick()
    rec.close()                                         # and nothing raises


def _config_without_viewer(tmp_path: Path, **recording: str) -> Path:
    text = (REPO / "config" / "robot.toml").read_text()
    head, _, tail = text.partition("[viewer]")
    tail = tail.replace("enabled = true", "enabled = false", 1)
    for k, v in recording.items():
        import re
        head = re.sub(rf"^{k} = .*$", f"{k} = {v}", head, flags=re.M)
    p = tmp_path / "robot.toml"
    p.write_text(head + "[viewer]" + tail)
    return p


def test_kill_9_leaves_a_recording_readable_up_to_its_last_two_seconds(tmp_path):
    cfg = _config_without_viewer(tmp_path, flush_s="1.0")
    state = tmp_path / "state"
    env = dict(os.environ, ROBOT_APP_CONFIG=str(cfg))
    proc = subprocess.Popen([sys.executable, "-m", "robot_app", "run", "--sim", str(TWO_ROOMS),
                             "--real-time", "--state-dir", str(state)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while not _recordings(state) and time.time() < deadline:
            time.sleep(0.2)
        # the loop runs and records (read back from the file as it is written)
        while time.time() < deadline and sum(
                m.topic == "/scan" for m in read_recording(_recordings(state)[0]).messages
                ) < 10:
            time.sleep(0.3)
        time.sleep(3.0)
        killed_s = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    files = _recordings(state)
    assert len(files) == 1
    res = read_recording(files[0])
    assert res.truncated is not None                     # no footer: it was killed
    scans = [m for m in res.messages if m.topic == "/scan"]
    span_s = (scans[-1].log_time_ns - scans[0].log_time_ns) / 1e9 if scans else 0.0
    assert span_s >= 2.0 and len(scans) >= 0.5 * 10 * span_s     # 10 Hz, loaded machines
    last_s = max(m.log_time_ns for m in res.messages) / 1e9
    assert last_s >= killed_s - 2.0 - 0.5               # at most the last 2 s (+ slack)


def test_a_file_that_is_not_a_recording_is_refused_by_name(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"not mcap at all")
    with pytest.raises(RecordingError, match=r"x\.mcap: not an MCAP recording"):
        read_recording(p)


def test_channels_switched_off_are_neither_recorded_nor_made(tmp_path):
    proc, _sim = sim_process(tmp_path, TWO_ROOMS,
                             recording={"channels_off": ("scan", "camera")})
    try:
        from tests.process_helpers import run_for
        run_for(proc, 2.0)
    finally:
        proc.close()
    topics = {m.topic for m in read_recording(_recordings(tmp_path / "state")[0]).messages}
    assert "/scan" not in topics and "/camera/image" not in topics and "/tf" in topics
    assert not Channels(foxglove.Context(), ["scan"]).on("scan")


@pytest.mark.parametrize("value, message", [
    ('["scan", "radar"]', r"channels_off = \['scan', 'radar'\]: 'radar' is not one of scan"),
    ('"scan"', r"channels_off = 'scan': must be a list of strings"),
])
def test_recording_config_errors_name_the_key_and_the_rule(value, message):
    import tomllib
    data = tomllib.loads((REPO / "config" / "robot.toml").read_text())
    data["recording"]["channels_off"] = tomllib.loads(f"v = {value}")["v"]
    with pytest.raises(ConfigError, match=message):
        parse_config(data, "robot.toml")
    data["recording"]["channels_off"] = []
    data["recording"]["flush_s"] = 5.0
    with pytest.raises(ConfigError, match=r"\[recording\] flush_s = 5.0: must be at most 2"):
        parse_config(data, "robot.toml")


def test_a_telemetry_failure_never_stops_the_robot(tmp_path):
    proc, _sim = sim_process(tmp_path, TWO_ROOMS)
    calls = []

    class Broken:
        def tick(self, *a):
            calls.append(1)
            raise RuntimeError("the disk is on fire")

        def __getattr__(self, name):
            return lambda *a: None

    try:
        proc.robot.attach_telemetry(Broken())
        from tests.process_helpers import run_for
        run_for(proc, 1.0)
        assert proc.robot.state == "idle" and len(calls) > 10
        assert send(proc, "STATUS").startswith("ok")
    finally:
        proc.robot.telemetry = None
        proc.close()


def test_a_recording_cut_anywhere_reads_up_to_the_cut_or_is_refused_by_name(tmp_path):
    rec = recorded_run(tmp_path)
    data = rec.read_bytes()
    whole = len(read_recording(rec).messages)
    cut = tmp_path / "cut.mcap"
    counts = []
    for n in np.linspace(0, len(data) - 1, 60).astype(int):
        cut.write_bytes(data[:n])
        try:
            r = read_recording(cut)
        except RecordingError as exc:
            assert "cut.mcap" in str(exc)
            continue
        assert r.truncated and len(r.messages) <= whole
        counts.append(len(r.messages))
    assert counts == sorted(counts) and counts[-1] > 0     # the more kept, the more read


def test_probes_are_told_apart_by_folder_even_when_their_frames_interleave(tmp_path):
    """A probe writer sends its last frames from its own thread, maybe after the next
    probe (of the same object) began: each frame goes to the probe its folder names."""
    from robot_app.recording.probes import probes_in
    from robot_app.recording.telemetry import ProbeChannel

    class Tm:                          # the part of Telemetry a ProbeChannel uses
        def __init__(self, ch):
            self.channels, self.open_probes = ch, set()

        def t_ns_now(self):
            return time.time_ns()

    ctx = foxglove.Context()
    w = foxglove.open_mcap(tmp_path / "r.mcap", context=ctx)
    tm = Tm(Channels(ctx))
    a, b = ProbeChannel(tm, "bin"), ProbeChannel(tm, "bin")
    a.begin("bin-1", {"probe.toml": "x"})
    a.frame("frame000000.png", 1.0, b"A0")
    b.begin("bin-2", {"probe.toml": "y"})
    a.frame("frame000001.png", 1.1, b"A1")        # a's last frame, after b began
    a.end(2)
    b.frame("frame000000.png", 5.0, b"B0")
    b.end(1)
    w.close()
    got = probes_in(tmp_path / "r.mcap")
    assert [(p.folder, p.complete, [f[2] for f in p.frames]) for p in got] == \
        [("bin-1", True, [b"A0", b"A1"]), ("bin-2", True, [b"B0"])]


def test_json_channels_carry_no_nan_and_bad_limits_are_refused(tmp_path):
    import tomllib
    ctx = foxglove.Context()
    path = tmp_path / "n.mcap"
    w = foxglove.open_mcap(path, context=ctx)
    Channels(ctx).log_json("foam", 1, {"t_s": float("nan"), "force_n": np.float64("inf"),
                                       "contacts": [{"s1_m": float("-inf")}]})
    w.close()
    doc = read_recording(path).messages[0].json()
    assert doc == {"t_s": None, "force_n": None, "contacts": [{"s1_m": None}]}
    data = tomllib.loads((REPO / "config" / "robot.toml").read_text())
    data["recording"]["max_file_mb"] = 900.0
    data["recording"]["max_total_mb"] = 500.0
    with pytest.raises(ConfigError, match=r"max_file_mb = 900: must not be above "
                                          r"max_total_mb = 500"):
        parse_config(data, "robot.toml")


def test_a_recording_with_flipped_bytes_reads_up_to_the_damage_or_is_refused(tmp_path):
    data = recorded_run(tmp_path).read_bytes()
    rng = np.random.default_rng(4)
    bad = tmp_path / "bad.mcap"
    for _ in range(40):
        b = bytearray(data)
        for i in rng.integers(0, len(b), 3):
            b[int(i)] ^= 0xFF
        bad.write_bytes(bytes(b))
        try:
            read_recording(bad)
        except RecordingError as exc:
            assert "bad.mcap" in str(exc)
