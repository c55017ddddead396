"""The simulated camera (the simulator issue, section 2): the sensor issue's renderer fed
from the world. The floor's texture is fixed in the world, the objects are drawn where the
physics has them (in the foam frame of the moment), and the rod is drawn deformed by the
contact the physics computed, not by a separate solve."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from drivers.interfaces import CameraFrame
from robot_app.perception.camera import Camera
from sim.foam_camera import Scene, SceneObject, Truth, render
from sim.world import World

VIEW_M = 0.6          # objects farther than this from the rod are not drawn
FALL_S = 0.3          # a toppling object is seen going over for this long


class SimCamera:
    """The Camera interface on the simulated robot: ``read()`` renders the world now."""

    def __init__(self, world: World, camera: Camera, looks: dict[str, dict] | None = None,
                 scene: Scene | None = None, seed: int = 0) -> None:
        self.world = world
        self.camera = camera
        self.looks = looks or {}
        self.scene = scene or Scene()
        self.seed = seed
        self.index = 0

    def objects_in_view(self) -> tuple[SceneObject, ...]:
        fp = self.world.foam_pose()
        out = []
        for oid, obj in self.world.objects.items():
            going = 0.0
            if obj.fallen:
                going = (self.world.t - obj.fell_at_s) / FALL_S
                if going >= 1.0:
                    continue
            p = obj.body.position
            dx, dy = p.x - fp.x, p.y - fp.y
            if math.hypot(dx, dy) > VIEW_M:
                continue
            c, s = math.cos(fp.theta), math.sin(fp.theta)
            cx, cy = c * dx + s * dy, -s * dx + c * dy
            shape = World.in_foam_frame(obj, fp)
            look = self.looks.get(oid, {})
            seen = SceneObject(oid, shape, texture_pose=(cx, cy, obj.body.angle - fp.theta),
                               **look)
            # a sprung face shows where it has given way, away from the rod
            if obj.face_m > 0:
                seen = seen.moved(obj.face_m, 0.0)
            if obj.fallen:
                seen = self._toppling(seen, obj, fp, going)
            out.append(seen)
        return tuple(out)

    @staticmethod
    def _toppling(seen: SceneObject, obj, fp, going: float) -> SceneObject:
        """A falling object ``going`` of the way over (0 .. 1): its top swings away
        along the push, fast, so it blurs and leaves the view."""
        tx, ty = obj.fell_towards
        c, s = math.cos(fp.theta), math.sin(fp.theta)
        reach = 0.5 * seen.height_m * going ** 2            # it accelerates as it goes
        moved = seen.moved(reach * (c * tx + s * ty), reach * (-s * tx + c * ty))
        return replace(moved, opacity=1.0 - going, blur_px=0.5 + 6.0 * going)

    def read(self) -> CameraFrame:
        fp = self.world.foam_pose()
        r = self.world.reading
        truth = Truth(r.s_m, np.asarray(r.delta_m, float))
        sc = replace(self.scene, objects=self.objects_in_view(),
                     floor_pose=(fp.x, fp.y, fp.theta), seed=self.seed + self.index)
        img, _ = render(self.camera, self.world.foam, sc, truth)
        frame = CameraFrame(img, self.world.t, self.index)
        self.index += 1
        return frame
