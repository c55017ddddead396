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

import cv2
import numpy as np
from scipy import ndimage

from drivers.interfaces import Pose2D
from robot_app.errors import RobotAppError
from robot_app.files import read_text
from robot_app.names import RULE_TEXT, is_file_name
from robot_app.planning.grid import distance_to_segment
from sim.textures import KINDS
from sim.world import ObjectSpec, RobotSpec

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


#: the farthest a scene's coordinates may lie from its origin (m)
MAX_COORD_M = 10_000.0


def _num(where: str, v: Any, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SimSceneError(f"{where} = {v!r}: must be a finite number")
    if positive and not v > 0:
        raise SimSceneError(f"{where} = {v}: must be above 0")
    return float(v)


def _vec(where: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise SimSceneError(f"{where} = {v!r}: must be a list of {n} numbers")
    out = tuple(_num(f"{where}[{i}]", x) for i, x in enumerate(v))
    for i, x in enumerate(out):
        if abs(x) > MAX_COORD_M:
            raise SimSceneError(f"{where}[{i}] = {x:g}: must be within {MAX_COORD_M:g} of 0 "
                                f"(m; a scene is a building, not a continent)")
    return out


def _outside_rooms(start: Pose2D, walls) -> bool:
    """Whether the walls close some room and ``start`` lies in none: on a raster of the
    walls, the start's cell joins the open space round the scene while some free cell
    does not. A scene whose walls close nothing (a single wall) has no outside."""
    xs = [v for w in walls for v in (w[0], w[2])] + [start.x]
    ys = [v for w in walls for v in (w[1], w[3])] + [start.y]
    x0, y0 = min(xs) - 1.0, min(ys) - 1.0
    span = max(max(xs) - x0, max(ys) - y0) + 1.0
    res = max(0.05, span / 1500)             # at most 1500 cells a side
    w, h = int(math.ceil((max(xs) + 1.0 - x0) / res)) + 1, \
        int(math.ceil((max(ys) + 1.0 - y0) / res)) + 1
    img = np.zeros((h, w), np.uint8)
    for a, b, c, d in walls:
        cv2.line(img, (int((a - x0) / res), int((b - y0) / res)),
                 (int((c - x0) / res), int((d - y0) / res)), 1, 2)
    lab, _ = ndimage.label(img == 0)
    outside = lab[0, 0]
    enclosed = bool(((lab != outside) & (lab > 0)).any())
    return enclosed and lab[int((start.y - y0) / res), int((start.x - x0) / res)] == outside


def _check_start(p: Path, start: Pose2D, walls, objects) -> None:
    """The robot must stand inside the walls' extent, clear of every wall and object."""
    xy = (start.x, start.y)
    r = RobotSpec().radius_m
    if walls:
        if _outside_rooms(start, walls):
            raise SimSceneError(f"{p}: robot.start ({start.x:g}, {start.y:g}) lies outside "
                                f"the rooms the walls close")
        for i, w in enumerate(walls):
            d = distance_to_segment(xy, (w[0], w[1]), (w[2], w[3]))
            if d < r:
                raise SimSceneError(f"{p}: robot.start ({start.x:g}, {start.y:g}) is {d:.2f} m "
                                    f"from walls[{i}]: the robot (radius {r:g} m) would stand "
                                    f"in it")
    for o in objects:
        ox, oy = o.pose.x, o.pose.y
        if o.radius_m is not None:
            d = math.hypot(start.x - ox, start.y - oy) - o.radius_m
        else:
            c, s_ = math.cos(o.pose.theta), math.sin(o.pose.theta)
            pts = np.array([(ox + c * vx - s_ * vy, oy + s_ * vx + c * vy)
                            for vx, vy in o.vertices], np.float32)
            d = -cv2.pointPolygonTest(pts, xy, True)       # negative inside
        if d < r:
            raise SimSceneError(f"{p}: robot.start ({start.x:g}, {start.y:g}) is "
                                f"{'inside' if d < 0 else f'{d:.2f} m from'} object "
                                f"{o.id!r}: the robot (radius {r:g} m) would stand in it")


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
    objects, looks = [], {}
    for i, d in enumerate(doc.get("objects", [])):
        spec, look = _object(f"{p}: objects[{i}]", d)
        if spec.id in looks:
            raise SimSceneError(f"{p}: objects[{i}] ({spec.id}): the id is taken")
        objects.append(spec)
        looks[spec.id] = look
    if not walls and not drops and map_path is None and not doc.get("objects"):
        raise SimSceneError(f"{p}: an empty scene: give it walls, objects, drops or a map")
    robot = doc.get("robot", {})
    if not isinstance(robot, dict) or set(robot) - {"start"}:
        raise SimSceneError(f"{p}: [robot] holds only start = [x, y, theta]")
    if "start" not in robot:
        raise SimSceneError(f"{p}: needs [robot] start = [x, y, theta] (m, m, rad): where "
                            f"the robot stands")
    start = Pose2D(*_vec(f"{p}: robot.start", robot["start"], 3))
    _check_start(p, start, walls, objects)
    return SimScene(p, map_path, walls, start, objects, looks, drops)
