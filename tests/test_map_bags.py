"""``robot-app map-log`` on ROS bags written here with rosbags' own writers: the simulator
drives a room twice round (a box in the middle, a stub of wall at one side) with noisy
odometry, and its scans and odometry go into a ROS 1 bag (Odometry, the laser's offset in
/tf_static), a ROS 2 sqlite3 bag (Odometry, no tf: the laser at the origin) and a ROS 2
mcap bag (/tf odom -> base_footprint, /tf_static base_footprint -> base_link -> laser with
an offset and a yaw). The maps' walls must lie where the scene's are; bad bags must be
errors that name the bag, the topic and the rule."""

from __future__ import annotations

import csv
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from drivers.fakes import URG_ANGLES
from drivers.interfaces import Pose2D, wrap_angle
from robot_app.cli import main
from robot_app.mapping.bags import BagError, laser_beams, read_bag, read_bag_log
from robot_app.mapping.logs import LogError
from robot_app.mapping.scan_match import between, compose, transform
from robot_app.planning.grid import CellState
from robot_app.planning.mapio import load_map
from sim.sim_drivers import BaseNoise, SimBase, SimLaser
from sim.sim_scene import load_sim_scene
from sim.world import World
from tests.sensor_helpers import foam

SCENE = """\
walls = [
  [0.0, 0.0, 5.0, 0.0], [5.0, 0.0, 5.0, 3.6], [5.0, 3.6, 0.0, 3.6], [0.0, 3.6, 0.0, 0.0],
  [2.0, 1.5, 3.0, 1.5], [3.0, 1.5, 3.0, 2.1], [3.0, 2.1, 2.0, 2.1], [2.0, 2.1, 2.0, 1.5],
  [0.0, 2.6, 0.6, 2.6],
]
[robot]
start = [0.9, 0.8, 0.0]
"""
CORNERS = [(4.1, 0.8), (4.1, 2.8), (0.9, 2.8), (0.9, 0.8)]
MOUNT_X = 0.12                  # the laser ahead of base_link (m)
MOUNT_YAW = 0.3                 # and turned left (rad) in the mcap bag
EPOCH = 1.7e9                   # header stamps are wall-clock times (s)
RECORD_LAG_NS = 4_000_000       # the bag records a message this long after its stamp
TF_EVERY = 3                    # the mcap bag's tf: every third odometry sample
R1 = get_typestore(Stores.ROS1_NOETIC)
R2 = get_typestore(Stores.ROS2_HUMBLE)
# rosbags' Noetic store leaves out tf2_msgs; its one message, as ROS 1 defines it
R1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                               "tf2_msgs/msg/TFMessage"))


@dataclass
class Run:
    walls: list[tuple[float, float, float, float]]
    scan_t: np.ndarray                  # scan stamps (s, EPOCH on)
    truth: list[Pose2D]                 # the robot's true pose at each scan
    ranges: dict[float, np.ndarray]     # by the laser's mount (m): (scans, beams), inf none
    odom_t: np.ndarray                  # the base's feedback stamps (s)
    odom: list[Pose2D]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Run:
    """Two laps round the box at up to 0.6 m/s; scans at 5 Hz (every other of the
    simulated laser's), odometry at 50 Hz."""
    path = tmp_path_factory.mktemp("scene") / "room.toml"
    path.write_text(SCENE)
    scene = load_sim_scene(path)
    w = World(foam(), scene.objects, scene.walls, start=scene.start, drops=scene.drops)
    base = SimBase(w, BaseNoise(scale=0.03, per_m=0.01, per_rad=0.02), seed=3)
    lasers = {0.0: SimLaser(w, mount_x_m=0.0, seed=1), MOUNT_X: SimLaser(w, MOUNT_X, seed=2)}
    for dev in (base, *lasers.values()):
        dev.open()
    scan_t, truth, odom_t, odom = [], [], [], []
    ranges: dict[float, list[np.ndarray]] = {k: [] for k in lasers}

    def record(world: World) -> None:
        # after the drivers' own hooks: what they sampled at this very step
        fb, scan = base.latest(), lasers[0.0].latest()
        if fb.t_s == world.t:
            odom_t.append(EPOCH + fb.t_s)
            odom.append(fb.odometry)
        if scan.t_s == world.t and (not scan_t or EPOCH + scan.t_s > scan_t[-1] + 0.15):
            scan_t.append(EPOCH + scan.t_s)
            truth.append(world.robot_pose)
            for k, las in lasers.items():
                # the simulated laser reads no return as NaN; a ROS driver writes inf
                ranges[k].append(np.nan_to_num(las.latest().ranges_m, nan=np.inf))

    record(w)
    w.add_step_hook(record)
    for gx, gy in CORNERS * 2 + CORNERS[:1]:
        while math.hypot(gx - w.robot_pose.x, gy - w.robot_pose.y) > 0.06:
            r = w.robot_pose
            err = wrap_angle(math.atan2(gy - r.y, gx - r.x) - r.theta)
            d = math.hypot(gx - r.x, gy - r.y)
            v = min(0.6, 1.5 * d) * max(0.0, math.cos(err)) ** 4
            base.drive(v, float(np.clip(3.0 * err, -2.5, 2.5)))
            w.run(0.02)
    return Run(scene.walls, np.array(scan_t), truth, {k: np.array(v) for k, v in ranges.items()},
               np.array(odom_t), odom)


