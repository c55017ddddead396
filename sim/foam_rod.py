"""Deformation of the foam rod by rigid objects: a tensioned elastic foundation.

Each point of the rod compresses along its deformation vector d(s) against the pressure
f(strain) of the foam calibration; neighbouring points are tied by a membrane tension T
(N), the foam's internal tension. The contour minimises

    E(delta) = integral [ T/2 * delta'(s)^2 + h * w * F(delta(s) / w) ] ds,   F' = f,

subject to delta(s) >= delta_obj(s), the depth at which the objects' footprints reach
into the idle rod (the foam cannot enter an object). Beyond an object's edge the contour
falls off smoothly over about sqrt(T w / (h f')) (SPEC section 2, Fig. 7d), and the force
on the objects equals h * integral of f(delta / w) over the whole deformed interval: the
"enlarged contact area" of the paper. Past the calibrated strain range the foam
densifies steeply.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from robot_app.perception.foam import Foam

DEFAULT_TENSION_N = 0.45
MAX_STRAIN = 0.97


@dataclass(frozen=True)
class Circle:
    """A circular footprint in the foam frame (m)."""

    x: float
    y: float
    r: float


@dataclass(frozen=True)
class Polygon:
    """A polygonal footprint (vertices (n, 2) in the foam frame, m)."""

    vertices: np.ndarray


def _ray_circle(origin: np.ndarray, direction: np.ndarray, c: Circle) -> np.ndarray:
    """Entry distance of rays (origin + t * direction) into a circle; inf if missed,
    -inf if the origin is inside."""
    oc = origin - np.array([c.x, c.y])
    b = np.sum(oc * direction, axis=1)
    cc = np.sum(oc * oc, axis=1) - c.r ** 2
    disc = b * b - cc
    t = np.full(len(origin), np.inf)
    hit = disc >= 0
    t_in = -b[hit] - np.sqrt(disc[hit])
    t_out = -b[hit] + np.sqrt(disc[hit])
    t[hit] = np.where(t_out < 0, np.inf, t_in)
    t[cc < 0] = -np.inf
    return t


def _ray_polygon(origin: np.ndarray, direction: np.ndarray, poly: Polygon) -> np.ndarray:
    v = np.asarray(poly.vertices, dtype=float)
    a, b = v, np.roll(v, -1, axis=0)
    e = b - a                                           # (m, 2)
    # solve origin + t d = a + u e for every ray x edge
    denom = direction[:, None, 0] * e[None, :, 1] - direction[:, None, 1] * e[None, :, 0]
    ao = a[None] - origin[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[None, :, 1] - ao[..., 1] * e[None, :, 0]) / denom
        u = (ao[..., 0] * direction[:, None, 1] - ao[..., 1] * direction[:, None, 0]) / denom
    ok = (np.abs(denom) > 1e-15) & (u >= 0) & (u <= 1) & (t >= 0)
    t_in = np.where(ok, t, np.inf).min(axis=1)
    # origin inside (odd crossings of a ray to +x): the rod is inside the object
    inside = inside_polygon(origin, v)
    t_in[inside] = -np.inf
    return t_in


def inside_polygon(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Which points ``p`` (n, 2) lie inside the polygon ``v`` (k, 2) (even-odd rule)."""
    x, y = p[:, 0:1], p[:, 1:2]
    x0, y0 = v[:, 0][None], v[:, 1][None]
    x1, y1 = np.roll(v[:, 0], -1)[None], np.roll(v[:, 1], -1)[None]
    cond = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.sum(cond & (x < xi), axis=1) % 2) == 1


def intrusion(foam: Foam, s: np.ndarray, shapes: list[Circle | Polygon]
              ) -> tuple[np.ndarray, np.ndarray]:
    """Depth (m) each shape reaches into the idle rod along -d(s), and which shape
    (index, -1 for none), for arc-length samples ``s``."""
    inner, normal = foam.inner_curve(s)
    depth = np.zeros(len(s))
    which = np.full(len(s), -1)
    for k, shape in enumerate(shapes):
        t = (_ray_circle(inner, normal, shape) if isinstance(shape, Circle)
             else _ray_polygon(inner, normal, shape))
        d = np.clip(foam.width_m - t, 0.0, foam.width_m * MAX_STRAIN)
        better = d > depth
        depth[better] = d[better]
        which[better] = k
    return depth, which


