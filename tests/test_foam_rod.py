"""The rod's physics: contact with rigid footprints under tension."""

import numpy as np
import pytest

from robot_app.perception.foam import region_force
from sim.foam_objects import cylinder, force_at, large_plate, small_plate
from sim.foam_rod import Circle, Polygon, intrusion, object_forces, solve_contour
from tests.sensor_helpers import foam

S = np.linspace(-0.125, 0.125, 501)


def solve(shapes):
    depth, which = intrusion(foam(), S, shapes)
    return depth, which, solve_contour(foam(), S, depth)


def test_force_on_the_objects_equals_eqn1_over_the_deformed_rod():
    shapes = [cylinder(foam(), 0.004, -0.05), small_plate(foam(), 0.003, 0.06)]
    depth, which, delta = solve(shapes)
    per_object = object_forces(foam(), S, delta, depth, which, 2)
    assert per_object.sum() == pytest.approx(region_force(foam(), S, delta, 0, len(S) - 1),
                                             rel=1e-3)
    assert np.all(per_object > 0.3)


def test_the_foam_never_enters_an_object_and_smooths_beyond_its_edge():
    depth, _, delta = solve([small_plate(foam(), 0.004, 0.0, 0.04)])
    assert np.all(delta >= depth - 1e-12)
    beyond = (np.abs(S) > 0.022) & (np.abs(S) < 0.028)
    assert np.all(delta[beyond] > 0.0005) and np.all(depth[beyond] == 0)   # smoothed flank
    assert delta[np.abs(S) > 0.08].max() < 1e-4


def test_force_grows_with_depth_and_a_free_rod_is_flat():
    forces = [force_at(foam(), large_plate(foam(), d)) for d in (0.0005, 0.001, 0.002, 0.004)]
    assert np.all(np.diff(forces) > 0)
    assert not np.any(solve([])[2])
    # a shape that misses the rod does nothing
    assert not np.any(solve([Circle(0.2, 0.0, 0.02)])[2])


def test_polygon_and_circle_intrusion_geometry():
    depth, which = intrusion(foam(), np.array([0.0, 0.05]),
                             [Polygon(np.array([[0.015, -0.01], [0.015, 0.01], [0.05, 0.01],
                                                [0.05, -0.01]])), Circle(0.03, 0.05, 0.02)])
    assert depth == pytest.approx([0.005, 0.01])
    assert which.tolist() == [0, 1]
