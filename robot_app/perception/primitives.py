"""Geometric primitives fitted to a contact region's points (SPEC section 5, Eqn. 4).

Candidates: line (walls, large boxes), segment (the centre points on a line, the end
points not: small boxes), corner (two lines meeting at the point of maximal
deformation: box corners, table legs) and circle (bins, bottles; Pratt's algebraic fit).
Each is scored by

    rho = exp(-(1 / (2 sigma^2)) * (1 / |D|) * sum_{k in D} d_M(P_k)^2) * n / |D|

with D the deformation set (the region's points deformed by at least a quarter of
its peak), d_M the distance to the
model over the points the model covers, n the points it explains (within 2 sigma) and
sigma the tracker's edge uncertainty. The paper quotes 0.5 mm as the worst case;
0.25 mm, a few times the 70 um point noise, is the default here; for an impression
shallower than 2 mm, sigma shrinks with its depth (peak / 8, not below 0.1 mm), since a
contact shallower than 2 sigma would look straight whatever its shape. The
best candidate is kept if its score is above 0.5. Points are in the foam frame (m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SIGMA_M = 2.5e-4
SIGMA_MIN_M = 1.0e-4      # about 1.5 times the 70 um point noise
D_FRACTION = 0.25
ACCEPT = 0.5
MAX_RADIUS_M = 1.0
MIN_CORNER_DEG = 15.0
MIN_FACE_DEG = 10.0       # each face of a corner falls away from the apex this much
POINTED = 0.65            # neighbours below this fraction of the peak: a point contact
KINDS = ("line", "segment", "corner", "circle")
POINT_NOISE_M = 7.0e-5    # the contour's static point noise, the floor of a fit's scatter
RADIUS_UNCERTAIN = 0.10   # a radius whose standard error exceeds this share is flagged


@dataclass(frozen=True)
class Primitive:
    """A fitted primitive: kind, parameters (m, rad) and score in [0, 1]."""

    kind: str
    params: dict
    score: float

    def to_json(self) -> dict:
        def num(v):
            if isinstance(v, bool):
                return v
            if isinstance(v, float):
                return round(v, 6) if math.isfinite(v) else None
            return [round(x, 6) for x in v]
        return {"kind": self.kind, "score": round(self.score, 4),
                "params": {k: num(v) for k, v in self.params.items()}}


def pratt_circle(points: np.ndarray) -> tuple[float, float, float]:
    """Pratt's (1987) algebraic circle fit: centre x, y and radius.

    Newton iteration on the characteristic polynomial, after N. Chernov's formulation;
    needs at least 3 points not on one line.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < 3:
        raise ValueError("pratt_circle needs at least 3 points")
    c = pts.mean(axis=0)
    d = pts - c
    m = np.column_stack([d, np.einsum("ij,ij->i", d, d)])
    mom = (m.T @ m) / len(pts)              # the moments of x, y and z = x^2 + y^2
    (mxx, mxy, mxz), (myy, myz), mzz = mom[0], mom[1, 1:], mom[2, 2]
    mz = mxx + myy
    cov = mxx * myy - mxy * mxy
    a2 = 4 * cov - 3 * mz * mz - mzz
    a1 = mzz * mz + 4 * cov * mz - mxz * mxz - myz * myz - mz ** 3
    a0 = mxz * mxz * myy + myz * myz * mxx - mzz * cov - 2 * mxz * myz * mxy + mz * mz * cov
    xn, yn = 0.0, 1e20
    for _ in range(50):
        yo = yn
        yn = a0 + xn * (a1 + xn * (a2 + 4 * xn * xn))
        if abs(yn) > abs(yo):
            xn = 0.0
            break
        dy = a1 + xn * (2 * a2 + 16 * xn * xn)
        xo = xn
        xn = xo - yn / dy
        if xn == 0 or abs((xn - xo) / xn) < 1e-12:
            break
    det = xn * xn - xn * mz + cov
    if abs(det) < 1e-300:
        raise ValueError("pratt_circle: the points lie on a line")
    cx = (mxz * (myy - xn) - myz * mxy) / det / 2
    cy = (myz * (mxx - xn) - mxz * mxy) / det / 2
    return float(cx + c[0]), float(cy + c[1]), float(math.sqrt(cx * cx + cy * cy + mz + 2 * xn))


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total least squares: a point on the line and its unit direction (the principal
    axis of the points' 2x2 scatter, in closed form)."""
    c = points.mean(axis=0)
    d = points - c
    sxx, syy, sxy = float(d[:, 0] @ d[:, 0]), float(d[:, 1] @ d[:, 1]), float(d[:, 0] @ d[:, 1])
    a = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    return c, np.array([math.cos(a), math.sin(a)])


def _line_dist(points: np.ndarray, c: np.ndarray, u: np.ndarray) -> np.ndarray:
    d = points - c
    return np.abs(d[:, 0] * u[1] - d[:, 1] * u[0])


def score(dist: np.ndarray, n_total: int, sigma: float) -> float:
    """Eqn. 4 for distances of the covered points; unexplained points count in |D|."""
    n = int(np.sum(dist < 2 * sigma))
    return float(math.exp(-np.sum(dist ** 2) / (2 * sigma ** 2 * n_total)) * n / n_total)


def _line(p: np.ndarray, sigma: float) -> Primitive:
    c, u = fit_line(p)
    t = (p - c) @ u
    a, b = c + t.min() * u, c + t.max() * u
    return Primitive("line", {"point": c.tolist(), "angle_rad": float(math.atan2(u[1], u[0])),
                              "p1": a.tolist(), "p2": b.tolist()},
                     score(_line_dist(p, c, u), len(p), sigma))


def _segment(p: np.ndarray, sigma: float) -> Primitive:
    n = len(p)
    lo, hi = n // 3, max(n // 3 + 3, 2 * n // 3)
    for _ in range(3):       # fit the centre, grow the explained run outwards, refit
        c, u = fit_line(p[lo:hi])
        d = _line_dist(p, c, u)
        mid = (lo + hi) // 2
        # the run about the middle whose points all lie within 2 sigma of the line
        off = d >= 2 * sigma
        before, after = np.flatnonzero(off[:mid]), np.flatnonzero(off[mid + 1:])
        a = int(before[-1]) + 1 if len(before) else 0
        b = mid + int(after[0]) if len(after) else n - 1
        if b - a + 1 < 3 or (a, b + 1) == (lo, hi):
            break
        lo, hi = a, b + 1
    run = p[lo:hi]
    c, u = fit_line(run)
    t = (run - c) @ u
    return Primitive("segment", {"p1": (c + t.min() * u).tolist(),
                                 "p2": (c + t.max() * u).tolist(),
                                 "angle_rad": float(math.atan2(u[1], u[0]))},
                     score(_line_dist(run, c, u), n, sigma))


def _ray_fit(p: np.ndarray, apex: np.ndarray) -> np.ndarray:
    """Unit direction of the line through ``apex`` that best fits ``p``."""
    d = p - apex
    _, vecs = np.linalg.eigh(d.T @ d)
    u = vecs[:, -1]
    return u if np.sum(d @ u) >= 0 else -u


def _face(side: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray, int]:
    """A face's line grown outwards from the apex (``side`` ordered from it): start on
    the two nearest points, add points while they lie within 2 sigma of the refit line.
    Every prefix's line comes at once from running sums (the fit of :func:`fit_line`)."""
    o = side[0]
    x, y = side[:, 0] - o[0], side[:, 1] - o[1]
    k = np.arange(1, len(side) + 1)
    cx, cy = np.cumsum(x) / k, np.cumsum(y) / k
    vxx = np.cumsum(x * x) - k * cx * cx
    vyy = np.cumsum(y * y) - k * cy * cy
    vxy = np.cumsum(x * y) - k * cx * cy
    a = 0.5 * np.arctan2(2.0 * vxy, vxx - vyy)
    ux, uy = np.cos(a), np.sin(a)
    # point m against the line through the m points before it, for m = 2, 3, ...
    m = np.arange(2, len(side))
    d = np.abs((x[m] - cx[m - 1]) * uy[m - 1] - (y[m] - cy[m - 1]) * ux[m - 1])
    off = np.flatnonzero(d >= 2 * sigma)
    n = int(m[off[0]]) if len(off) else len(side)
    return (np.array([cx[n - 1] + o[0], cy[n - 1] + o[1]]),
            np.array([ux[n - 1], uy[n - 1]]), n)


def _corner(p: np.ndarray, delta: np.ndarray, normals: np.ndarray, sigma: float
            ) -> Primitive | None:
    """Two lines, one per face, meeting near the point of maximal deformation.

    The foam rounds the apex (its tension), so each face's line is fitted without the
    apex point, grown outwards from it, and the apex is where the two lines cross.
    """
    k = int(np.argmax(delta))
    left, right = p[:k][::-1], p[k + 1:]
    if len(left) < 1 or len(right) < 1:
        return None
    pointed = max(delta[k - 1], delta[k + 1]) <= POINTED * delta[k]
    if not pointed and (len(left) < 2 or len(right) < 2):
        return None
    if pointed:
        # a pointed impression: the object touches at one snake point (a corner or a
        # leg at a small force); its faces are the chords from there to the neighbours
        cl, ul = fit_line(np.stack([p[k], p[k - 1]]))
        cr, ur = fit_line(np.stack([p[k], p[k + 1]]))
        ml = mr = 1
    else:
        cl, ul, ml = _face(left, sigma)
        cr, ur, mr = _face(right, sigma)
    if math.degrees(math.acos(min(abs(float(ul @ ur)), 1.0))) < MIN_CORNER_DEG:
        return None          # a straight line, not a corner
    n = normals[k]
    if min(abs(float(ul @ n)), abs(float(ur @ n))) < math.sin(math.radians(MIN_FACE_DEG)):
        return None          # a face along the rod: a plate's flat top and its flank
    t = np.linalg.solve(np.stack([ul, -ur], axis=1), cr - cl)
    apex = cl + t[0] * ul    # where the faces cross: beyond the foam's rounded tip
    if np.linalg.norm(apex - p[k]) > 8 * sigma + 0.003:
        return None
    u1 = ul if (left.mean(axis=0) - apex) @ ul >= 0 else -ul
    u2 = ur if (right.mean(axis=0) - apex) @ ur >= 0 else -ur
    # like a segment's ends, points beyond the faces' reach (the rod's free flanks) are
    # not covered by the model: they count in |D| but add no distance
    d = np.r_[_line_dist(p[k - ml:k], apex, u1),
              min(_line_dist(p[k:k + 1], apex, u1)[0], _line_dist(p[k:k + 1], apex, u2)[0]),
              _line_dist(p[k + 1:k + 1 + mr], apex, u2)]
    return Primitive("corner", {"apex": apex.tolist(),
                                "angle1_rad": float(math.atan2(u1[1], u1[0])),
                                "angle2_rad": float(math.atan2(u2[1], u2[0])),
                                "opening_deg": math.degrees(
                                    math.acos(float(np.clip(u1 @ u2, -1, 1))))},
                     score(d, len(p), sigma))


def _circle(p: np.ndarray, normals: np.ndarray, sigma: float,
            core: np.ndarray | None = None) -> Primitive | None:
    # start on the deep core, refit on the points within one sigma: the flanks, which
    # lie on the robot's side of the circle where the foam leaves the object, drop out
    keep = np.ones(len(p), dtype=bool) if core is None or core.sum() < 4 else core.copy()
    cx = cy = r = 0.0
    for _ in range(4):
        if keep.sum() < 4:
            return None
        try:
            cx, cy, r = pratt_circle(p[keep])
        except (ValueError, FloatingPointError):
            return None
        d = np.abs(np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r)
        new = d < sigma
        if new.sum() < 4 or np.array_equal(new, keep):
            break
        keep = new
    if not math.isfinite(r) or r > MAX_RADIUS_M:
        return None
    # the object presses from outside: its centre lies beyond the contour along n
    if np.mean(np.sum((np.array([cx, cy]) - p) * normals, axis=1)) <= 0:
        return None
    # a circle whose arc over the explained points bulges less than 2 sigma is a
    # straight face: a line or a segment explains it as well
    ex = p[keep]
    half = 0.5 * float(np.max(np.linalg.norm(ex[:, None] - ex[None], axis=-1)))
    sagitta = r - math.sqrt(max(r * r - half * half, 0.0))
    if sagitta < 2 * sigma:
        return None
    d = np.abs(np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r)
    covered = d[keep] if keep.sum() >= 4 else d
    se = radius_standard_error(ex, cx, cy, r)
    return Primitive("circle", {"centre": [cx, cy], "radius_m": r, "radius_se_m": se,
                                "radius_uncertain": bool(se > RADIUS_UNCERTAIN * r)},
                     score(covered, len(p), sigma))


def radius_standard_error(points: np.ndarray, cx: float, cy: float, r: float) -> float:
    """The standard error (m) of a circle's radius fitted to ``points`` (m): the
    geometric fit's covariance (J^T J)^-1 s^2 at (cx, cy, r), s the points' scatter about
    the circle, not below the contour's own point noise. A short, shallow arc leaves the
    radius free to trade against the centre, and this says how much."""
    dx, dy = points[:, 0] - cx, points[:, 1] - cy
    rho = np.maximum(np.hypot(dx, dy), 1e-12)
    J = np.column_stack([-dx / rho, -dy / rho, -np.ones(len(points))])
    resid = rho - r
    dof = max(len(points) - 3, 1)
    s = max(math.sqrt(float(resid @ resid) / dof), POINT_NOISE_M)
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return math.inf
    return float(s * math.sqrt(max(cov[2, 2], 0.0)))


def candidates(points: np.ndarray, delta: np.ndarray, normals: np.ndarray,
               sigma: float = SIGMA_M) -> list[Primitive]:
    """All candidate primitives for a contact region's contour points (n, 2) with their
    deformations (n,) and the rod normals there (n, 2)."""
    points = np.asarray(points, dtype=float)
    delta = np.asarray(delta, dtype=float)
    if len(points) == 0:
        return []
    def deformation_set(frac: float) -> np.ndarray:
        idx = np.flatnonzero(delta >= frac * delta.max())
        return np.arange(idx.min(), idx.max() + 1)      # contiguous

    idx = deformation_set(D_FRACTION)
    if len(idx) < 3:
        return []
    # a shallow impression is judged against its own depth: a point a third of the
    # peak off a line is not on it, even when that is less than 2 sigma
    sigma = float(np.clip(delta.max() / 8.0, SIGMA_MIN_M, sigma))
    p, nm = points[idx], normals[idx]
    corner = _corner(p, delta[idx], nm, sigma)
    if len(idx) < 5:        # three or four points: only a pointed contact says anything
        return [corner] if corner is not None else []
    out = [_line(p, sigma), _segment(p, sigma)]
    core = delta[idx] >= 0.5 * delta.max()
    for c in (corner, _circle(p, nm, sigma, core)):
        if c is not None:
            out.append(c)
    return out


def best_primitive(points: np.ndarray, delta: np.ndarray, normals: np.ndarray,
                   sigma: float = SIGMA_M, detail=None) -> Primitive | None:
    """The best-scoring candidate if its score is above 0.5, else None; ties go to the
    simpler kind (line, segment, corner, circle). With the contact's finer outline
    (``detail``: arrays ``contour_m``, ``delta_m``, ``normals``, as
    :class:`robot_app.perception.snake.Detail`), a circle's centre and radius
    come from it when the snake's own fit is sure of its radius (its standard error
    within 10 %); the kind, the score and the standard error from the snake's points."""
    best = None
    for c in candidates(points, delta, normals, sigma):
        if best is None or c.score > best.score + 1e-9:
            best = c
    if best is None or best.score <= ACCEPT:
        return None
    if best.kind == "circle" and detail is not None and len(detail.delta_m) >= 8 \
            and not best.params["radius_uncertain"]:
        d = np.asarray(detail.delta_m, dtype=float)
        sig = float(np.clip(d.max() / 8.0, SIGMA_MIN_M, sigma))
        fine = _circle(np.asarray(detail.contour_m, dtype=float),
                       np.asarray(detail.normals, dtype=float), sig, d >= 0.5 * d.max())
        if fine is not None:
            # the finer outline's points are not independent (neighbouring lines share
            # the edge's noise): the standard error stays the snake points' own
            keep = {k: best.params[k] for k in ("radius_se_m", "radius_uncertain")}
            return Primitive("circle", {**fine.params, **keep}, best.score)
    return best
