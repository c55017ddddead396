"""The robot's channels in one Foxglove context, with Foxglove's well-known schemas where
one exists and JSON (with a JSON schema, for the plot panel) otherwise. Whatever sinks the
context has (an MCAP file, the WebSocket server) get every message. Times are
nanoseconds since the Unix epoch; positions are m and angles rad, in the frames ``map``
(the map), ``odom`` (odometry), ``base_link`` (the base's centre), ``laser`` and
``camera``."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable

import foxglove
import numpy as np
from foxglove.channels import (
    CompressedImageChannel,
    FrameTransformsChannel,
    GridChannel,
    LaserScanChannel,
    LogChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    Color,
    CompressedImage,
    FrameTransform,
    FrameTransforms,
    Grid,
    LaserScan,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    Timestamp,
    Vector2,
    Vector3,
)

#: topic of each channel, by the names ``[recording] channels_off`` takes
TOPICS = {"scan": "/scan", "tf": "/tf", "pose": "/pose", "map": "/map", "route": "/route",
          "path": "/path", "camera": "/camera/image", "overlay": "/foam/overlay",
          "foam": "/foam/contacts", "state": "/state", "commands": "/commands",
          "log": "/log", "faults": "/faults", "tags": "/tags", "probe": "/probe"}
PROBE_FRAMES = "/probe/frames"          # lossless PNG frames of each probe
PROBE_ODOMETRY = "/probe/odometry"

_OBJECT = "object"
SCHEMAS = {
    "foam": {"type": _OBJECT, "properties": {
        "t_s": {"type": "number"}, "force_n": {"type": "number"},
        "delta_m": {"type": "number"}, "platform_m": {"type": "number"},
        "object_m": {"type": "number"}, "stop": {"type": ["string", "null"]},
        "primitive": {"type": ["string", "null"]},
        "events": {"type": "array", "items": {"type": "string"}},
        "contacts": {"type": "array", "items": {"type": _OBJECT, "properties": {
            "s1_m": {"type": "number"}, "s2_m": {"type": "number"},
            "force_n": {"type": "number"}, "peak_delta_m": {"type": "number"},
            "saturated": {"type": "boolean"}}}}}},
    "state": {"type": _OBJECT, "properties": {
        "state": {"type": "string"}, "src": {"type": "string"},
        "trigger": {"type": "string"}, "level": {"type": "integer"}}},
    "commands": {"type": _OBJECT, "properties": {
        "line": {"type": "string"}, "reply": {"type": "string"}, "ok": {"type": "boolean"}}},
    "faults": {"type": _OBJECT, "properties": {"faults": {"type": "array", "items": {
        "type": _OBJECT, "properties": {"kind": {"type": "string"},
                                        "message": {"type": "string"},
                                        "since_s": {"type": "number"}}}}}},
    "tags": {"type": _OBJECT, "properties": {"tags": {"type": _OBJECT}}},
    "probe": {"type": _OBJECT, "properties": {
        "event": {"type": "string", "enum": ["start", "end"]}, "object": {"type": "string"},
        "folder": {"type": "string"}, "files": {"type": _OBJECT}}},
    "probe_odometry": {"type": _OBJECT, "properties": {
        "t_s": {"type": "number"}, "x_m": {"type": "number"}, "y_m": {"type": "number"},
        "theta_rad": {"type": "number"}}},
}


def _json_channel(topic: str, name: str, context: foxglove.Context) -> foxglove.Channel:
    """A JSON channel whose schema is named ``robot_app.<name>`` (a JSON schema)."""
    schema = foxglove.Schema(name=f"robot_app.{name}", encoding="jsonschema",
                             data=json.dumps(SCHEMAS[name]).encode())
    return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)


def _finite(v):
    """``v`` with every non-finite number as None: JSON has no NaN or infinity."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    return v


def stamp(t_ns: int) -> Timestamp:
    return Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def yaw(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def transform(t_ns: int, parent: str, child: str, x: float, y: float, theta: float,
              z: float = 0.0) -> FrameTransform:
    return FrameTransform(timestamp=stamp(t_ns), parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=float(x), y=float(y), z=float(z)),
                          rotation=yaw(float(theta)))


def pose(x: float, y: float, theta: float) -> Pose:
    return Pose(position=Vector3(x=float(x), y=float(y), z=0.0), orientation=yaw(float(theta)))