# -- writing bags

def _time(ts, t: float):
    sec = math.floor(t)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)))


def _header(ts, t: float, frame: str):
    hdr = ts.types["std_msgs/msg/Header"]
    extra = {"seq": 0} if "seq" in hdr.__dataclass_fields__ else {}
    return hdr(stamp=_time(ts, t), frame_id=frame, **extra)


def _quat(ts, yaw: float = 0.0, roll: float = 0.0):
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    return ts.types["geometry_msgs/msg/Quaternion"](x=sr * cy, y=sr * sy, z=cr * sy, w=cr * cy)


def scan_msg(ts, t: float, ranges, frame: str = "laser", angle_min: float = URG_ANGLES[0],
             increment: float = URG_ANGLES[1] - URG_ANGLES[0], range_max: float = 5.6):
    r = np.asarray(ranges, np.float32)
    return ts.types["sensor_msgs/msg/LaserScan"](
        header=_header(ts, t, frame), angle_min=angle_min,
        angle_max=angle_min + increment * (len(r) - 1), angle_increment=increment,
        time_increment=0.0, scan_time=0.1, range_min=0.02, range_max=range_max, ranges=r,
        intensities=np.array([], np.float32))


def odom_msg(ts, t: float, p: Pose2D, child: str = "base_link"):
    T = ts.types
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p.x, y=p.y, z=0.0),
                                       orientation=_quat(ts, p.theta))
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    twist = T["geometry_msgs/msg/Twist"](linear=zero, angular=zero)
    return T["nav_msgs/msg/Odometry"](
        header=_header(ts, t, "odom"), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def tf_msg(ts, links):
    """A TFMessage of (t s, parent, child, x, y, z, yaw rad[, roll rad]) links."""
    T = ts.types
    out = []
    for t, parent, child, x, y, z, yaw, *roll in links:
        tr = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
            rotation=_quat(ts, yaw, *roll))
        out.append(T["geometry_msgs/msg/TransformStamped"](
            header=_header(ts, t, parent), child_frame_id=child, transform=tr))
    return T["tf2_msgs/msg/TFMessage"](transforms=out)


def write_bag(path: Path, streams: dict[str, tuple[str, list]], ros: int = 2,
              storage: StoragePlugin = StoragePlugin.SQLITE3) -> Path:
    """``streams``: topic -> (message type, [(stamp s, message)]), written in time order."""
    ts = R1 if ros == 1 else R2
    writer = Writer1(path) if ros == 1 else Writer2(path, version=9, storage_plugin=storage)
    with writer as w:
        conns = {topic: w.add_connection(topic, typ, typestore=ts)
                 for topic, (typ, _) in streams.items()}
        items = sorted((int(round(t * 1e9)) + RECORD_LAG_NS, topic, msg)
                       for topic, (_, msgs) in streams.items() for t, msg in msgs)
        ser = ts.serialize_ros1 if ros == 1 else ts.serialize_cdr
        for t_ns, topic, msg in items:
            w.write(conns[topic], t_ns, ser(msg, streams[topic][0]))
    return path


