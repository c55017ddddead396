"""Localisation on a known map, in the simulator in process: the office scene's walls and
objects rasterised into a 5 cm grid, the simulated base's odometry (its scale error and
noise) at 50 Hz and the simulated URG-04LX at 10 Hz, against the world's true pose."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from drivers.interfaces import LaserScan, Pose2D, between, compose, wrap_angle
from robot_app.cli_sim import build
from robot_app.config import load_config
from robot_app.errors import RobotAppError
from robot_app.mapping.localise import (
    Localiser,
    LocaliseResult,
    grid_from_segments,
    occupied_points,
)
from robot_app.planning.grid import CellState, OccupancyGrid
from sim.sim_scene import load_sim_scene

OFFICE = Path(__file__).resolve().parent.parent / "config" / "scenes" / "office.toml"
CONTROL_S = 0.02
V = 0.25                                   # m/s on the straights
TURN = (0.0, 0.5, (math.pi / 2) / 0.5)     # a quarter turn left on the spot
# a lap of the office's left room (the stool closes the passage) from the start at
# (1.0, 2.4) facing +x, clear of the PC tower and the paper bins: about 60 s
ROUTE = [(V, 0.0, 1.2 / V), TURN, (V, 0.0, 1.4 / V), TURN, (V, 0.0, 1.5 / V), TURN,
         (V, 0.0, 2.4 / V), TURN, (V, 0.0, 1.0 / V), TURN, (V, 0.0, 1.6 / V),
         (V, -0.4, 4.0), TURN]


@dataclass
class Run:
    """What a drive gave, one entry per scan."""

    localiser: Localiser
    results: list[LocaliseResult] = field(default_factory=list)
    truth: list[Pose2D] = field(default_factory=list)
    dead_reckoning: list[Pose2D] = field(default_factory=list)
    scans: list[LaserScan] = field(default_factory=list)
    odometry: list[tuple[float, Pose2D]] = field(default_factory=list)     # (t_s, pose)
    sim_s: float = 0.0
    odometry_t: float = -math.inf          # the newest feedback's time
    bumped: bool = False


def office_map(resolution: float = 0.05) -> OccupancyGrid:
    scene = load_sim_scene(OFFICE)
    return grid_from_segments(scene.walls, scene.objects, resolution, source=str(OFFICE))


def drive_office(route=ROUTE, offset: Pose2D | None = None, seed: int = 1, grid=None,
                 on_tick=None, **localiser_kw) -> Run:
    """Drive ``route`` ((v, omega, s) segments) in the office at 50 Hz, the localiser
    started ``offset`` (world frame) off the true start; ``on_tick(run, t_s)`` runs each
    tick before the drivers are read."""
    scene = load_sim_scene(OFFICE)
    cfg = load_config()
    world, base, laser, _ = build(scene, cfg, None, seed=seed, fps=0)
    s, offset = scene.start, offset or Pose2D()
    loc = Localiser(grid or office_map(), Pose2D(s.x + offset.x, s.y + offset.y,
                                                 wrap_angle(s.theta + offset.theta)),
                    cfg.laser.mount_x_m, cfg.laser.max_range_m, **localiser_kw)
    run = Run(loc)
    truth = {world.t: world.robot_pose}
    world.add_step_hook(lambda w: truth.__setitem__(w.t, w.robot_pose))
    base.open()
    laser.open()
    odo0 = base.latest().odometry
    scan_t = -math.inf

    def read() -> None:
        nonlocal scan_t
        fb = base.latest()
        if fb.t_s > run.odometry_t:
            run.odometry_t = fb.t_s
            loc.add_odometry(fb.t_s, fb.odometry)
            run.odometry.append((fb.t_s, fb.odometry))
            run.bumped |= bool(fb.bumpers)
        scan = laser.latest()
        if scan.t_s > scan_t:
            scan_t = scan.t_s
            run.scans.append(scan)
            run.results.append(loc.add_scan(scan))
            run.truth.append(truth[scan.t_s])
            run.dead_reckoning.append(compose(s, between(odo0, loc.odometry.at(scan.t_s))))

    read()
    for v, w, secs in route:
        for _ in range(int(round(secs / CONTROL_S))):
            base.drive(v, w)
            world.run(CONTROL_S)
            if on_tick is not None:
                on_tick(run, world.t)
            read()
    run.sim_s = world.t
    return run


def errors(poses: list[Pose2D], truth: list[Pose2D]) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and heading (rad) errors per scan."""
    e = np.array([(p.x - t.x, p.y - t.y, wrap_angle(p.theta - t.theta))
                  for p, t in zip(poses, truth, strict=True)])
    return np.hypot(e[:, 0], e[:, 1]), np.abs(e[:, 2])


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


