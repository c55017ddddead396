"""The simulated camera: the foam renderer fed from the world. The floor's texture is
fixed in the world, the objects are drawn where the physics has them (in the foam frame
of the moment), and the rod is drawn deformed by the contact the physics computed, not
by a separate solve.

Frames follow simulated time at ``fps``: :meth:`SimCamera.latest` gives the frame of
the newest period that began, at most one a period. A render costs about 12-20 ms at
1600x896, so nothing renders when nobody looks: a frame holds what the camera saw when it
was taken (the objects in view, the floor's pose, the rod's deformation) and draws its
pixels the first time its ``image`` is read. A reader that only checks that frames come
(the process outside probing and pushing) costs nothing. The frame's ``index`` is the
period's number, so a reader sees the frames it skipped, and its noise is seeded by it:
the same run gives the same bytes, whenever they are drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from drivers.interfaces import CameraFrame
from robot_app.perception.camera import Camera
from sim.foam_camera import Scene, SceneObject, Truth, render
from sim.world import World

VIEW_M = 0.6          # objects farther than this from the rod are not drawn
FALL_S = 0.3          # a toppling object is seen going over for this long
_EPS = 1e-6           # a time a hair short of a period's start counts as in it


class SimCamera:
    """The Camera interface on the simulated robot."""

    def __init__(self, world: World, camera: Camera, looks: dict[str, dict] | None = None,
                 scene: Scene | None = None, seed: int = 0, fps: float = 30.0) -> None:
        if not fps > 0:
            raise ValueError(f"SimCamera: fps = {fps}: must be above 0")
        self.world = world
        self.camera = camera
        self.looks = looks or {}
        self.scene = scene or Scene()
        self.seed = seed
        self.fps = fps
        self.fault: str | None = "not open"
        self.renders = 0                 # frames rendered so far
        self._frame: CameraFrame | None = None
        self._open = False

    def open(self) -> None:
        """Start delivering. The renderer's static layers for this camera (each pixel's
        point on the floor and the objects' plane: seconds at 1600x896) are made now, as a
        real camera starts up, not in the middle of the first probe."""
        if not self._open:
            render(self.camera, self.world.foam, self.scene)
        self._open = True
        self.fault = None

    def close(self) -> None:
        """Stop delivering; idempotent."""
        self._open = False

    def latest(self) -> CameraFrame | None:
        """The frame of the newest 1/fps period of simulated time that began (None
        before :meth:`open`): rendered now if this period has none yet."""
        if not self._open:
            return None
        period = math.floor(self.world.t * self.fps + _EPS)
        if self._frame is None or self._frame.index != period:
            self._frame = self._render(period)
        return self._frame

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

    def _render(self, index: int) -> CameraFrame:
        fp = self.world.foam_pose()
        r = self.world.reading
        truth = Truth(np.array(r.s_m, float), np.array(r.delta_m, float))
        sc = replace(self.scene, objects=self.objects_in_view(),
                     floor_pose=(fp.x, fp.y, fp.theta), seed=self.seed + index)
        foam = self.world.foam

        def draw() -> np.ndarray:
            self.renders += 1
            return render(self.camera, foam, sc, truth)[0]
        return SimFrame(t_s=self.world.t, index=index, draw=draw)


class SimFrame(CameraFrame):
    """A :class:`CameraFrame` whose pixels are drawn when first read (then kept); made
    with ``image`` (as ``dataclasses.replace`` does) it holds those pixels."""

    def __init__(self, image: np.ndarray | None = None, t_s: float = 0.0, index: int = 0,
                 *, draw: Callable[[], np.ndarray] | None = None) -> None:
        if (image is None) == (draw is None):
            raise ValueError("SimFrame: give either the image or how to draw it")
        object.__setattr__(self, "_draw", draw)
        object.__setattr__(self, "_image", image)
        object.__setattr__(self, "t_s", t_s)
        object.__setattr__(self, "index", index)

    @property
    def image(self) -> np.ndarray:          # type: ignore[override]
        if self._image is None:
            object.__setattr__(self, "_image", self._draw())
            object.__setattr__(self, "_draw", None)
        return self._image
