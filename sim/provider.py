"""The simulator's drivers built from the robot's config sections, for
``drivers.factory`` (``driver = "sim"``): one world, one seed, the camera model and the
objects' looks from the scene."""

from __future__ import annotations

from drivers.sections import BaseSection, CameraSection, LaserSection
from robot_app.perception.camera import Camera
from sim.foam_camera import Scene
from sim.sim_camera import SimCamera
from sim.sim_drivers import SimBase, SimLaser
from sim.world import World


class SimDrivers:
    """Builds :class:`SimBase`, :class:`SimLaser` and :class:`SimCamera` on ``world``.

    ``fps`` caps the simulated camera's rate (each frame is a render, about 12 ms at
    1600x896): it renders at the lower of this and ``[camera] fps``. ``scene`` holds the
    renderer's settings (noise, blur; its objects come from the world)."""

    def __init__(self, world: World, camera_model: Camera,
                 looks: dict[str, dict] | None = None, seed: int = 0, fps: float = 30.0,
                 scene: Scene | None = None) -> None:
        if not fps > 0:
            raise ValueError(f"SimDrivers: fps = {fps}: must be above 0")
        self.world = world
        self.camera_model = camera_model
        self.looks = looks or {}
        self.seed = seed
        self.fps = fps
        self.scene = scene

    def base(self, section: BaseSection) -> SimBase:
        """The base, with ``[base] cmd_timeout_s``."""
        return SimBase(self.world, seed=self.seed, cmd_timeout_s=section.cmd_timeout_s)

    def laser(self, section: LaserSection) -> SimLaser:
        """The laser at ``[laser] mount_x_m``, reaching ``max_range_m``."""
        return SimLaser(self.world, section.mount_x_m, seed=self.seed,
                        max_range_m=section.max_range_m)

    def camera(self, section: CameraSection) -> SimCamera:
        """The camera (the scene's camera model; ``[camera] fps``, capped by ``fps``)."""
        return SimCamera(self.world, self.camera_model, self.looks, self.scene,
                         seed=self.seed, fps=min(section.fps, self.fps))
