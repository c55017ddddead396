"""Test objects for the foam sensor (the paper's Fig. 7) and placing them at a force."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from robot_app.perception.foam import Foam, region_force
from sim.foam_rod import DEFAULT_TENSION_N, Circle, Polygon, intrusion, solve_contour

Shape = Circle | Polygon


def large_plate(foam: Foam, depth_m: float, y_m: float = 0.0) -> Polygon:
    """A plate wider than the rod, its face ``depth_m`` into the idle rod."""
    x = foam.width_m - depth_m
    half = foam.length_m
    return Polygon(np.array([[x, y_m - half], [x, y_m + half], [x + 0.05, y_m + half],
                             [x + 0.05, y_m - half]]))


def small_plate(foam: Foam, depth_m: float, y_m: float = 0.0, width_m: float = 0.04
                ) -> Polygon:
    """A plate ``width_m`` wide (along the rod), face ``depth_m`` into the idle rod."""
    x = foam.width_m - depth_m
    h = width_m / 2
    return Polygon(np.array([[x, y_m - h], [x, y_m + h], [x + 0.03, y_m + h],
                             [x + 0.03, y_m - h]]))


def cylinder(foam: Foam, depth_m: float, y_m: float = 0.0, diameter_m: float = 0.04
             ) -> Circle:
    """A cylinder (bin, bottle) of ``diameter_m`` pressing ``depth_m`` into the idle rod."""
    r = diameter_m / 2
    return Circle(foam.width_m - depth_m + r, y_m, r)


def box_corner(foam: Foam, depth_m: float, y_m: float = 0.0, side_m: float = 0.1,
               yaw_deg: float = 45.0) -> Polygon:
    """A square box with one corner pointing at the rod, ``depth_m`` into it."""
    a = math.radians(yaw_deg)
    apex = np.array([foam.width_m - depth_m, y_m])
    u = np.array([math.cos(a), math.sin(a)]) * side_m
    v = np.array([math.cos(a - math.pi / 2), math.sin(a - math.pi / 2)]) * side_m
    return Polygon(np.array([apex, apex + u, apex + u + v, apex + v]))


def force_at(foam: Foam, shape: Shape, tension_n: float = DEFAULT_TENSION_N,
             step_m: float = 0.0005) -> float:
    """Total force (N) the rod takes from one shape (Eqn. 1 over the whole rod)."""
    n = int(round(foam.length_m / step_m)) + 1
    s = np.linspace(-foam.length_m / 2, foam.length_m / 2, n)
    depth, _ = intrusion(foam, s, [shape])
    delta = solve_contour(foam, s, depth, tension_n)
    return region_force(foam, s, delta, 0, n - 1)


def depth_for_force(foam: Foam, make: Callable[[float], Shape], force_n: float,
                    tension_n: float = DEFAULT_TENSION_N) -> float:
    """The indentation depth (m) at which ``make(depth)`` takes ``force_n`` (bisection)."""
    lo, hi = 0.0, foam.width_m * 0.9
    if force_at(foam, make(hi), tension_n) < force_n:
        raise ValueError(f"{force_n} N is beyond what the rod takes at 90 % compression")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if force_at(foam, make(mid), tension_n) < force_n:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-7:
            break
    return 0.5 * (lo + hi)
