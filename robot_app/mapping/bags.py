"""ROS bags as laser logs, read with ``rosbags``: ROS 1 ``.bag`` files and ROS 2 bags (a
folder with ``metadata.yaml`` and sqlite3 or mcap storage, or a bare ``.mcap`` / ``.db3``
file).

- Scans: a ``sensor_msgs/msg/LaserScan`` topic (ROS 1: ``sensor_msgs/LaserScan``), the
  bag's only one unless named. Each scan is timed by its header stamp (s); ranges that are
  NaN, infinite, below ``range_min`` or at or beyond ``range_max`` read as no return (NaN),
  as the CARMEN reader reads its zero and out-of-range beams.
- Odometry: a ``nav_msgs/msg/Odometry`` topic, else the odom -> base_link (or
  base_footprint) transform on ``/tf`` (``tf2_msgs/msg/TFMessage``). Each scan takes the
  odometry interpolated at its stamp; a scan with no odometry around it is dropped.
- The laser's mounting: the transform from the robot's base frame to the scan's
  ``header.frame_id`` through ``/tf_static`` (else the first ``/tf`` transform of each
  link), projected on the floor: its offset ahead (m) becomes ``laser_offset_m``, its yaw
  (and an upside-down mounting) turns the beam angles. No transform: the laser sits at the
  robot's origin.

Errors name the bag, the topic and the rule.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drivers.interfaces import Pose2D, wrap_angle
from robot_app.mapping.logs import MAX_POSITION_M, LogError, LogScan

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")    # tf/tfMessage: ROS 1 before tf2
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
ODOM_FRAME = "odom"
BASE_FRAMES = ("base_link", "base_footprint")
BAG_SUFFIXES = (".bag", ".mcap", ".db3")

#: a scan between two odometry samples further apart than this (s) is dropped: that is a
#: gap in the recording, not motion to interpolate over
MAX_ODOM_GAP_S = 1.0
#: how far past the first or last odometry sample a scan may lie and still take that
#: pose (s): a laser and a base started together are stamped a few ms apart
ODOM_HOLD_S = 0.1
#: the most the laser's scan plane may tilt from the floor's (rad): a scan tilted further
#: sees the floor or the ceiling, not the walls
MAX_TILT_RAD = math.radians(20)
#: a sideways mounting smaller than this (m) is taken as on the robot's axis
SIDEWAYS_M = 1e-3


class BagError(LogError):
    """A ROS bag cannot be read as a laser log."""


@dataclass(frozen=True, eq=False)
class Mount:
    """The laser's frame in the robot's base frame: a 4x4 homogeneous transform (m), and
    where it came from (``None``: no transform links them, the laser taken at the origin)."""

    matrix: np.ndarray
    source: str | None

    @property
    def x_m(self) -> float:
        return float(self.matrix[0, 3])

    @property
    def y_m(self) -> float:
        return float(self.matrix[1, 3])

    @property
    def yaw_rad(self) -> float:
        return math.atan2(self.matrix[1, 0], self.matrix[0, 0])


@dataclass(frozen=True)
class BagLog:
    """What :func:`read_bag_log` found: the scans and where they came from."""

    scans: list[LogScan]
    scan_topic: str
    odom_topic: str
    odom_frames: tuple[str, str]          # the odometry's (parent, child) frames
    mounts: dict[str, Mount] = field(default_factory=dict)   # by the scans' frame_id
    dropped: int = 0                      # scans without odometry around them, or no beams


def is_bag(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a ROS bag by its form: a folder, or a .bag, .mcap or .db3."""
    p = Path(path)
    return p.is_dir() or p.suffix in BAG_SUFFIXES or p.name == "metadata.yaml"


def read_bag(path: str | os.PathLike[str], scan_topic: str | None = None,
             odom_topic: str | None = None) -> list[LogScan]:
    """The scans of a ROS bag with their odometry (see :func:`read_bag_log`)."""
    return read_bag_log(path, scan_topic, odom_topic).scans


