"""``robot-app sim-probe``: one object probed in the simulator by the firmware's own probe
behaviour (``PROBE``), its recording copied out with the physics' truth beside it.

The process runs on the scene's simulated drivers with the scene's walls and objects as
its map and the object in its store (under the scene's id); the robot is put at the
probe's start for that object (square onto a side,
``gap`` short of it), so ``explore.goto`` has nothing left to drive and the probe
(approach, contact, motion, stop, retreat) runs as it would on the robot, with the one
stop rule of the tag segmenter. A world step hook (:class:`sim.probe_truth.ProbeTruth`)
reads the truth meanwhile.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from behaviors.probe import ProbeSettings, ProbeTarget, probe_start
from robot_app.config import DEFAULT_CAMERA, DEFAULT_FOAM, Config
from robot_app.errors import RobotAppError
from robot_app.experiment import MAP_NAME, experiment_map
from robot_app.perception.camera import load_camera
from robot_app.perception.foam import load_foam
from robot_app.process.run import Process, replace_section
from robot_app.process.sim_setup import SimSetup, on_simulator
from robot_app.statedir import StateDir
from sim.probe_truth import ProbeTruth

#: how long (s) sim-probe waits for its recording to be written
RECORDING_WAIT_S = 600.0


def _footprint(spec) -> list[tuple[float, float]]:
    """An object's footprint in the world (m): its polygon, or its disc as 24 points."""
    p = spec.pose
    if spec.radius_m:
        a = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
        pts = np.stack([p.x + spec.radius_m * np.cos(a), p.y + spec.radius_m * np.sin(a)], 1)
    else:
        c, s_ = math.cos(p.theta), math.sin(p.theta)
        pts = np.asarray(spec.vertices, float) @ np.array([[c, s_], [-s_, c]]) + (p.x, p.y)
    return [tuple(map(float, q)) for q in pts]


def sim_probe(scene: str | Path, object_id: str, out: str | Path, cfg: Config, *,
              camera: str | None = None, speed_m_s: float = 0.03, gap_m: float = 0.03,
              capability_n: float = 20.0, wait_s: float = 1.0, fps: float = 20.0,
              max_s: float = 20.0, seed: int = 0, state_dir: str | Path | None = None) -> dict:
    """Probe ``object_id`` of ``scene`` with the firmware; writes the recording (the
    documented probe layout) and ``true_tag.json`` into ``out``; returns the truth. The
    process keeps its state (store, probes, MCAP recording) in ``state_dir`` when given,
    else in a temporary folder."""
    cfg = replace_section(on_simulator(cfg, fps), "robot",
                          push_capability_n=float(capability_n))
    sim = SimSetup(str(scene), cfg, seed=seed, camera_path=camera)
    if object_id not in sim.world.objects:
        raise RobotAppError(f"sim-probe: no object {object_id!r} in {sim.scene.path} "
                            f"(objects: {', '.join(sim.world.objects) or 'none'})")
    grid = experiment_map(sim, None)
    spec = next(o for o in sim.scene.objects if o.id == object_id)
    # the object as the store knows it, under its scene id with its true footprint (a
    # door's wing is no map candidate: too long)
    target = ProbeTarget(object_id, _footprint(spec))
    here = sim.scene.start
    start = probe_start(target, here, cfg.robot.radius_m, gap_m)
    w = sim.world
    w.robot.position = w.control.position = (start.x, start.y)
    w.robot.angle = w.control.angle = start.theta
    truth = ProbeTruth(w, object_id)
    with tempfile.TemporaryDirectory(prefix="robot-app-sim-probe-") as tmp:
        if state_dir is not None:
            tmp = str(state_dir)
        state = StateDir(Path(tmp))
        state.save_map(grid, MAP_NAME)
        proc = Process(cfg, Path(tmp), sim=sim, env={})
        try:
            robot = proc.robot
            robot.ctx.extra["probe_settings"] = ProbeSettings(speed_m_s, wait_s, gap_m)
            # the rod is read with the calibration the simulator renders with
            robot.ctx.extra["sensor_models"] = (load_camera(camera or DEFAULT_CAMERA),
                                                load_foam(DEFAULT_FOAM))
            robot.start()

            def until(cond, seconds: float) -> bool:
                end = proc.reactor.monotonic() + seconds
                while not cond():
                    if proc.reactor.monotonic() > end:
                        return False
                    proc.reactor.run_once()
                return True

            if not until(lambda: robot.state == "idle", 10.0):
                raise RobotAppError(f"sim-probe: the robot did not come up "
                                    f"({robot.status()['faults']})")
            store = robot.ctx.extra.get("store")
            if store is None:
                raise RobotAppError("sim-probe: the tag store did not open")
            store.add_object(target.object_id, target.footprint)
            now = proc.reactor.monotonic
            for line in (f"MAP LOAD NAME={MAP_NAME}",
                         f"POSE X={start.x} Y={start.y} A={start.theta}",
                         f"PROBE ID={target.object_id}"):
                reply = robot.handle_line(now(), line.encode())
                if not reply.startswith("ok"):
                    raise RobotAppError(f"sim-probe: the robot refused {line!r}: {reply}")
            w.add_step_hook(truth)
            until(lambda: robot.state not in ("idle",), 1.0)
            if not until(lambda: robot.state in ("idle", "fault"), max_s):
                robot.handle_line(now(), b"STOP")
            faults = robot.status()["faults"]
            # the recording is this command's output: wait for it as long as the disk
            # needs (a loaded machine writes its frames slowly), not the service's stop
            for writer in list(robot.ctx.extra.get("writers", [])):
                try:
                    writer.close(timeout_s=RECORDING_WAIT_S)
                except RobotAppError as exc:
                    raise RobotAppError(f"sim-probe: the probe of {object_id!r}: {exc}") \
                        from None
        finally:
            proc.close()                     # waits for the recording's writer
            sim.close()
        if truth.contact_pose is None:
            raise RobotAppError(f"sim-probe: the robot never touched {object_id!r} within "
                                f"{max_s:g} s" + (f" ({faults})" if faults else ""))
        done = sorted(p for p in state.probes.iterdir()
                      if p.is_dir() and not p.name.endswith(".partial"))
        if not done:
            raise RobotAppError(f"sim-probe: the probe of {object_id!r} left no complete "
                                f"recording" + (f" ({faults})" if faults else ""))
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        shutil.copytree(done[-1], out, dirs_exist_ok=True)
    tag = truth.tag(sim.world)
    (out / "true_tag.json").write_text(json.dumps(tag, indent=1) + "\n")
    return tag