SCAN = "sensor_msgs/msg/LaserScan"
ODOM = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"


def scan_stream(ts, run: Run, mount: float, yaw: float = 0.0, frame: str = "laser"):
    # a laser turned left by ``yaw`` sees the robot's beam at angle a at a - yaw
    return SCAN, [(t, scan_msg(ts, t, r, frame, angle_min=URG_ANGLES[0] - yaw))
                  for t, r in zip(run.scan_t, run.ranges[mount], strict=True)]


def odom_stream(ts, run: Run, every: int = 1):
    return ODOM, [(t, odom_msg(ts, t, p))
                  for t, p in zip(run.odom_t[::every], run.odom[::every], strict=True)]


@pytest.fixture(scope="module")
def bags(run, tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bags")
    t0 = float(run.odom_t[0])
    out = {}
    out["ros1"] = write_bag(d / "run.bag", {
        "/scan": scan_stream(R1, run, MOUNT_X, frame="base_laser"),
        "/odom": odom_stream(R1, run),
        "/tf_static": (TF, [(t0, tf_msg(R1, [(t0, "/base_link", "/base_laser", MOUNT_X, 0.0,
                                               0.3, 0.0)]))]),
    }, ros=1)
    out["sqlite3"] = write_bag(d / "run_sqlite3", {
        "/scan": scan_stream(R2, run, 0.0),
        "/wheel/odom": odom_stream(R2, run),
    })
    # odometry by tf at 17 Hz: most scans fall between two of its samples
    tf = [(t, tf_msg(R2, [(t, "odom", "base_footprint", p.x, p.y, 0.0, p.theta)]))
          for t, p in zip(run.odom_t[::TF_EVERY], run.odom[::TF_EVERY], strict=True)]
    static = tf_msg(R2, [(t0, "base_footprint", "base_link", 0.0, 0.0, 0.05, 0.0),
                         (t0, "base_link", "laser", MOUNT_X, 0.0, 0.25, MOUNT_YAW)])
    out["mcap"] = write_bag(d / "run_mcap", {
        "/scan": scan_stream(R2, run, MOUNT_X, yaw=MOUNT_YAW),
        "/tf": (TF, tf),
        "/tf_static": (TF, [(t0, static)]),
    }, storage=StoragePlugin.MCAP)
    out["bare_mcap"] = d / "run.mcap"
    shutil.copy(next(out["mcap"].glob("*.mcap")), out["bare_mcap"])
    return out


# -- what a map is checked against

def segment_distance(pts: np.ndarray, walls) -> np.ndarray:
    """Distance (m) from each point (N, 2) to the nearest wall segment."""
    w = np.asarray(walls, float)
    a, b = w[None, :, :2], w[None, :, 2:]
    d = b - a
    u = np.clip(np.sum((pts[:, None] - a) * d, axis=2) / np.sum(d * d, axis=2), 0, 1)
    return np.hypot(*np.moveaxis(pts[:, None] - a - u[..., None] * d, 2, 0)).min(axis=1)


def map_fit(out: Path, run: Run) -> tuple[float, float, float]:
    """(the share of occupied cells within 5 cm and a cell of a wall, the share of the
    walls' length with an occupied cell that near, the trajectory's worst error in m),
    the map taken into the scene by the first scan's true pose."""
    with open(out / "trajectory.csv") as fh:
        rows = np.array(list(csv.reader(fh))[1:], float)
    first = int(np.argmin(np.abs(run.scan_t - rows[0, 0])))
    align = compose(run.truth[first], between(Pose2D(*rows[0, 1:4]), Pose2D()))
    grid = load_map(out / "map.yaml")
    tol = 0.05 + grid.resolution
    rr, cc = np.nonzero(grid.state == CellState.OCCUPIED)
    occ = transform(np.stack(grid.cell_to_world(rr, cc), axis=1), align)
    near = float(np.mean(segment_distance(occ, run.walls) <= tol))
    covered = total = 0.0
    for x0, y0, x1, y1 in run.walls:
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.02))
        pts = np.stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)], axis=1)
        dist = np.hypot(pts[:, None, 0] - occ[None, :, 0], pts[:, None, 1] - occ[None, :, 1])
        covered += float(np.sum(dist.min(axis=1) <= tol)) / n * math.hypot(x1 - x0, y1 - y0)
        total += math.hypot(x1 - x0, y1 - y0)
    idx = [int(np.argmin(np.abs(run.scan_t - t))) for t in rows[:, 0]]
    est = transform(rows[:, 1:3], align)
    err = np.hypot(est[:, 0] - [run.truth[i].x for i in idx],
                   est[:, 1] - [run.truth[i].y for i in idx])
    return near, covered / total, float(err.max())