def read_bag_log(path: str | os.PathLike[str], scan_topic: str | None = None,
                 odom_topic: str | None = None) -> BagLog:
    """Read a ROS 1 or ROS 2 bag as a laser log, scans in time order.

    ``scan_topic``: the LaserScan topic (default: the bag's only one). ``odom_topic``: an
    Odometry topic, or a TFMessage topic such as ``/tf`` for the odom -> base_link
    transform (default: the bag's only Odometry topic, else ``/tf``).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if p.name == "metadata.yaml":           # a ROS 2 bag named by its metadata file
        p = p.parent
    _check_path(p)
    # ROS 2 bags recorded before Iron carry no message definitions; these types are
    # the same in every distribution
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:        # rosbags raises many kinds on a damaged file
        raise BagError(f"{p}: cannot read the bag ({_why(exc)}): truncated or corrupt?") \
            from None
    try:
        topics = {name: _norm_type(info.msgtype) for name, info in reader.topics.items()}
        scan_t = _pick_scan_topic(p, topics, scan_topic)
        odom_t, use_tf = _pick_odom_topic(p, topics, odom_topic)
        tf_topics = {t for t, ty in topics.items() if ty in TF_TYPES
                     and t in (TF_TOPIC, TF_STATIC_TOPIC, odom_t)}
        wanted = {scan_t, odom_t} | tf_topics
        conns = [c for c in reader.connections if c.topic in wanted]
        raw = _collect(p, reader, conns, scan_t, odom_t, use_tf)
    finally:
        reader.close()
    return _assemble(p, raw, scan_t, odom_t, use_tf, chosen=odom_topic is not None)


# -- choosing the topics

def _check_path(p: Path) -> None:
    if not p.exists():
        raise BagError(f"{p}: no such log file")
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            raise BagError(f"{p}: a folder without metadata.yaml: not a ROS 2 bag")
    elif p.suffix not in BAG_SUFFIXES:
        raise BagError(f"{p}: not a ROS bag by its name: a ROS 1 bag ends in .bag, a ROS 2 "
                       f"bag is a folder with metadata.yaml or a .mcap or .db3 file")


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _norm_type(msgtype: str | None) -> str | None:
    """``pkg/msg/Name`` for ROS 1's ``pkg/Name`` as well (rosbags already converts most)."""
    if msgtype is None:
        return None
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def _listing(topics: dict[str, str | None]) -> str:
    if not topics:
        return "no topics"
    return ", ".join(f"{t} ({ty or 'several types'})" for t, ty in sorted(topics.items()))


def _resolve(topics: dict[str, str | None], given: str) -> str:
    """The bag's topic for ``given``; ROS 1 names are often written without the slash."""
    if given not in topics and "/" + given.lstrip("/") in topics:
        return "/" + given.lstrip("/")
    return given


def _pick_scan_topic(p: Path, topics: dict[str, str | None], given: str | None) -> str:
    if given is not None:
        t = _resolve(topics, given)
        if t not in topics:
            raise BagError(f"{p}: --scan-topic {given}: no such topic; the bag has "
                           f"{_listing(topics)}")
        if topics[t] != SCAN_TYPE:
            raise BagError(f"{p}: --scan-topic {t}: the topic holds "
                           f"{topics[t] or 'several types'}, not {SCAN_TYPE}")
        return t
    found = sorted(t for t, ty in topics.items() if ty == SCAN_TYPE)
    if not found:
        raise BagError(f"{p}: no {SCAN_TYPE} topic; the bag has {_listing(topics)}")
    if len(found) > 1:
        raise BagError(f"{p}: several {SCAN_TYPE} topics ({', '.join(found)}): choose one "
                       f"with --scan-topic")
    return found[0]


def _pick_odom_topic(p: Path, topics: dict[str, str | None],
                     given: str | None) -> tuple[str, bool]:
    """The odometry topic and whether it is a tf topic."""
    if given is not None:
        t = _resolve(topics, given)
        if t not in topics:
            raise BagError(f"{p}: --odom-topic {given}: no such topic; the bag has "
                           f"{_listing(topics)}")
        if topics[t] == ODOM_TYPE:
            return t, False
        if topics[t] in TF_TYPES:
            return t, True
        raise BagError(f"{p}: --odom-topic {t}: the topic holds {topics[t] or 'several types'}"
                       f"; it takes a {ODOM_TYPE} topic, or a {TF_TYPES[0]} topic such as "
                       f"/tf for the {ODOM_FRAME} -> base_link transform")
    found = sorted(t for t, ty in topics.items() if ty == ODOM_TYPE)
    if len(found) > 1:
        raise BagError(f"{p}: several {ODOM_TYPE} topics ({', '.join(found)}): choose one "
                       f"with --odom-topic (or --odom-topic /tf)")
    if found:
        return found[0], False
    if topics.get(TF_TOPIC) in TF_TYPES:
        return TF_TOPIC, True
    raise BagError(f"{p}: no odometry: no {ODOM_TYPE} topic and no {TF_TOPIC} topic; the bag "
                   f"has {_listing(topics)}")


