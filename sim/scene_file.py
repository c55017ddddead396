"""Scene files for the camera renderer (``robot-app render-foam --scene SCENE.json``).

A JSON object; coordinates in the foam frame (m, x out of the robot, y along the rod,
the idle rod's free edge at x = width_m):

    {"camera": "camera.toml", "foam": "foam.toml",        optional, relative to the file
     "objects": [{"id": "bin", "circle": {"x": 0.04, "y": 0.0, "r": 0.02}},
                 {"id": "box", "polygon": [[x, y], ...]}],  with optional "height_m",
                                                            "colour" [b, g, r], "texture"
                                                            none|noise|stripes|checker,
                                                            "texture_scale_m"
     "floor": {"colour": [b, g, r], "texture": "noise", "texture_scale_m": 0.004},
     "noise_sigma": 2.0, "edge_jitter_m": 0.0, "blur_sigma_px": 0.7, "brightness": 1.0,
     "shake_px": [0, 0], "seed": 0,
     "frames": [{"move": {"bin": [dx, dy]}, "brightness": 0.8, "shake_px": [1, 0],
                 "seed": 3, "hide": ["box"]}, ...]}

Frame 0 is always the idle rod (no objects); then one frame per entry of ``frames``
(objects moved by their offsets, settings overridden), or one frame with the objects
as given when ``frames`` is absent.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from robot_app.errors import RobotAppError
from robot_app.files import read_json
from sim.foam_camera import Scene, SceneObject
from sim.foam_rod import Circle, Polygon
from sim.textures import KINDS

SETTINGS = ("noise_sigma", "edge_jitter_m", "blur_sigma_px", "brightness", "seed")


class SceneError(RobotAppError):
    """A scene file is malformed."""


@dataclass(frozen=True)
class SceneSpec:
    camera: Path | None
    foam: Path | None
    base: Scene
    frames: list[Scene]

    def objects_at(self, k: int) -> tuple[SceneObject, ...]:
        return self.frames[k].objects


def _num(where: str, v: Any, *, positive: bool = False, minval: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SceneError(f"{where} = {v!r}: must be a finite number")
    if positive and not v > 0:
        raise SceneError(f"{where} = {v}: must be above 0")
    if minval is not None and v < minval:
        raise SceneError(f"{where} = {v}: must be at least {minval}")
    return float(v)


def _colour(where: str, v: Any) -> tuple[int, int, int]:
    if (not isinstance(v, list) or len(v) != 3
            or not all(isinstance(c, int) and 0 <= c <= 255 for c in v)):
        raise SceneError(f"{where} = {v!r}: must be [b, g, r] with integers 0-255")
    return (v[0], v[1], v[2])


def _object(where: str, d: Any) -> SceneObject:
    if not isinstance(d, dict) or not isinstance(d.get("id"), str) or not d["id"]:
        raise SceneError(f"{where}: must be an object with a string \"id\"")
    where = f"{where} ({d['id']})"
    if ("circle" in d) == ("polygon" in d):
        raise SceneError(f"{where}: needs exactly one of \"circle\" or \"polygon\"")
    if "circle" in d:
        c = d["circle"]
        if not isinstance(c, dict) or set(c) != {"x", "y", "r"}:
            raise SceneError(f"{where}.circle: must be {{\"x\", \"y\", \"r\"}}")
        shape = Circle(_num(f"{where}.circle.x", c["x"]), _num(f"{where}.circle.y", c["y"]),
                       _num(f"{where}.circle.r", c["r"], positive=True))
    else:
        v = d["polygon"]
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise SceneError(f"{where}.polygon: must be a list of [x, y]") from None
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.isfinite(arr).all():
            raise SceneError(f"{where}.polygon: must be 3 or more [x, y] points")
        area = 0.5 * np.sum(arr[:, 0] * np.roll(arr[:, 1], -1) - np.roll(arr[:, 0], -1)
                            * arr[:, 1])
        if abs(area) < 1e-10:
            raise SceneError(f"{where}.polygon: has no area")
        shape = Polygon(arr)
    known = {"id", "circle", "polygon", "height_m", "colour", "texture", "texture_scale_m"}
    extra = set(d) - known
    if extra:
        raise SceneError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
    tex = d.get("texture", "noise")
    if tex not in KINDS:
        raise SceneError(f"{where}.texture = {tex!r}: must be one of {', '.join(KINDS)}")
    return SceneObject(id=d["id"], shape=shape,
                       height_m=_num(f"{where}.height_m", d.get("height_m", 0.3),
                                     positive=True),
                       colour=_colour(f"{where}.colour", d.get("colour", [60, 160, 60])),
                       texture=tex,
                       texture_scale_m=_num(f"{where}.texture_scale_m",
                                            d.get("texture_scale_m", 0.01), positive=True))


def _settings(where: str, d: dict, base: Scene) -> Scene:
    kw: dict[str, Any] = {}
    for k in SETTINGS:
        if k in d:
            if k == "seed":
                if isinstance(d[k], bool) or not isinstance(d[k], int):
                    raise SceneError(f"{where}.seed = {d[k]!r}: must be an integer")
                kw[k] = d[k]
            else:
                kw[k] = _num(f"{where}.{k}", d[k], minval=0.0)
    if "shake_px" in d:
        v = d["shake_px"]
        if not isinstance(v, list) or len(v) != 2:
            raise SceneError(f"{where}.shake_px: must be [dx, dy] in pixels")
        kw["shake_px"] = (_num(f"{where}.shake_px[0]", v[0]), _num(f"{where}.shake_px[1]", v[1]))
    return replace(base, **kw)


def load_scene(path: str | os.PathLike[str]) -> SceneSpec:
    """Read and check a scene file; errors name the file and the entry."""
    where = str(path)
    doc = read_json(path, SceneError, "scene file")
    if not isinstance(doc, dict):
        raise SceneError(f"{where}: must be a JSON object")
    known = {"camera", "foam", "objects", "floor", "frames", "shake_px", *SETTINGS}
    extra = set(doc) - known
    if extra:
        raise SceneError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
    objs = doc.get("objects", [])
    if not isinstance(objs, list):
        raise SceneError(f"{where}: objects: must be a list")
    objects = tuple(_object(f"{where}: objects[{i}]", o) for i, o in enumerate(objs))
    ids = [o.id for o in objects]
    if len(set(ids)) != len(ids):
        raise SceneError(f"{where}: objects: ids must be unique")
    base = Scene()
    floor = doc.get("floor", {})
    if not isinstance(floor, dict):
        raise SceneError(f"{where}: floor: must be an object")
    if "colour" in floor:
        base = replace(base, floor_colour=_colour(f"{where}: floor.colour", floor["colour"]))
    if "texture" in floor:
        if floor["texture"] not in KINDS:
            raise SceneError(f"{where}: floor.texture = {floor['texture']!r}: must be one of "
                             f"{', '.join(KINDS)}")
        base = replace(base, floor_texture=floor["texture"])
    if "texture_scale_m" in floor:
        base = replace(base, floor_texture_scale_m=_num(
            f"{where}: floor.texture_scale_m", floor["texture_scale_m"], positive=True))
    base = _settings(f"{where}", doc, base)
    frames = [replace(base, objects=())]
    entries = doc.get("frames")
    if entries is None:
        frames.append(replace(base, objects=objects, seed=base.seed + 1))
    else:
        if not isinstance(entries, list):
            raise SceneError(f"{where}: frames: must be a list")
        for i, e in enumerate(entries):
            fw = f"{where}: frames[{i}]"
            if not isinstance(e, dict):
                raise SceneError(f"{fw}: must be an object")
            moves = e.get("move", {})
            hide = e.get("hide", [])
            if not isinstance(moves, dict) or not isinstance(hide, list):
                raise SceneError(f"{fw}: move must map ids to [dx, dy], hide list ids")
            for k in list(moves) + hide:
                if k not in ids:
                    raise SceneError(f"{fw}: no object with id {k!r}")
            objs_i = []
            for o in objects:
                if o.id in hide:
                    continue
                mv = moves.get(o.id, [0, 0])
                if not isinstance(mv, list) or len(mv) != 2:
                    raise SceneError(f"{fw}.move.{o.id}: must be [dx, dy] (m)")
                objs_i.append(o.moved(_num(f"{fw}.move.{o.id}[0]", mv[0]),
                                      _num(f"{fw}.move.{o.id}[1]", mv[1])))
            scene = _settings(fw, e, replace(base, seed=base.seed + i + 1))
            frames.append(replace(scene, objects=tuple(objs_i)))
    folder = Path(path).parent
    cam = Path(doc["camera"]) if "camera" in doc else None
    foam = Path(doc["foam"]) if "foam" in doc else None
    return SceneSpec(camera=None if cam is None else (cam if cam.is_absolute() else folder / cam),
                     foam=None if foam is None else (foam if foam.is_absolute() else folder / foam),
                     base=base, frames=frames)