# -- the bags mapped end to end

@pytest.mark.parametrize("kind,args,source", [
    ("ros1", [], "odometry odom -> base_link from /odom; laser 'base_laser' 0.120 m ahead, "
                 "yaw 0.0 deg (/tf_static)"),
    ("sqlite3", ["--format", "bag"], "odometry odom -> base_link from /wheel/odom; laser "
                                     "'laser': no transform from base_link"),
    ("mcap", ["--scan-topic", "/scan", "--odom-topic", "/tf"],
     "odometry odom -> base_footprint from /tf; laser 'laser' 0.120 m ahead, yaw 17.2 deg "
     "(/tf_static)"),
], ids=["ros1", "sqlite3", "mcap"])
def test_map_log_maps_a_bag_whose_walls_lie_where_the_scenes_are(bags, run, tmp_path, capsys,
                                                                  kind, args, source):
    out = tmp_path / "out"
    assert main(["map-log", str(bags[kind]), "--out", str(out), *args]) == 0
    cap = capsys.readouterr()
    n = len(run.scan_t)
    assert f"map-log: {n} scans from /scan, " in cap.err and source in cap.err
    assert f"{n} scans" in cap.out and "accepted" in cap.out
    near, covered, worst = map_fit(out, run)
    # walls 2 cm thick: their faces lie 1 cm off the segments
    assert near > 0.99, f"{kind}: {near:.3f} of the occupied cells lie near a wall"
    assert covered > 0.9, f"{kind}: {covered:.3f} of the walls' length mapped"
    assert worst < 0.06


def test_the_simulated_odometry_is_far_off_the_truth(run):
    # else the maps above would say nothing of the matching
    start = Pose2D(0.9, 0.8, 0.0)                     # the odometry's origin in the scene
    odo = [compose(start, run.odom[int(np.argmin(np.abs(run.odom_t - t)))])
           for t in run.scan_t]
    drift = max(math.hypot(o.x - a.x, o.y - a.y) for a, o in zip(run.truth, odo, strict=True))
    assert drift > 0.15 and 150 <= len(run.scan_t) <= 300


# -- what the reader makes of each bag

@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap", "bare_mcap"])
def test_the_reader_gives_the_scans_the_odometry_at_their_stamps_and_the_mount(bags, run,
                                                                              kind):
    bag = read_bag_log(bags[kind])
    assert bag.dropped == 0 and len(bag.scans) == len(run.scan_t)
    mount = 0.0 if kind == "sqlite3" else MOUNT_X
    every = TF_EVERY if "mcap" in kind else 1
    odom_t = run.odom_t[::every]
    ref = np.array([[p.x, p.y, p.theta] for p in run.odom[::every]])
    ref[:, 2] = np.unwrap(ref[:, 2])
    t_ref = np.maximum(run.scan_t, odom_t[0])            # the first scan holds the first pose
    want = np.stack([np.interp(t_ref, odom_t, ref[:, k]) for k in range(3)], axis=1)
    got = np.array([[s.odometry.x, s.odometry.y, s.odometry.theta] for s in bag.scans])
    assert np.allclose([s.t_s for s in bag.scans], run.scan_t, atol=1e-6, rtol=0)
    assert np.abs(got[:, :2] - want[:, :2]).max() < 1e-6
    assert np.abs(wrap_angle(got[:, 2] - want[:, 2])).max() < 1e-6
    if every > 1:       # most scans fall between two tf samples
        assert np.mean(np.min(np.abs(run.scan_t[:, None] - odom_t[None]), axis=1) > 1e-3) > 0.4
    sim = run.ranges[mount]
    for s, r in zip(bag.scans[::25], sim[::25], strict=False):
        assert s.laser_offset_m == pytest.approx(mount) and s.max_range_m == pytest.approx(5.6)
        assert np.allclose(s.angles_rad, URG_ANGLES, atol=1e-5, rtol=0)    # the yaw undone
        hit = np.isfinite(r) & (r < 5.6)
        assert np.array_equal(np.isfinite(s.ranges_m), hit)
        assert np.allclose(s.ranges_m[hit], r[hit], atol=1e-5)


