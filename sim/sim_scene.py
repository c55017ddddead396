"""Simulator scene files (TOML): a map or walls, objects with their physical properties
and looks, and the robot's start. World coordinates in m, angles in rad::

    map = "office.yaml"                 optional: a map_server map, relative to this file
    walls = [[x0, y0, x1, y1], ...]     optional: wall segments (2 cm thick)
    drops = [[[x, y], [x, y], [x, y], ...], ...]
                                        optional: floor polygons where the floor falls
                                        away (stairs): cliff sensors see them, wheels
                                        fall in
    [robot]
    start = [x, y, theta]
    [[objects]]
    id = "stool"
    box = [length_m, width_m]           or  circle = radius_m  or  polygon = [[x, y], ...]
    pose = [x, y, theta]
    mass_kg = 3.0
    mu_static = 0.3                     floor friction coefficients
    mu_dynamic = 0.27
    fixed = false
    hinge = [x, y]                      optional: a door wing turning on this world point
    hinge_damping_nm_s = 2.0            its damping (N m s): how soon it comes to rest
    tip_height_m = 0.4                  optional, with base_half_m: it can tip over
    base_half_m = 0.1
    face_stiffness_n_m = 13000          optional: a sprung face (deformable), N/m
    height_m = 0.45                     looks: for the camera
    colour = [b, g, r]
    texture = "noise"                   none | noise | stripes | checker

Errors name the file, the object and the key.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.interfaces import Pose2D
from robot_app.errors import RobotAppError
from robot_app.files import read_text
from robot_app.names import RULE_TEXT, is_file_name
from sim.textures import KINDS
from sim.world import ObjectSpec

PHYSICS = ("mass_kg", "mu_static", "mu_dynamic", "tip_height_m", "base_half_m",
           "hinge_damping_nm_s", "face_stiffness_n_m")
LOOKS = ("height_m", "colour", "texture")


class SimSceneError(RobotAppError):
    """A simulator scene file is malformed."""


@dataclass(frozen=True)
class SimScene:
    path: Path
    map_path: Path | None
    walls: list[tuple[float, float, float, float]]
    start: Pose2D
    objects: list[ObjectSpec]
    looks: dict[str, dict]
    drops: list[tuple[tuple[float, float], ...]] = ()


def _num(where: str, v: Any, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SimSceneError(f"{where} = {v!r}: must be a finite number")
    if positive and not v > 0:
        raise SimSceneError(f"{where} = {v}: must be above 0")
    return float(v)


def _vec(where: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise SimSceneError(f"{where} = {v!r}: must be a list of {n} numbers")
    return tuple(_num(f"{where}[{i}]", x) for i, x in enumerate(v))


def _polygon(where: str, pts: Any) -> tuple[tuple[float, float], ...]:
    if not isinstance(pts, list) or len(pts) < 3:
        raise SimSceneError(f"{where}: must be 3 or more [x, y] points")
    return tuple(_vec(f"{where}[{i}]", q, 2) for i, q in enumerate(pts))


def _object(where: str, d: Any) -> tuple[ObjectSpec, dict]:
    if not isinstance(d, dict) or not isinstance(d.get("id"), str) or not d["id"]:
        raise SimSceneError(f"{where}: must be a table with a string id")
    if not is_file_name(d["id"]):
        raise SimSceneError(f"{where}: id {d['id']!r}: names the object's probe folder and "
                            f"pictures, so it must be {RULE_TEXT}")
    where = f"{where} ({d['id']})"
    kinds = [k for k in ("box", "circle", "polygon") if k in d]
    if len(kinds) != 1:
        raise SimSceneError(f"{where}: needs exactly one of box, circle or polygon")
    known = {"id", "box", "circle", "polygon", "pose", "fixed", "hinge", *PHYSICS, *LOOKS}
    extra = sorted(set(d) - known)
    if extra:
        raise SimSceneError(f"{where}: unknown key(s) {', '.join(extra)}")
    kw: dict[str, Any] = {}
    if "box" in d:
        length, width = _vec(f"{where}.box", d["box"], 2)
        if length <= 0 or width <= 0:
            raise SimSceneError(f"{where}.box = {d['box']}: sides must be above 0")
        kw["vertices"] = ((-length / 2, -width / 2), (length / 2, -width / 2),
                          (length / 2, width / 2), (-length / 2, width / 2))
    elif "circle" in d:
        kw["radius_m"] = _num(f"{where}.circle", d["circle"], positive=True)
    else:
        kw["vertices"] = _polygon(f"{where}.polygon", d["polygon"])
    pose = Pose2D(*_vec(f"{where}.pose", d.get("pose"), 3))
    for k in PHYSICS:
        if k in d:
            kw[k] = _num(f"{where}.{k}", d[k], positive=True)
    mu_s, mu_d = kw.get("mu_static", 0.5), kw.get("mu_dynamic", 0.4)
    if mu_d > mu_s:
        raise SimSceneError(f"{where}.mu_dynamic = {mu_d}: must not be above "
                            f"mu_static = {mu_s}")
    if ("tip_height_m" in kw) != ("base_half_m" in kw):
        raise SimSceneError(f"{where}: tip_height_m and base_half_m go together")
    if "fixed" in d:
        if not isinstance(d["fixed"], bool):
            raise SimSceneError(f"{where}.fixed = {d['fixed']!r}: must be true or false")
        kw["fixed"] = d["fixed"]
    if "hinge" in d:
        kw["hinge"] = _vec(f"{where}.hinge", d["hinge"], 2)
    look: dict[str, Any] = {}
    if "height_m" in d:
        look["height_m"] = _num(f"{where}.height_m", d["height_m"], positive=True)
    if "colour" in d:
        c = d["colour"]
        if not (isinstance(c, list) and len(c) == 3
                and all(isinstance(x, int) and 0 <= x <= 255 for x in c)):
            raise SimSceneError(f"{where}.colour = {c!r}: must be [b, g, r], integers 0-255")
        look["colour"] = tuple(c)
    if "texture" in d:
        if d["texture"] not in KINDS:
            raise SimSceneError(f"{where}.texture = {d['texture']!r}: must be one of "
                                f"{', '.join(KINDS)}")
        look["texture"] = d["texture"]
    return ObjectSpec(d["id"], pose, **kw), look


def load_sim_scene(path: str | os.PathLike[str]) -> SimScene:
    """Read and check a simulator scene file."""
    p = Path(path)
    try:
        doc = tomllib.loads(read_text(p, SimSceneError, "scene file"))
    except tomllib.TOMLDecodeError as exc:
        raise SimSceneError(f"{p}: not valid TOML ({exc})") from None
    extra = sorted(set(doc) - {"map", "walls", "drops", "robot", "objects"})
    if extra:
        raise SimSceneError(f"{p}: unknown key(s) {', '.join(extra)}")
    map_path = None
    if "map" in doc:
        if not isinstance(doc["map"], str):
            raise SimSceneError(f"{p}: map = {doc['map']!r}: must be a file name")
        map_path = (p.parent / doc["map"]).resolve()
        if not map_path.is_file():
            raise SimSceneError(f"{p}: map = {doc['map']!r}: no such file {map_path}")
    walls = [_vec(f"{p}: walls[{i}]", w, 4) for i, w in enumerate(doc.get("walls", []))]
    drops = [_polygon(f"{p}: drops[{i}]", d) for i, d in enumerate(doc.get("drops", []))]
    robot = doc.get("robot", {})
    if not isinstance(robot, dict) or set(robot) - {"start"}:
        raise SimSceneError(f"{p}: [robot] holds only start = [x, y, theta]")
    start = Pose2D(*_vec(f"{p}: robot.start", robot.get("start", [0, 0, 0]), 3))
    objects, looks = [], {}
    for i, d in enumerate(doc.get("objects", [])):
        spec, look = _object(f"{p}: objects[{i}]", d)
        if spec.id in looks:
            raise SimSceneError(f"{p}: objects[{i}] ({spec.id}): the id is taken")
        objects.append(spec)
        looks[spec.id] = look
    return SimScene(p, map_path, walls, start, objects, looks, drops)