class FoamLaw:
    """f(strain) for the physics: the calibration inside its range, continued past it by
    a steep densification so the rod never goes through."""

    def __init__(self, foam: Foam, densification_pa: float = 400_000.0) -> None:
        self.foam = foam
        self.hi = foam.strain_range[1]
        d = np.polynomial.polynomial.polyder(foam.pressure_coeffs_pa)
        self.p_hi = float(foam.pressure(self.hi))
        self.slope_hi = max(float(np.polynomial.polynomial.polyval(self.hi, d)), 0.0)
        self.dens = densification_pa
        self.dcoef = d

    def pressure(self, e: np.ndarray) -> np.ndarray:
        e = np.clip(e, 0.0, None)
        inside = self.foam.pressure(np.minimum(e, self.hi))
        x = np.maximum(e - self.hi, 0.0)
        return inside + self.slope_hi * x + self.dens * (x / (1 - self.hi)) ** 3

    def stiffness(self, e: np.ndarray) -> np.ndarray:
        """df/dstrain (Pa), floored at a small positive value for a convex problem."""
        e = np.clip(e, 0.0, None)
        inside = np.polynomial.polynomial.polyval(np.minimum(e, self.hi), self.dcoef)
        x = np.maximum(e - self.hi, 0.0)
        beyond = self.slope_hi + 3 * self.dens * x ** 2 / (1 - self.hi) ** 3
        return np.maximum(np.where(e > self.hi, beyond, inside), 50.0)


def solve_contour(foam: Foam, s: np.ndarray, depth: np.ndarray,
                  tension_n: float = DEFAULT_TENSION_N, iters: int = 60) -> np.ndarray:
    """delta(s) (m) minimising the rod's energy with delta >= depth (projected Newton)."""
    n = len(s)
    if not np.any(depth > 0):
        return np.zeros(n)
    law = FoamLaw(foam)
    ds = float(np.mean(np.diff(s)))
    w, h = foam.width_m, foam.height_m
    k = tension_n / ds
    lo = depth.copy()
    x = lo.copy()

    def grad(x: np.ndarray) -> np.ndarray:
        g = h * law.pressure(x / w) * ds
        lap = np.zeros(n)
        lap[:-1] += x[:-1] - x[1:]
        lap[1:] += x[1:] - x[:-1]
        return g + k * lap

    def energy(x: np.ndarray) -> float:
        e = np.clip(x / w, 0, None)
        hi = law.hi
        inside = foam.pressure_integral(np.minimum(e, hi))
        xx = np.maximum(e - hi, 0)
        beyond = law.p_hi * xx + 0.5 * law.slope_hi * xx ** 2 \
            + law.dens * (1 - hi) * (xx / (1 - hi)) ** 4 / 4
        return float(np.sum(h * w * (inside + beyond)) * ds + 0.5 * k * np.sum(np.diff(x) ** 2))

    for _ in range(iters):
        g = grad(x)
        active = (x <= lo + 1e-12) & (g > 0)
        diag = h * law.stiffness(x / w) / w * ds
        main = diag + k * np.r_[1.0, np.full(n - 2, 2.0), 1.0] if n > 1 else diag
        off = np.full(n - 1, -k)
        # Newton step on the free variables; active ones stay on their bound
        ab = np.zeros((3, n))
        ab[0, 1:] = np.where(active[1:] | active[:-1], 0.0, off)
        ab[1] = np.where(active, 1.0, main)
        ab[2, :-1] = np.where(active[1:] | active[:-1], 0.0, off)
        rhs = np.where(active, 0.0, -g)
        step = solve_banded((1, 1), ab, rhs)
        e0 = energy(x)
        t = 1.0
        while t > 1e-6:
            cand = np.maximum(x + t * step, lo)
            if energy(cand) <= e0 + 1e-4 * t * float(g @ (cand - x)) or t < 1e-5:
                break
            t *= 0.5
        moved = np.max(np.abs(cand - x))
        x = cand
        if moved < 1e-9:
            break
    return np.minimum(x, w * MAX_STRAIN)


def object_forces(foam: Foam, s: np.ndarray, delta: np.ndarray, depth: np.ndarray,
                  which: np.ndarray, n_shapes: int, tension_n: float = DEFAULT_TENSION_N
                  ) -> np.ndarray:
    """Force (N) each shape takes: the contact pressure h f - T delta'' where the rod
    touches it, summed along the rod."""
    ds = float(np.mean(np.diff(s)))
    law = FoamLaw(foam)
    lap = np.zeros(len(s))
    lap[1:-1] = delta[2:] - 2 * delta[1:-1] + delta[:-2]
    q = foam.height_m * law.pressure(delta / foam.width_m) - tension_n * lap / ds ** 2
    touching = (delta <= depth + 1e-9) & (depth > 0)
    out = np.zeros(n_shapes)
    for k in range(n_shapes):
        m = touching & (which == k)
        out[k] = float(np.sum(q[m]) * ds)
    return out