def test_a_bare_mcap_file_reads_as_its_bag_folder(bags):
    a, b = read_bag(bags["mcap"] / "metadata.yaml"), read_bag(bags["bare_mcap"])
    assert [s.odometry for s in a] == [s.odometry for s in b]
    assert all(np.array_equal(x.ranges_m, y.ranges_m, equal_nan=True)
               for x, y in zip(a, b, strict=True))


def tiny_scan(ts, t: float, ranges=(1.0, 2.0, 3.0), frame: str = "laser", **kw):
    return scan_msg(ts, t, ranges, frame, angle_min=-0.5, increment=0.5, **kw)


def test_odometry_interpolated_at_the_stamp_scans_outside_it_dropped(tmp_path):
    odo = [(10.0, Pose2D(0.0, 0.0, 3.0)), (11.0, Pose2D(1.0, 2.0, -3.0)),
           (20.0, Pose2D(2.0, 2.0, -3.0))]
    zero = tiny_scan(R2, 0.0)                    # a driver that leaves the stamp unset
    p = write_bag(tmp_path / "b", {
        "/scan": (SCAN, [(9.0, tiny_scan(R2, 9.0)), (10.5, tiny_scan(R2, 10.5)),
                         (10.75, zero), (15.0, tiny_scan(R2, 15.0)),
                         (20.05, tiny_scan(R2, 20.05)), (21.0, tiny_scan(R2, 21.0))]),
        "/odom": (ODOM, [(t, odom_msg(R2, t, q)) for t, q in odo]),
    })
    bag = read_bag_log(p)
    # 9 s is before the odometry, 15 s in a 9 s gap of it, 21 s long after it
    assert [s.t_s for s in bag.scans] == pytest.approx([10.5, 10.754, 20.05]) and \
        bag.dropped == 3
    mid = bag.scans[0].odometry
    assert (mid.x, mid.y) == pytest.approx((0.5, 1.0))
    assert abs(wrap_angle(mid.theta - math.pi)) < 1e-9       # across +-pi, not through 0
    assert bag.scans[1].odometry.x == pytest.approx(0.754)
    assert bag.scans[2].odometry == Pose2D(2.0, 2.0, pytest.approx(-3.0))    # held 50 ms


def test_a_mount_found_on_tf_only_is_taken_from_its_first_transform(tmp_path):
    streams = _scan_odom()
    streams["/tf"] = (TF, [(1.0 + i, tf_msg(R2, [(1.0, "base_link", "laser", 0.2 + i, 0.0, 0.1,
                                                  0.0)])) for i in range(2)])
    bag = read_bag_log(write_bag(tmp_path / "b", streams))
    assert bag.mounts["laser"].source == "/tf" and bag.scans[0].laser_offset_m == \
        pytest.approx(0.2)


def test_ranges_that_are_not_returns_read_as_nan_as_in_the_carmen_reader():
    r = [np.nan, np.inf, -np.inf, 0.01, 5.6, 7.0, 2.0, 0.02]
    out, angles, offset = laser_beams(np.array(r), np.zeros(8), 0.02, 5.6, np.eye(4))
    assert np.isnan(out[:6]).all() and list(out[6:]) == [2.0, 0.02] and offset == 0.0