class Channels:
    """The channels, made in ``context``; those named in ``off`` are never made, so they are
    neither recorded nor served. Every ``log_*`` is a no-op for a channel that is off."""

    def __init__(self, context: foxglove.Context, off: Iterable[str] = ()) -> None:
        self.context = context
        self.off = frozenset(off)
        on = [n for n in TOPICS if n not in self.off]
        c = context
        typed = {"scan": LaserScanChannel, "tf": FrameTransformsChannel,
                 "pose": PoseInFrameChannel, "map": GridChannel, "route": SceneUpdateChannel,
                 "path": SceneUpdateChannel, "camera": CompressedImageChannel,
                 "overlay": CompressedImageChannel, "log": LogChannel}
        self.ch: dict[str, object] = {}
        for name in on:
            if name in typed:
                self.ch[name] = typed[name](TOPICS[name], context=c)
            else:
                self.ch[name] = _json_channel(TOPICS[name], name, c)
        if "probe" in self.ch:
            self.ch["probe_frames"] = CompressedImageChannel(PROBE_FRAMES, context=c)
            self.ch["probe_odometry"] = _json_channel(PROBE_ODOMETRY, "probe_odometry", c)

    def on(self, name: str) -> bool:
        return name in self.ch

    def log(self, name: str, msg, t_ns: int) -> None:
        ch = self.ch.get(name)
        if ch is not None:
            ch.log(msg, log_time=int(t_ns))

    # --- typed messages --------------------------------------------------------------

    def log_scan(self, t_ns: int, ranges_m: np.ndarray, angles_rad: np.ndarray) -> None:
        if "scan" not in self.ch or len(angles_rad) < 2:
            return
        r = np.asarray(ranges_m, float)
        r = np.where(np.isfinite(r), r, math.inf)       # no return: nothing drawn
        self.log("scan", LaserScan(timestamp=stamp(t_ns), frame_id="laser", pose=pose(0, 0, 0),
                                   start_angle=float(angles_rad[0]),
                                   end_angle=float(angles_rad[-1]), ranges=r.tolist(),
                                   intensities=[]), t_ns)

    def log_transforms(self, t_ns: int, transforms: list[FrameTransform]) -> None:
        self.log("tf", FrameTransforms(transforms=transforms), t_ns)

    def log_pose(self, t_ns: int, x: float, y: float, theta: float) -> None:
        self.log("pose", PoseInFrame(timestamp=stamp(t_ns), frame_id="map",
                                     pose=pose(x, y, theta)), t_ns)

    def log_map(self, t_ns: int, occupancy: np.ndarray, resolution_m: float,
                origin: tuple[float, float, float]) -> None:
        """``occupancy``: per cell 0 free, 100 occupied, 255 unknown (uint8), row 0 at the
        top (image order); ``origin``: the bottom-left corner's map pose (m, m, rad)."""
        if "map" not in self.ch:
            return
        rows = np.ascontiguousarray(occupancy[::-1])    # Grid rows run up from the origin
        self.log("map", Grid(
            timestamp=stamp(t_ns), frame_id="map", pose=pose(*origin),
            column_count=int(occupancy.shape[1]),
            cell_size=Vector2(x=float(resolution_m), y=float(resolution_m)),
            row_stride=int(occupancy.shape[1]), cell_stride=1,
            fields=[PackedElementField(name="occupancy", offset=0,
                                       type=PackedElementFieldNumericType.Uint8)],
            data=rows.tobytes()), t_ns)

    def log_lines(self, name: str, t_ns: int, lines: list[tuple[str, np.ndarray, tuple]],
                  replace: bool = False) -> None:
        """A scene update of polylines in the map frame: (entity id, (n, 2) points (m),
        (r, g, b, a) colour 0..1); an entity with fewer than 2 points is emptied;
        ``replace`` deletes everything drawn on the topic before."""
        if name not in self.ch:
            return
        entities = []
        for eid, pts, rgba in lines:
            pts = np.asarray(pts, float).reshape(-1, 2)
            prims = [] if len(pts) < 2 else [LinePrimitive(
                type=LinePrimitiveLineType.LineStrip, pose=pose(0, 0, 0), thickness=0.03,
                scale_invariant=False,
                points=[Point3(x=float(x), y=float(y), z=0.02) for x, y in pts],
                color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))]
            entities.append(SceneEntity(timestamp=stamp(t_ns), frame_id="map", id=eid,
                                        frame_locked=False, lines=prims))
        # what the last update drew goes first (a push line of a plan since replaced)
        clear = [SceneEntityDeletion(timestamp=stamp(t_ns), type=SceneEntityDeletionType.All,
                                     id="")] if replace else []
        self.log(name, SceneUpdate(deletions=clear, entities=entities), t_ns)

    def log_image(self, name: str, t_ns: int, data: bytes, fmt: str = "jpeg",
                  frame_id: str = "camera") -> None:
        self.log(name, CompressedImage(timestamp=stamp(t_ns), frame_id=frame_id, data=data,
                                       format=fmt), t_ns)

    def log_text(self, t_ns: int, text: str, level: str = "info") -> None:
        lv = {"debug": LogLevel.Debug, "info": LogLevel.Info, "warning": LogLevel.Warning,
              "error": LogLevel.Error}[level]
        self.log("log", Log(timestamp=stamp(t_ns), level=lv, message=text, name="robot-app",
                            file="", line=0), t_ns)

    def log_json(self, name: str, t_ns: int, doc: dict) -> None:
        if name in self.ch:
            self.ch[name].log(json.dumps(_finite(doc), default=float, allow_nan=False)
                              .encode(), log_time=int(t_ns))
