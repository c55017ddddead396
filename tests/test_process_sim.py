"""The robot's process on the simulator: over ptys, with the real Kobuki and Hokuyo drivers
reading the protocol emulators, a person maps the office by driving a lap and saves it;
and the same process in-process on the simulated clock."""

import math
import threading
import time
from pathlib import Path

import numpy as np

from robot_app.cli_run import send_line
from robot_app.planning.grid import CellState
from robot_app.planning.mapio import load_map
from robot_app.process.run import Process
from robot_app.process.sim_setup import SimSetup
from tests.process_helpers import fake_config, run_until, send, status

REPO = Path(__file__).resolve().parent.parent
OFFICE = REPO / "config" / "scenes" / "office.toml"

# (v m/s, w rad/s, seconds): a lap of the office's left room from the start (1.0, 2.4)
LAP = [(0.0, 1.0, math.pi / 2), (0.3, 0.0, 3.5), (0.0, -1.0, math.pi / 2), (0.3, 0.0, 3.0),
       (0.0, -1.0, math.pi / 2), (0.3, 0.0, 5.5), (0.0, -1.0, math.pi / 2), (0.3, 0.0, 3.0),
       (0.0, -1.0, math.pi / 2), (0.3, 0.0, 2.0)]


def _segment_distance(px, py, seg):
    x0, y0, x1, y1 = seg
    dx, dy = x1 - x0, y1 - y0
    u = np.clip(((px - x0) * dx + (py - y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(px - (x0 + u * dx), py - (y0 + u * dy))


def wall_errors(map_yaml: Path, scene) -> np.ndarray:
    """For each occupied cell of the map away from the scene's objects: its distance (m)
    to the nearest wall face (walls are 2 cm thick)."""
    grid = load_map(map_yaml)
    rows, cols = np.nonzero(grid.state == CellState.OCCUPIED)
    xs, ys = grid.cell_to_world(rows, cols)
    near_obj = np.zeros(len(xs), bool)
    for o in scene.objects:
        reach = o.radius_m if o.radius_m else max(math.hypot(*v) for v in o.vertices)
        near_obj |= np.hypot(xs - o.pose.x, ys - o.pose.y) < reach + 0.15
        if o.hinge:
            near_obj |= np.hypot(xs - o.hinge[0], ys - o.hinge[1]) < 1.0
    xs, ys = xs[~near_obj], ys[~near_obj]
    d = np.min([_segment_distance(xs, ys, w) for w in scene.walls], axis=0)
    return np.maximum(d - 0.01, 0.0)


def test_mapping_a_lap_over_ptys_with_the_real_drivers(tmp_path):
    cfg = fake_config(base={"driver": "kobuki"}, laser={"driver": "hokuyo"})
    sim = SimSetup(str(OFFICE), cfg, real_time=True)
    proc = Process(cfg, tmp_path / "state", sim=sim, env={})
    runner = threading.Thread(target=proc.serve, daemon=True)
    runner.start()
    tty = str(proc.state.tty)
    try:
        end = time.monotonic() + 15
        while '"state":"idle"' not in send_line(tty, "STATUS"):
            assert time.monotonic() < end, send_line(tty, "STATUS")
            time.sleep(0.1)
        assert send_line(tty, "POSE X=1.0 Y=2.4 A=0").startswith("ok pose")
        assert send_line(tty, "MAPPING START") == "ok mapping started"
        for v, w, secs in LAP:
            assert send_line(tty, f"DRIVE V={v} W={w} T={secs:.3f}").startswith("ok driving")
            time.sleep(secs + 0.3)
        reply = send_line(tty, "MAP SAVE NAME=office", timeout_s=30)
        assert reply.startswith("ok {"), reply
        assert send_line(tty, "MAPPING STOP") == "ok mapping stopped"
        assert send_line(tty, "SHUTDOWN") == "ok shutting down"
        runner.join(10)
    finally:
        if runner.is_alive():
            proc.reactor.post(lambda now: proc.robot.fire("shutdown"))
            runner.join(10)
    err = wall_errors(proc.state.maps / "office.yaml", sim.scene)
    p95 = float(np.percentile(err, 95))
    print(f"saved map: {len(err)} wall cells, wall error median {np.median(err):.3f} m, "
          f"p95 {p95:.3f} m, max {err.max():.3f} m")
    assert len(err) > 200
    assert p95 <= 0.05


def test_the_same_process_runs_in_process_on_the_simulated_clock(tmp_path):
    cfg = fake_config(base={"driver": "sim"}, laser={"driver": "sim"},
                      camera={"driver": "sim", "fps": 10.0})
    sim = SimSetup(str(OFFICE), cfg)
    proc = Process(cfg, tmp_path / "state", sim=sim, env={})
    proc.robot.start()
    try:
        assert run_until(proc, lambda: proc.robot.state == "idle", 5.0)
        x0 = sim.world.robot_pose.x
        assert send(proc, "POSE X=1.0 Y=2.4 A=0").startswith("ok pose")
        assert send(proc, "DRIVE V=0.2 W=0 T=2").startswith("ok")
        run_until(proc, lambda: proc.robot.state == "idle", 5.0)
        moved = sim.world.robot_pose.x - x0
        assert 0.3 < moved < 0.45                          # 0.2 m/s for 2 s, ramps
        st = status(proc)
        assert abs(st["pose"]["x"] - sim.world.robot_pose.x) < 0.02
        # driving, the camera is read a few times a second (every frame only while
        # probing or pushing), with no drops counted
        assert st["counters"]["frames"] >= 8 and st["counters"]["frames_dropped"] == 0
        # turn to the wall behind and drive into it: the bumper stops the robot
        send(proc, f"DRIVE V=0 W=1.0 T={math.pi:.4f}")
        run_until(proc, lambda: proc.robot.state == "idle", 10.0)
        send(proc, "DRIVE V=0.3 W=0 T=30")
        assert run_until(proc, lambda: proc.robot.state == "fault", 30.0)
        assert status(proc)["faults"][0]["kind"] == "bumper"
    finally:
        proc.close()


def test_the_process_localises_on_a_loaded_map(tmp_path):
    from robot_app.mapping.localise import grid_from_segments
    from robot_app.statedir import StateDir
    cfg = fake_config(base={"driver": "sim"}, laser={"driver": "sim"})
    sim = SimSetup(str(OFFICE), cfg)
    StateDir(tmp_path / "state").save_map(grid_from_segments(sim.scene.walls,
                                                             sim.scene.objects), "office")
    proc = Process(cfg, tmp_path / "state", sim=sim, env={})
    proc.robot.start()
    try:
        assert run_until(proc, lambda: proc.robot.state == "idle", 5.0)
        assert send(proc, "MAP LOAD NAME=office").startswith('ok {"map":"office"')
        assert send(proc, "POSE X=1.0 Y=2.4 A=0").startswith("ok pose")
        errors = []
        for v, w, secs in [(0.25, 0.0, 2.0), (0.0, 1.0, 1.5), (0.25, 0.2, 3.0)]:
            send(proc, f"DRIVE V={v} W={w} T={secs}")
            end = proc.reactor.monotonic() + secs
            while proc.reactor.monotonic() < end:
                proc.reactor.run_once()
                p, t = proc.robot.pose(), sim.world.robot_pose
                errors.append(math.hypot(p.x - t.x, p.y - t.y))
        st = status(proc)
        assert st["localisation"]["matched"] > 20 and st["current_map"] == "office"
        rms = math.sqrt(float(np.mean(np.square(errors))))
        print(f"localised in the process: RMS {rms:.3f} m over {len(errors)} ticks")
        assert rms <= 0.05
    finally:
        proc.close()