# -- reading the messages

@dataclass
class _RawScan:
    t_s: float
    frame: str
    ranges: np.ndarray
    angles: np.ndarray
    range_min: float
    range_max: float


@dataclass
class _Raw:
    scans: list[_RawScan] = field(default_factory=list)
    odom: list[tuple[float, float, float, float]] = field(default_factory=list)
    odom_frames: tuple[str, str] | None = None
    # tf mode: the odom -> base samples by child frame, with their parent
    odom_tf: dict[str, tuple[str, list[tuple[float, float, float, float]]]] = field(
        default_factory=dict)
    tf_pairs: set[tuple[str, str]] = field(default_factory=set)     # for the error message
    static: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)   # child: link
    dynamic: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    empty: int = 0


def _messages(p: Path, reader: Any, conns: list) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, type, bag time ns, message); a damaged bag is an error naming it."""
    it = reader.messages(connections=conns)
    while True:
        try:
            con, t_ns, data = next(it)
        except StopIteration:
            return
        except Exception as exc:        # as at opening: whatever a damaged file provokes
            raise BagError(f"{p}: cannot read the bag ({_why(exc)}): truncated or corrupt?") \
                from None
        try:
            msg = reader.deserialize(data, con.msgtype)
        except Exception as exc:
            raise BagError(f"{p}: topic {con.topic}: a {con.msgtype} message at bag time "
                           f"{t_ns / 1e9:.3f} s cannot be decoded ({_why(exc)}): corrupt?") \
                from None
        yield con.topic, _norm_type(con.msgtype), t_ns, msg


def _stamp(header: Any, t_ns: int) -> float:
    """The header stamp (s); a zero stamp (a driver that leaves it unset) takes the time
    the bag recorded the message."""
    s = header.stamp.sec + header.stamp.nanosec * 1e-9
    return s if s != 0 else t_ns * 1e-9


def _frame(name: str) -> str:
    return name.lstrip("/")               # ROS 1 frames are often written "/base_link"


def _last(name: str) -> str:
    return name.rsplit("/", 1)[-1]        # "robot1/odom": a tf_prefix


def _yaw(q: Any) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _matrix(tr: Any) -> np.ndarray:
    """The 4x4 transform of a geometry_msgs/Transform (the child's pose in the parent)."""
    q, t = tr.rotation, tr.translation
    n = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) or 1.0
    x, y, z, w = q.x / n, q.y / n, q.z / n, q.w / n
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = (t.x, t.y, t.z)
    return m


def _collect(p: Path, reader: Any, conns: list, scan_t: str, odom_t: str,
             use_tf: bool) -> _Raw:
    raw = _Raw()
    for topic, msgtype, t_ns, msg in _messages(p, reader, conns):
        try:
            if topic == scan_t:
                _add_scan(p, raw, topic, t_ns, msg)
            elif topic == odom_t and not use_tf:
                pose = msg.pose.pose
                raw.odom.append((_stamp(msg.header, t_ns), pose.position.x, pose.position.y,
                                 _yaw(pose.orientation)))
                if raw.odom_frames is None:
                    raw.odom_frames = (_frame(msg.header.frame_id) or ODOM_FRAME,
                                       _frame(msg.child_frame_id) or BASE_FRAMES[0])
            if msgtype in TF_TYPES:
                _add_tf(raw, topic, t_ns, msg, odom=use_tf and topic == odom_t)
        except (AttributeError, TypeError) as exc:
            raise BagError(f"{p}: topic {topic}: a message at bag time {t_ns / 1e9:.3f} s "
                           f"lacks the fields of {msgtype} ({exc}): the bag's definition of "
                           f"the type is not the standard one") from None
    return raw


