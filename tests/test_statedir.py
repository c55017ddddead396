"""The state directory's housekeeping: probe recordings kept within a disk budget."""

import os

from robot_app.statedir import StateDir


def _recording(sd: StateDir, name: str, size: int, mtime: float) -> None:
    folder = sd.probes / name
    (folder / "frames").mkdir(parents=True)
    (folder / "frames" / "frame000000.png").write_bytes(b"x" * size)
    (folder / "frames.csv").write_text("frame,t_s\n")
    os.utime(folder, (mtime, mtime))


def test_the_oldest_recordings_go_first_and_the_newest_always_stays(tmp_path):
    sd = StateDir(tmp_path)
    for k, name in enumerate(["a-1", "b-2", "c-3", "d-4"]):
        _recording(sd, name, 1000, 1000.0 + k)
    (sd.probes / "e-5.partial").mkdir()                 # still being written
    (sd.probes / "e-5.partial" / "frame.png").write_bytes(b"x" * 5000)
    assert sd.prune_probes(0) == []                     # 0 keeps all
    removed = sd.prune_probes(2100)
    assert removed == ["a-1", "b-2"]
    assert sorted(p.name for p in sd.probes.iterdir()) == ["c-3", "d-4", "e-5.partial"]
    assert sd.probe_count() == 2
    # a budget smaller than the newest still keeps it
    assert sd.prune_probes(1) == ["c-3"]
    assert sorted(p.name for p in sd.probes.iterdir()) == ["d-4", "e-5.partial"]
