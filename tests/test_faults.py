"""Faults injected into the running robot: a full disk while a probe is recorded or a map
is saved. The run goes on, the port and the log say what failed, and nothing already
stored is damaged."""

import errno
import json
import pathlib
from pathlib import Path

from tests.process_helpers import fake_process, run_until, send, sim_process, status

TWO_ROOMS = Path(__file__).resolve().parent.parent / "config" / "scenes" / "two_rooms.toml"


def test_a_full_disk_while_a_probe_is_recorded_loses_the_recording_not_the_tag(
        tmp_path, monkeypatch):
    real = pathlib.Path.write_bytes

    def full(self, data):
        if ".partial" in str(self) and self.parent.name == "frames":
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, data)

    proc, _sim = sim_process(tmp_path, TWO_ROOMS, camera_fps=20.0)
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        reply = send(proc, "PROBE ID=nothing")
        target = reply.split("(objects: ")[1].rstrip(")").split(", ")[0]
        monkeypatch.setattr(pathlib.Path, "write_bytes", full)
        assert send(proc, f"PROBE ID={target}").startswith("ok exploring 1")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault") and any(
            "probe recording" in x and "failed" in x for x in lines), 120.0), lines[-8:]
        assert proc.robot.state == "idle", status(proc)["faults"]
        failed = next(x for x in lines if "probe recording" in x and "failed" in x)
        assert "No space left on device" in failed and "the tag is stored" in failed
        tag = json.loads(send(proc, f"TAGS ID={target}")[3:])[0]["tag"]
        assert tag is not None and tag["explorations"] == 1
        assert not [d for d in proc.state.probes.iterdir() if not d.name.endswith(".partial")]
        assert send(proc, "STATUS").startswith("ok")
    finally:
        monkeypatch.undo()
        proc.close()


def test_a_full_disk_on_map_save_keeps_the_map_saved_before(tmp_path, monkeypatch):
    proc = fake_process(tmp_path)
    try:
        run_until(proc, lambda: proc.robot.state == "idle")
        from robot_app.planning.demo_map import DEMO_MAP
        from robot_app.planning.mapio import load_map
        proc.robot.use_map(load_map(DEMO_MAP), "office")
        assert send(proc, "MAP SAVE NAME=office").startswith("ok")
        saved = {p.name: p.read_bytes() for p in proc.state.maps.iterdir()}

        def full(path, data, *a, **k):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

        import robot_app.planning.mapio as mapio
        monkeypatch.setattr(mapio, "write_atomic", full)
        reply = send(proc, "MAP SAVE NAME=office")
        assert reply.startswith("!! MAP SAVE:") and "No space left on device" in reply
        assert {p.name: p.read_bytes() for p in proc.state.maps.iterdir()} == saved
        assert proc.robot.state == "idle" and send(proc, "STATUS").startswith("ok")
    finally:
        proc.close()


def test_a_camera_frozen_mid_probe_aborts_it_and_stores_no_tag(tmp_path):
    import dataclasses
    proc, _sim = sim_process(tmp_path, TWO_ROOMS, camera_fps=20.0)
    lines = []
    proc.robot.listeners.append(lines.append)
    cam = proc.camera
    real = cam.latest
    frozen = {}

    def latest():
        f = real()
        if f is None or not proc.robot.state.startswith("explore.probe"):
            return f
        # the driver still counts frames, but every one shows the first image of the probe
        img = frozen.setdefault("image", f.image)
        return dataclasses.replace(f, image=img)

    try:
        reply = send(proc, "PROBE ID=nothing")
        target = reply.split("(objects: ")[1].rstrip(")").split(", ")[0]
        cam.latest = latest
        assert send(proc, f"PROBE ID={target}").startswith("ok exploring 1")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault")
                         and "image" in frozen, 120.0), lines[-8:]
        said = [x for x in lines if "frozen" in x]
        assert said and "the camera repeats one image" in said[0], lines[-10:]
        # counted as a failed exploration, never as a measurement
        tag = json.loads(send(proc, f"TAGS ID={target}")[3:])[0]["tag"]
        assert tag == {"explorations": 1, "failures": 1}
    finally:
        cam.latest = real
        proc.close()