def _add_scan(p: Path, raw: _Raw, topic: str, t_ns: int, msg: Any) -> None:
    t = _stamp(msg.header, t_ns)
    r = np.asarray(msg.ranges, dtype=float)
    if r.size == 0:
        raw.empty += 1
        return
    a0, da = float(msg.angle_min), float(msg.angle_increment)
    rmin, rmax = float(msg.range_min), float(msg.range_max)
    where = f"{p}: topic {topic}: the scan stamped {t:.3f} s"
    if not (math.isfinite(a0) and math.isfinite(da)) or (r.size > 1 and da == 0):
        raise BagError(f"{where}: angle_min {a0:g}, angle_increment {da:g}: both must be "
                       f"finite, the increment not 0")
    if not (math.isfinite(rmax) and rmax > 0 and math.isfinite(rmin) and 0 <= rmin < rmax):
        raise BagError(f"{where}: range_min {rmin:g}, range_max {rmax:g}: must be finite, "
                       f"0 <= range_min < range_max (m)")
    raw.scans.append(_RawScan(t, _frame(msg.header.frame_id), r, a0 + da * np.arange(r.size),
                              rmin, rmax))


def _add_tf(raw: _Raw, topic: str, t_ns: int, msg: Any, odom: bool) -> None:
    static = topic == TF_STATIC_TOPIC
    for tr in msg.transforms:
        parent, child = _frame(tr.header.frame_id), _frame(tr.child_frame_id)
        if odom and _last(parent) == ODOM_FRAME and _last(child) in BASE_FRAMES:
            q, v = tr.transform.rotation, tr.transform.translation
            raw.odom_tf.setdefault(child, (parent, []))[1].append(
                (_stamp(tr.header, t_ns), v.x, v.y, _yaw(q)))
            continue
        if odom:
            raw.tf_pairs.add((parent, child))
        if static:
            raw.static[child] = (parent, _matrix(tr.transform))
        else:
            # a link published on /tf (a moving joint, or a bag from before tf_static):
            # its first transform stands for the mounting
            raw.dynamic.setdefault(child, (parent, _matrix(tr.transform)))


# -- odometry, mounting and the scans

def _odometry(p: Path, raw: _Raw, odom_t: str, use_tf: bool,
              chosen: bool) -> tuple[np.ndarray, str, str]:
    """The odometry samples (N, 4: t s, x m, y m, theta rad) in time order, and the
    (odom, base) frames; ``chosen``: the topic was named, not found."""
    if use_tf:
        child = next((c for base in BASE_FRAMES for c in raw.odom_tf if _last(c) == base),
                     None)
        if child is None:
            seen = ", ".join(f"{a} -> {b}" for a, b in sorted(raw.tf_pairs)[:12]) or "nothing"
            none = "" if chosen else f"no {ODOM_TYPE} topic, and "
            raise BagError(f"{p}: no odometry: {none}topic {odom_t} holds no {ODOM_FRAME} -> "
                           f"base_link (or base_footprint) transform (it holds {seen})")
        parent, samples = raw.odom_tf[child]
        frames = (parent, child)
    else:
        if not raw.odom:
            raise BagError(f"{p}: no odometry: topic {odom_t} holds no messages")
        samples, frames = raw.odom, raw.odom_frames
    arr = np.array(samples, dtype=float)
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        raise BagError(f"{p}: topic {odom_t}: the odometry stamped {arr[bad][0, 0]:.3f} s holds "
                       f"a non-finite number")
    far = np.abs(arr[:, 1:3]).max(axis=1) > MAX_POSITION_M
    if far.any():
        raise BagError(f"{p}: topic {odom_t}: the odometry stamped {arr[far][0, 0]:.3f} s lies "
                       f"beyond {MAX_POSITION_M:g} m of its origin")
    arr = arr[np.argsort(arr[:, 0], kind="stable")]
    arr = arr[np.concatenate([[True], np.diff(arr[:, 0]) > 0])]
    arr[:, 3] = np.unwrap(arr[:, 3])
    return arr, frames[0], frames[1]