@pytest.fixture(scope="module")
def office_run() -> Run:
    return drive_office()


def test_a_drive_through_the_office_is_localised_far_better_than_dead_reckoning(
        office_run):
    run = office_run
    assert 55.0 < run.sim_s < 70.0 and not run.bumped
    assert len(run.results) > 550
    pos, head = errors([r.pose for r in run.results], run.truth)
    dpos, dhead = errors(run.dead_reckoning, run.truth)
    loc = run.localiser
    print(f"\nlocalised: RMS {100 * rms(pos):.1f} cm, {math.degrees(rms(head)):.2f} deg "
          f"(max {100 * pos.max():.1f} cm); matched {loc.matched}, rejected {loc.rejected}"
          f"\ndead reckoning: RMS {100 * rms(dpos):.1f} cm, "
          f"{math.degrees(rms(dhead)):.2f} deg (max {100 * dpos.max():.1f} cm)")
    assert rms(pos) <= 0.05
    assert rms(head) <= math.radians(2.0)
    # odometry drifts (this seed's is middling: 2 to 8 cm RMS over seeds 0 to 5), the
    # map holds (0.9 cm for each)
    assert rms(dpos) > 2 * rms(pos) and rms(dhead) > 3 * rms(head) and dpos.max() > 0.05
    assert loc.matched >= 0.95 * len(run.results)
    # the corrections are small: the prediction is good, the window narrow
    assert max(abs(r.correction.x) + abs(r.correction.y) for r in run.results[1:]) < 0.1


@pytest.mark.parametrize("offset", [Pose2D(0.3, 0.0, 0.0), Pose2D(-0.21, 0.21, 0.0),
                                    Pose2D(0.0, -0.3, math.radians(5.0))])
def test_a_start_0_3_m_off_is_pulled_in_by_the_first_scan(offset):
    run = drive_office(ROUTE[:4], offset)
    pos, head = errors([r.pose for r in run.results], run.truth)
    first = run.results[0]
    assert first.matched and first.acquiring                 # the wide window found it
    assert math.hypot(first.correction.x, first.correction.y) > 0.25
    print(f"\nstart {math.hypot(offset.x, offset.y):.2f} m off: error after the first "
          f"scans {', '.join(f'{100 * e:.1f}' for e in pos[:4])} cm")
    assert pos[0] < 0.03 and (pos < 0.04).all() and (head < math.radians(1.0)).all()
    assert not any(r.acquiring for r in run.results[1:])     # then tracking


def test_a_start_beyond_the_acquisition_window_is_rejected_not_chased():
    offset = Pose2D(0.8, 0.0, 0.0)         # the wide window reaches 0.5 m
    run = drive_office(ROUTE[:6], offset)
    pos, _ = errors([r.pose for r in run.results], run.truth)
    assert run.localiser.matched == 0                        # no wrong peak is taken
    assert all(r.acquiring and not r.matched for r in run.results)
    assert pos.max() < 0.8 + 0.1                             # dead reckoning, no worse


def test_set_pose_restarts_from_an_operators_pose_and_pulls_it_in():
    told: list[float] = []

    def jump(run: Run, t: float) -> None:
        if t >= 10.0 and not told:          # 10 s in: told a pose 0.3 m and 4 deg off
            told.append(t)
            p = run.localiser.pose()
            run.localiser.set_pose(Pose2D(p.x - 0.2, p.y + 0.22, p.theta + 0.07))
            assert run.localiser.acquiring
    run = drive_office(ROUTE[:5], on_tick=jump)
    pos, head = errors([r.pose for r in run.results], run.truth)
    after = next(i for i, r in enumerate(run.results) if r.t_s > told[0])
    assert run.results[after].acquiring and run.results[after].matched
    assert pos[after] < 0.03 and head[after] < math.radians(1.0)
    assert rms(pos) < 0.03