def _mount(x=0.0, y=0.0, yaw=0.0, roll=0.0) -> np.ndarray:
    """The laser's frame in base_link, 0.2 m up: turned by ``yaw`` after ``roll``."""
    cy, sy, cr, sr = math.cos(yaw), math.sin(yaw), math.cos(roll), math.sin(roll)
    m = np.eye(4)
    m[:3, :3] = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array(
        [[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    m[:3, 3] = (x, y, 0.2)
    return m


def test_an_upside_down_or_sideways_laser_keeps_its_returns_where_they_are():
    a = np.linspace(-2.0, 2.0, 9)
    r = np.linspace(1.0, 3.0, 9)
    _, flipped, _ = laser_beams(r, a, 0.02, 5.6, _mount(0.1, roll=math.pi))
    assert np.allclose(flipped, -a)
    m = _mount(0.1, 0.05, yaw=0.4)
    out, ang, off = laser_beams(r, a, 0.02, 5.6, m)
    truth = np.stack([0.1 + r * np.cos(a + 0.4), 0.05 + r * np.sin(a + 0.4)], axis=1)
    seen = np.stack([off + out * np.cos(ang), out * np.sin(ang)], axis=1)
    assert off == pytest.approx(0.1) and np.allclose(seen, truth)


# -- bad bags

def _scan_odom(ts=R2, scan_topics=("/scan",), odom_topics=("/odom",), tf=None):
    streams = {t: (SCAN, [(1.0 + 0.1 * i, tiny_scan(ts, 1.0 + 0.1 * i)) for i in range(3)])
               for t in scan_topics}
    streams |= {t: (ODOM, [(1.0 + 0.1 * i, odom_msg(ts, 1.0 + 0.1 * i, Pose2D()))
                           for i in range(3)]) for t in odom_topics}
    if tf is not None:
        streams["/tf"] = (TF, [(1.0, tf_msg(ts, tf))])
    return streams


BAD = {
    "no scan topic": (_scan_odom(scan_topics=()), {},
                      r"b: no sensor_msgs/msg/LaserScan topic; the bag has /odom "
                      r"\(nav_msgs/msg/Odometry\)"),
    "two scan topics": (_scan_odom(scan_topics=("/front/scan", "/rear/scan")), {},
                        r"several sensor_msgs/msg/LaserScan topics \(/front/scan, /rear/scan\)"
                        r": choose one with --scan-topic"),
    "two odometry topics": (_scan_odom(odom_topics=("/odom", "/odometry/filtered")), {},
                            r"several nav_msgs/msg/Odometry topics \(/odom, /odometry/filtered"
                            r"\): choose one with --odom-topic"),
    "no odometry": (_scan_odom(odom_topics=()), {},
                    r"no odometry: no nav_msgs/msg/Odometry topic and no /tf topic; the bag "
                    r"has /scan \(sensor_msgs/msg/LaserScan\)"),
    "tf without odom": (_scan_odom(odom_topics=(), tf=[(1.0, "map", "odom", 0, 0, 0, 0)]), {},
                        r"no odometry: no nav_msgs/msg/Odometry topic, and topic /tf holds no "
                        r"odom -> base_link \(or base_footprint\) transform \(it holds map -> "
                        r"odom\)"),
    "tf given without odom": ({**_scan_odom(), "/tf": (TF, [(1.0, tf_msg(R2, [
        (1.0, "odom", "wheels", 0, 0, 0, 0)]))])}, {"odom_topic": "/tf"},
        r"no odometry: topic /tf holds no odom -> base_link \(or base_footprint\) transform "
        r"\(it holds odom -> wheels\)"),
    "scan topic of another type": (_scan_odom(), {"scan_topic": "/odom"},
                                   r"--scan-topic /odom: the topic holds nav_msgs/msg/Odometry, "
                                   r"not sensor_msgs/msg/LaserScan"),
    "odom topic of another type": (_scan_odom(), {"odom_topic": "/scan"},
                                   r"--odom-topic /scan: the topic holds sensor_msgs/msg/"
                                   r"LaserScan; it takes a nav_msgs/msg/Odometry topic, or a "
                                   r"tf2_msgs/msg/TFMessage topic such as /tf"),
    "no such scan topic": (_scan_odom(), {"scan_topic": "/laser"},
                           r"--scan-topic /laser: no such topic; the bag has /odom "
                           r"\(nav_msgs/msg/Odometry\), /scan \(sensor_msgs/msg/LaserScan\)"),
    "no tf topic": (_scan_odom(), {"odom_topic": "/tf"}, r"--odom-topic /tf: no such topic"),
    "other clocks": ({**_scan_odom(odom_topics=()),
                      "/odom": (ODOM, [(500.0 + i, odom_msg(R2, 500.0 + i, Pose2D()))
                                       for i in range(3)])}, {},
                     r"no scan on /scan falls within the odometry on /odom \(scans 1.000 .. "
                     r"1.200 s, odometry 500.000 .. 502.000 s\): stamped by different clocks"),
    "bad range_max": ({**_scan_odom(scan_topics=()),
                       "/scan": (SCAN, [(1.0, tiny_scan(R2, 1.0, range_max=math.inf))])}, {},
                      r"topic /scan: the scan stamped 1.000 s: range_min 0.02, range_max inf: "
                      r"must be finite"),
    "tilted laser": ({**_scan_odom(), "/tf_static": (TF, [(1.0, tf_msg(R2, [
        (1.0, "base_link", "laser", 0.1, 0, 0.2, 0.0, math.radians(45))]))])}, {},
        r"topic /scan: the laser frame 'laser' is tilted 45 deg from level"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_bag_is_an_error_naming_the_bag_topic_and_rule(tmp_path, name):
    streams, kw, message = BAD[name]
    p = write_bag(tmp_path / "b", streams)
    with pytest.raises(BagError, match=message):
        read_bag(p, **kw)


def test_a_named_topic_chooses_among_several(tmp_path):
    p = write_bag(tmp_path / "b", _scan_odom(scan_topics=("/front/scan", "/rear/scan"),
                                             odom_topics=("/odom", "/odom2")))
    bag = read_bag_log(p, scan_topic="/rear/scan", odom_topic="odom2")     # ROS 1 style name
    assert (bag.scan_topic, bag.odom_topic, len(bag.scans)) == ("/rear/scan", "/odom2", 3)


@pytest.mark.parametrize("kind,path,cut", [
    ("ros1", "", 0.5), ("mcap", "run_mcap.mcap", 0.7), ("sqlite3", "run_sqlite3.db3", 0.4),
])
def test_a_truncated_bag_is_named(bags, tmp_path, kind, path, cut):
    src = bags[kind]
    dst = tmp_path / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    f = dst / path if path else dst
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * cut)])
    with pytest.raises(LogError, match=rf"{dst.name}: cannot read the bag \(.+\): truncated "
                                       r"or corrupt\?"):
        read_bag(dst)


def test_garbled_bytes_in_a_bag_are_named(bags, tmp_path):
    dst = tmp_path / "run.bag"
    data = bytearray(bags["ros1"].read_bytes())
    data[:64] = bytes(b ^ 0x5A for b in data[:64])           # the version line and header
    dst.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"run.bag: cannot read the bag"):
        read_bag(dst)


def test_map_log_reports_a_bad_bag_without_a_traceback(tmp_path, capsys):
    p = write_bag(tmp_path / "two", _scan_odom(scan_topics=("/a/scan", "/b/scan")))
    out = tmp_path / "out"
    assert main(["map-log", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("robot-app: error: ") and "Traceback" not in err
    assert f"{p}: several sensor_msgs/msg/LaserScan topics (/a/scan, /b/scan)" in err
    assert not out.exists()


@pytest.mark.parametrize("setup,args,message", [
    ("folder", [], "a folder without metadata.yaml: not a ROS 2 bag"),
    ("text", ["--format", "bag"], "not a ROS bag by its name: a ROS 1 bag ends in .bag"),
    ("text", [], "give --format (bag, carmen, rover): only a ROS bag"),
    ("text", ["--format", "carmen", "--scan-topic", "/scan"],
     "--scan-topic: for ROS bags (--format bag), not --format carmen"),
    ("missing", [], "none.bag: no such log file"),
])
def test_map_log_argument_errors(tmp_path, capsys, setup, args, message):
    target = {"folder": tmp_path / "bagdir", "text": tmp_path / "run.log",
              "missing": tmp_path / "none.bag"}[setup]
    if setup == "folder":
        target.mkdir()
    elif setup == "text":
        target.write_text("FLASER 2 1.0 2.0 0 0 0 0 0 0 7.5 host 7.5\n")
    assert main(["map-log", str(target), "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("robot-app: error: ") and message in err
