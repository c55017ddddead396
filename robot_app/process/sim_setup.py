"""``robot-app run --sim SCENE``: the same process on a simulated world.

Each driver section chooses how the simulator serves it:

- ``driver = "sim"``: the simulator's in-process driver. With every section so, the loop
  runs on the simulated clock, as fast as the host allows, or paced to the wall clock
  with ``--real-time``.
- ``driver = "kobuki"`` / ``"hokuyo"``: the protocol emulator on a pty in the state
  directory, driven by the world, with the real driver reading it, so the bytes on the
  wire are the robot's. The emulators keep real time, and so does the loop.
- ``driver = "usb"``: the simulated camera in process (there is no camera on a wire to
  emulate). ``"fake"`` stays the fake.
"""

from __future__ import annotations

import threading

from robot_app.cli_sensor import DEFAULT_CAMERA, DEFAULT_FOAM
from robot_app.config import Config
from robot_app.perception.camera import load_camera
from robot_app.perception.foam import load_foam
from robot_app.planning.mapio import load_map
from robot_app.process.reactor import SimTime, TimeSource, WallTime
from robot_app.statedir import StateDir
from sim.provider import SimDrivers
from sim.sim_drivers import SimClock
from sim.sim_scene import load_sim_scene
from sim.sim_serial import SimHokuyoEmulator, SimKobukiEmulator
from sim.world import RobotSpec, World


class _Locked:
    """A simulated driver read under the world's lock while an emulator thread steps it."""

    def __init__(self, driver, lock: threading.Lock) -> None:
        self._driver = driver
        self._lock = lock

    def __getattr__(self, name: str):
        return getattr(self._driver, name)

    def latest(self):
        with self._lock:
            return self._driver.latest()


class _LockedProvider:
    def __init__(self, provider: SimDrivers, lock: threading.Lock) -> None:
        self._p = provider
        self._lock = lock

    def base(self, section):
        return _Locked(self._p.base(section), self._lock)

    def laser(self, section):
        return _Locked(self._p.laser(section), self._lock)

    def camera(self, section):
        return _Locked(self._p.camera(section), self._lock)


def on_simulator(cfg: Config, camera_fps: float | None = None) -> Config:
    """``cfg`` with the base, laser and camera on the simulator's in-process drivers (the
    loop on the simulated clock), the camera at ``camera_fps`` (Hz) if given."""
    from robot_app.process.run import replace_section
    cfg = replace_section(cfg, "base", driver="sim")
    cfg = replace_section(cfg, "laser", driver="sim")
    extra = {} if camera_fps is None else {"fps": float(camera_fps)}
    return replace_section(cfg, "camera", driver="sim", **extra)


class SimSetup:
    """The world of a scene file, its clock, and the drivers the config asks for. The
    emulator classes are attributes, so a benchmark can time what the base receives."""

    kobuki_emulator = SimKobukiEmulator
    hokuyo_emulator = SimHokuyoEmulator
    # the emulated firmware's own command timeout (s); None keeps the last command
    base_command_timeout_s: float | None = None

    def __init__(self, scene_path: str, cfg: Config, real_time: bool = False,
                 seed: int = 0, camera_path: str | None = None) -> None:
        self.scene = load_sim_scene(scene_path)
        world = World(load_foam(DEFAULT_FOAM), self.scene.objects, self.scene.walls,
                      RobotSpec(radius_m=cfg.robot.radius_m, rod_offset_m=cfg.robot.radius_m),
                      self.scene.start, drops=self.scene.drops)
        if self.scene.map_path is not None:
            world.add_map_walls(load_map(self.scene.map_path))
        self.world = world
        self.clock = SimClock(world, real_time=real_time)
        self.lock = threading.Lock()
        self.provider = SimDrivers(world, load_camera(camera_path or DEFAULT_CAMERA),
                                   self.scene.looks,
                                   seed=seed, fps=cfg.camera.fps)
        self.emulators: list = []

    def adapt(self, cfg: Config, state: StateDir) -> Config:
        """``cfg`` with the wired sections pointed at emulators on ptys."""
        from robot_app.process.run import replace_section
        if cfg.base.driver == "kobuki":
            emu = self.kobuki_emulator(str(state.root / "sim-kobuki.tty"), self.world, self.lock,
                                       real_time=True,
                                       command_timeout_s=self.base_command_timeout_s).start()
            self.emulators.append(emu)
            cfg = replace_section(cfg, "base", port=emu.path)
        if cfg.laser.driver == "hokuyo":
            emu = self.hokuyo_emulator(str(state.root / "sim-hokuyo.tty"), self.world, self.lock,
                                    mount_x_m=cfg.laser.mount_x_m).start()
            self.emulators.append(emu)
            cfg = replace_section(cfg, "laser", port=emu.path)
        if cfg.camera.driver == "usb":
            cfg = replace_section(cfg, "camera", driver="sim")
        if self.emulators:
            self.provider = _LockedProvider(self.provider, self.lock)
        return cfg

    def time_source(self) -> TimeSource:
        if self.emulators:
            return WallTime()
        return SimTime(self.clock, self.clock.advance, self.world.dt)

    def close(self) -> None:
        for emu in self.emulators:
            emu.stop()
        self.emulators.clear()