def test_a_scan_without_returns_keeps_the_prediction_and_counts_a_rejection():
    seen: list[LocaliseResult] = []

    def blank(run: Run, t: float) -> None:
        if t >= 2.05 and not seen:          # between two of the laser's scans
            loc = run.localiser
            t = run.odometry_t
            before = loc.pose(t)
            r = loc.add_scan(LaserScan(np.full(682, np.nan), np.linspace(-2.1, 2.1, 682),
                                       t, t))
            assert not r.matched and "too few" in r.reason and r.score == 0.0
            assert r.pose == r.prediction == before and r.correction == Pose2D()
            assert loc.rejected == 1
            seen.append(r)
    run = drive_office(ROUTE[:2], on_tick=blank)
    assert seen
    pos, _ = errors([r.pose for r in run.results], run.truth)
    assert run.localiser.rejected == 1 and pos.max() < 0.03  # and it goes on matching


def test_the_pose_between_scans_follows_odometry_and_stale_scans_are_skipped():
    grid = office_map()
    loc = Localiser(grid, Pose2D(1.0, 2.0, math.pi / 2), mount_x_m=0.1, max_range_m=5.6)
    loc.add_odometry(0.0, Pose2D(5.0, 5.0, 0.0))             # anchors the initial pose
    loc.add_odometry(0.02, Pose2D(5.1, 5.0, 0.0))
    loc.add_odometry(0.04, Pose2D(5.2, 5.0, 0.0))
    p = loc.pose()
    assert (p.x, p.y, p.theta) == pytest.approx((1.0, 2.2, math.pi / 2))
    q = loc.pose(0.01)
    assert (q.x, q.y) == pytest.approx((1.0, 2.05))
    scan = LaserScan(np.full(10, np.nan), np.zeros(10), 0.04, 0.04)
    assert loc.add_scan(scan).reason.endswith("too few")
    again = loc.add_scan(scan)
    assert not again.matched and "not newer" in again.reason and loc.skipped == 1
    late = loc.add_scan(LaserScan(np.full(10, np.nan), np.zeros(10), 9.0, 9.0))
    assert "no odometry" in late.reason and loc.skipped == 2


def test_the_office_map_puts_walls_through_cell_centres_and_fills_objects():
    grid = office_map()
    assert grid.resolution == 0.05 and grid.origin[2] == 0.0
    occ = grid.state == CellState.OCCUPIED

    def at(x: float, y: float) -> bool:
        r, c = grid.world_to_cell(x, y)
        return bool(occ[int(r), int(c)])

    x, y = grid.cell_to_world(*grid.world_to_cell(3.0, 1.0))
    assert (float(x), float(y)) == pytest.approx((3.0, 1.0))   # a wall cell's centre
    assert at(3.0, 1.0) and at(0.0, 4.0) and at(6.9, 5.0)
    assert not at(3.0, 2.1) and not at(1.0, 2.4)                # the passage, the start
    assert at(1.2, 4.6) and at(2.0, 0.6) and at(5.0, 3.2)       # tower, bin, door: filled
    assert not at(2.0, 0.8)                                      # just past the bin
    edge = occupied_points(grid)
    assert len(edge) < occ.sum()                                 # no cells inside objects
    # the field lies on the map's own cells: a wall's line reads 1, half a cell off less
    field = Localiser(grid, Pose2D(), 0.1, 5.6).field
    assert field.score(np.array([[[3.0, 1.0], [0.0, 4.0]]]))[0] == pytest.approx(1.0)
    assert field.score(np.array([[[3.025, 1.0]]]))[0] < 0.95
    with pytest.raises(RobotAppError, match="too few"):
        Localiser(OccupancyGrid.from_state(np.zeros((5, 5), np.uint8), 0.05), Pose2D(),
                  0.1, 5.6)