def _interpolate(track: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses (N, 3) at times ``t`` and which of them the odometry covers."""
    ts = track[:, 0]
    pose = np.stack([np.interp(t, ts, track[:, k]) for k in (1, 2, 3)], axis=1)
    i = np.clip(np.searchsorted(ts, t), 1, max(1, len(ts) - 1))
    gap = ts[i] - ts[i - 1] if len(ts) > 1 else np.zeros_like(t)
    inside = (t >= ts[0] - ODOM_HOLD_S) & (t <= ts[-1] + ODOM_HOLD_S)
    within = (t <= ts[0]) | (t >= ts[-1]) | (gap <= MAX_ODOM_GAP_S)
    pose[:, 2] = wrap_angle(pose[:, 2])
    return pose, inside & within


def _mount(p: Path, topic: str, frame: str, base: str, raw: _Raw) -> Mount:
    """The laser ``frame`` in the ``base`` frame, walking up the tf tree from the laser."""
    if frame in ("", base):
        return Mount(np.eye(4), "the robot's base frame")
    # (frame, the laser in it, the topics of the links walked to reach it)
    chain: list[tuple[str, np.ndarray, frozenset[str]]] = [(frame, np.eye(4), frozenset())]
    while True:
        f, m, src = chain[-1]
        link, topic_of = raw.static.get(f), TF_STATIC_TOPIC
        if link is None:
            link, topic_of = raw.dynamic.get(f), TF_TOPIC
        if link is None or link[0] in {c for c, _, _ in chain}:
            break
        chain.append((link[0], link[1] @ m, src | {topic_of}))
    # base_link and base_footprint differ in height only (REP 120): either will do when
    # the odometry's own frame is not above the laser
    found = next((c for c in chain if c[0] == base), None) or \
        next((c for c in chain if _last(c[0]) in BASE_FRAMES), None)
    if found is None:
        return Mount(np.eye(4), None)
    m = found[1]
    tilt = math.acos(min(1.0, abs(m[2, 2])))
    if tilt > MAX_TILT_RAD:
        raise BagError(f"{p}: topic {topic}: the laser frame {frame!r} is tilted "
                       f"{math.degrees(tilt):.0f} deg from level in the tf tree: a scan for "
                       f"mapping lies within {math.degrees(MAX_TILT_RAD):.0f} deg of the floor")
    return Mount(m, " and ".join(sorted(found[2])))


def laser_beams(ranges_m: np.ndarray, angles_rad: np.ndarray, range_min_m: float,
                range_max_m: float, mount: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A scan in the laser's frame (m, rad) as the robot sees it: (ranges m, NaN for no
    return; angles rad in the base frame; the laser's offset ahead, m). Ranges outside
    [range_min, range_max) are no return. A laser mounted off the robot's axis has its
    returns re-measured from the point on the axis beside it (LogScan's beams start on
    the axis); a beam without a return keeps its direction."""
    r = np.asarray(ranges_m, dtype=float)
    with np.errstate(invalid="ignore"):
        r = np.where(np.isfinite(r) & (r >= range_min_m) & (r < range_max_m), r, np.nan)
    a = np.asarray(angles_rad, dtype=float)
    d = mount[:3, :3] @ np.stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    flat = np.hypot(d[0], d[1])             # a tilted beam reaches less far over the floor
    angles = np.arctan2(d[1], d[0])
    r = r * flat
    tx, ty = float(mount[0, 3]), float(mount[1, 3])
    if abs(ty) > SIDEWAYS_M:
        hx, hy = r * np.cos(angles), ty + r * np.sin(angles)
        hit = np.isfinite(r)
        angles = np.where(hit, np.arctan2(hy, hx), angles)
        r = np.where(hit, np.hypot(hx, hy), np.nan)
    return r, angles, tx


def _assemble(p: Path, raw: _Raw, scan_t: str, odom_t: str, use_tf: bool,
              chosen: bool) -> BagLog:
    if not raw.scans:
        raise BagError(f"{p}: topic {scan_t}: no scans with beams")
    track, odom_frame, base = _odometry(p, raw, odom_t, use_tf, chosen)
    scans = sorted(raw.scans, key=lambda s: s.t_s)
    t = np.array([s.t_s for s in scans])
    poses, ok = _interpolate(track, t)
    if not ok.any():
        raise BagError(f"{p}: no scan on {scan_t} falls within the odometry on {odom_t} (scans "
                       f"{t[0]:.3f} .. {t[-1]:.3f} s, odometry {track[0, 0]:.3f} .. "
                       f"{track[-1, 0]:.3f} s): stamped by different clocks?")
    mounts = {f: _mount(p, scan_t, f, base, raw) for f in sorted({s.frame for s in scans})}
    out = []
    for s, pose, keep in zip(scans, poses, ok, strict=True):
        if not keep:
            continue
        r, a, offset = laser_beams(s.ranges, s.angles, s.range_min, s.range_max,
                                   mounts[s.frame].matrix)
        out.append(LogScan(s.t_s, r, a, Pose2D(*(float(v) for v in pose)), offset, None,
                           s.range_max))
    return BagLog(out, scan_t, odom_t, (odom_frame, base), mounts,
                  len(scans) - len(out) + raw.empty)
