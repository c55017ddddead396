"""Shared set-up of the sensor tests: the shipped camera and foam, rendered frames with
the paper's noise level (about 70 um per static snake point)."""

from __future__ import annotations

import functools

from robot_app.cli_sensor import DEFAULT_CAMERA, DEFAULT_FOAM
from robot_app.perception.camera import load_camera
from robot_app.perception.foam import load_foam
from robot_app.perception.snake import FoamTracker
from sim.foam_camera import Scene, SceneObject, render
from sim.foam_objects import depth_for_force
from sim.sensor_matrix import NOISE  # noqa: F401  (the tests' noise level)


@functools.cache
def camera():
    return load_camera(DEFAULT_CAMERA)


@functools.cache
def foam():
    return load_foam(DEFAULT_FOAM)


def idle_frame(seed: int = 1, **kw):
    return render(camera(), foam(), Scene(seed=seed, **{**NOISE, **kw}))[0]


def tracker(seed: int = 1, **kw) -> FoamTracker:
    tr = FoamTracker(camera(), foam())
    tr.initialise(idle_frame(seed, **kw))
    return tr


@functools.cache
def depth(kind: str, force_n: float) -> float:
    return depth_for_force(foam(), MAKERS[kind], force_n)


def frame(kind: str, force_n: float, seed: int, **kw):
    obj = SceneObject(kind, MAKERS[kind](depth(kind, force_n)), **kw.pop("obj", {}))
    return render(camera(), foam(), Scene(objects=(obj,), seed=seed, **{**NOISE, **kw}))


def _makers():
    from sim.foam_objects import box_corner, cylinder, large_plate, small_plate

    return {"large_plate": lambda d: large_plate(foam(), d),
            "cylinder_4cm": lambda d: cylinder(foam(), d, 0.01, 0.04),
            "cylinder_12cm": lambda d: cylinder(foam(), d, -0.02, 0.12),
            "small_plate_4cm": lambda d: small_plate(foam(), d, 0.03, 0.04),
            "box_corner": lambda d: box_corner(foam(), d, 0.0)}


MAKERS = _makers()
EXPECTED_KIND = {"large_plate": "line", "cylinder_4cm": "circle", "cylinder_12cm": "circle",
                 "small_plate_4cm": "segment", "box_corner": "corner"}
RADIUS = {"cylinder_4cm": 0.02, "cylinder_12cm": 0.06}
