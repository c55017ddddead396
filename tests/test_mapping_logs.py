"""Laser logs and occupancy mapping from known poses: the ground the live mapping and the
scan matching stand on."""

import gzip
import math

import numpy as np
import pytest

from drivers.interfaces import Pose2D
from robot_app.mapping.logs import LogError, read_carmen, read_rover
from robot_app.mapping.occupancy import build_log_odds, hit_cells, map_entropy
from robot_app.planning.grid import CellState
from tests.conftest import shared_path


def occupied(g):
    return int((g.state == CellState.OCCUPIED).sum())


@pytest.fixture(scope="module")
def intel():
    return read_carmen(shared_path("logs", "intel-corrected.log.gz"))


def test_carmen_reader(intel):
    assert len(intel) == 910
    s = intel[0]
    assert len(s.ranges_m) == 180 and s.angles_rad[0] == pytest.approx(-math.pi / 2)
    assert s.angles_rad[90] == pytest.approx(0.0)
    assert np.nanmax(np.concatenate([x.ranges_m for x in intel])) < 40.0
    # the real log's clock steps back four times (by up to 0.9 s); else it runs forwards
    steps = np.diff([x.t_s for x in intel])
    assert (steps < 0).sum() <= 4 and steps.min() > -1.0
    assert intel[-1].t_s == pytest.approx(2691, abs=10)    # ODOM lines run a little longer


def test_rover_reader_dead_reckoning():
    rv = read_rover(shared_path("logs", "breezyslam_exp2.dat"))
    assert len(rv) == 641 and len(rv[0].ranges_m) == 682
    assert rv[-1].t_s - rv[0].t_s == pytest.approx(63.2, abs=0.5)
    path = sum(math.hypot(b.odometry.x - a.odometry.x, b.odometry.y - a.odometry.y)
               for a, b in zip(rv, rv[1:], strict=False))
    assert path == pytest.approx(44.5, rel=0.05)                   # README: about 44.5 m
    assert math.degrees(rv[-1].odometry.theta) == pytest.approx(79, abs=5)
    assert rv[0].laser_offset_m == 0.145
    # README: the 70 beams at each end are unreliable; they read as no return
    assert all(np.isnan(s.ranges_m[:70]).all() and np.isnan(s.ranges_m[-70:]).all() for s in rv)
    assert np.isfinite(rv[0].ranges_m[70:-70]).mean() > 0.3      # the rest is kept


def test_correct_poses_give_a_crisp_map(intel):
    sub = intel[::3]
    crisp, l_crisp = build_log_odds(sub, [s.logged_pose for s in sub], free_range_m=8.0)
    rng = np.random.default_rng(0)
    blurred_poses = [Pose2D(s.logged_pose.x + rng.normal(0, 0.05),
                            s.logged_pose.y + rng.normal(0, 0.05),
                            s.logged_pose.theta + rng.normal(0, math.radians(1.5)))
                     for s in sub]
    _, l_blur = build_log_odds(sub, blurred_poses, free_range_m=8.0)
    # the sharpness measure: cells hit by a beam end (a smeared map scatters its hits)
    assert hit_cells(crisp, sub, [s.logged_pose for s in sub]) < 0.8 * hit_cells(
        crisp, sub, blurred_poses)
    assert map_entropy(l_crisp) < map_entropy(l_blur)
    # walls are thin: most occupied cells have free space on some side
    occ = crisp.state == CellState.OCCUPIED
    inner = occ[1:-1, 1:-1] & occ[:-2, 1:-1] & occ[2:, 1:-1] & occ[1:-1, :-2] & occ[1:-1, 2:]
    assert inner.sum() < 0.25 * occ.sum()


@pytest.mark.parametrize("text,message", [
    ("FLASER 3 1 2\n", r"line 1: FLASER with 3 beams needs 14 fields, got 4"),
    ("ODOM 0 0 0\nFLASER x\n", r"line 2: FLASER beam count 'x' is not a number"),
    ("FLASER 1 2.0 0 0 0 0 0 zero 5 host 5\n", r"line 1: FLASER holds a field that is not a"),
    ("ODOM 0 0 0 0 0 0 1 h 1\n", r"no FLASER lines"),
])
def test_bad_carmen_logs(tmp_path, text, message):
    p = tmp_path / "bad.log"
    p.write_text(text)
    with pytest.raises(LogError, match=message):
        read_carmen(p)


def test_gz_and_missing_and_bad_rover(tmp_path):
    line = "FLASER 2 1.0 2.0 0 0 0 0 0 0 7.5 host 7.5\n"
    gz = tmp_path / "a.log.gz"
    with gzip.open(gz, "wt") as fh:
        fh.write(line)
    assert len(read_carmen(gz)) == 1
    with pytest.raises(LogError, match="no such log file"):
        read_carmen(tmp_path / "none.log")
    bad = tmp_path / "r.dat"
    bad.write_text("1 2 3\n")
    with pytest.raises(LogError, match=r"r.dat: line 1: a rover line needs 706 fields, got 3"):
        read_rover(bad)


def test_a_gzip_with_corrupt_deflate_data_is_named(tmp_path):
    data = gzip.compress(("FLASER 2 1.0 2.0 0 0 0 0 0 0 7.5 host 7.5\n" * 200).encode())
    bad = tmp_path / "bad.log.gz"
    bad.write_bytes(data[:20] + bytes(b ^ 0xFF for b in data[20:60]) + data[60:])
    with pytest.raises(LogError, match=r"bad.log.gz: (corrupt gzip data|cannot read)"):
        read_carmen(bad)


def _flaser(t: float, x: float = 0.0) -> str:
    return f"FLASER 2 1.0 2.0 {x} 0 0 {x} 0 0 {t} host {t}\n"


def test_a_log_whose_time_runs_backwards_or_whose_poses_run_off_is_named(tmp_path):
    jitter = tmp_path / "jitter.log"
    jitter.write_text(_flaser(10.0) + _flaser(9.2) + _flaser(10.1))    # real logs do this
    assert len(read_carmen(jitter)) == 3
    spliced = tmp_path / "spliced.log"
    spliced.write_text(_flaser(100.0) + _flaser(3.0))
    with pytest.raises(LogError, match=r"spliced.log: line 2: FLASER timestamp 3.000000 is "
                                       r"97 s before the previous scan's"):
        read_carmen(spliced)
    far = tmp_path / "far.log"
    far.write_text(_flaser(1.0) + _flaser(2.0, x=1e300))
    with pytest.raises(LogError, match=r"far.log: line 2: FLASER x = 1e\+300: must be within"):
        read_carmen(far)


def test_rover_ticks_that_run_the_robot_off_the_world_are_named(tmp_path):
    from robot_app.mapping.logs import ROVER_BEAMS
    beams = " ".join(["1000"] * ROVER_BEAMS)
    rest = " ".join(["0"] * 20)
    bad = tmp_path / "r.dat"
    bad.write_text(f"1000000 0 0 0 {rest} {beams}\n2000000 0 1e300 1e300 {rest} {beams}\n")
    with pytest.raises(LogError, match=r"r.dat: line 2: the wheel ticks \(1e\+300, 1e\+300\) "
                                       r"put the robot beyond"):
        read_rover(bad)
