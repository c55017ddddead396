"""The simulator's world: top-down 2-D rigid-body physics with pymunk (Chipmunk2D).

- Static walls: segments (2 cm thick about the line given), or the occupied cells of an
  occupancy map (map_server files).
- Objects: boxes, circles and polygons with mass and floor friction. A top-down world has
  no gravity in its plane, so floor friction is a pivot and a gear joint to a static body
  whose largest force is mu m g (and mu m g times the radius of gyration for turning);
  mu is the static coefficient while the object rests, the dynamic one once it slides.
  Fixed objects are static bodies; a door wing turns on a hinge with little damping; a
  tippable object falls over (leaves the floor) when the push passes its tipping force;
  a deformable object has a sprung face (stiffness k, N/m) in series with the foam: the
  face gives way by c where the rod's force on the face left to it equals k c (within
  the rod's width: past it the base's ring meets the object's rigid outline).
- Drops (stairs, a step down): floor polygons where the floor falls away. The base's
  three cliff sensors look down just inside its front rim; a wheel that rolls over a drop
  falls in (a wheel drop) and the robot is stuck there.
- The robot: a disc of radius r_rob driven by (v, omega) under acceleration limits, through
  a kinematic control body and joints of the wheels' traction (pymunk's usual top-down
  drive). Its foam rod is a compliant bumper on its front: each sample along the rod is
  the foam model's nonlinear spring (pressure f(delta / w) times h ds), pushing the objects
  it touches and the robot back; the base's own ring (the disc) lies behind it.

Units: m, kg, s, N, rad; the world frame's x, y on the floor.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pymunk

from drivers.interfaces import Pose2D
from drivers.kobuki.protocol import WHEEL_BASE_M
from robot_app.perception.foam import Foam
from robot_app.planning.grid import CellState
from sim.foam_rod import Circle, FoamLaw, Polygon, inside_polygon, intrusion

G = 9.81
FOAM_SPACING_M = 0.002          # the rod's physics samples along it
#: the Kobuki's cliff sensors: bearing from the front (rad), just inside the rim
CLIFF_BEARINGS = {"left": math.radians(45.0), "centre": 0.0, "right": math.radians(-45.0)}
CLIFF_RADIUS_SHARE = 0.85
WHEEL_Y_M = WHEEL_BASE_M / 2     # the wheels either side of the centre


@dataclass(frozen=True)
class ObjectSpec:
    """An object on the floor: a circle (``radius_m``) or a polygon (``vertices`` in its
    own frame, m), at ``pose`` in the world. Friction coefficients against the floor;
    ``hinge`` (world point) makes a door wing; ``tip_height_m`` (its centre of mass above
    the floor) and ``base_half_m`` (half its footprint in the push direction) make it
    tippable: it falls when a push at the rod's height passes m g base / height;
    ``face_stiffness_n_m`` (N/m) gives it a sprung face: deformable."""

    id: str
    pose: Pose2D
    mass_kg: float = 2.0
    radius_m: float | None = None
    vertices: tuple[tuple[float, float], ...] | None = None
    mu_static: float = 0.5
    mu_dynamic: float = 0.4
    fixed: bool = False
    hinge: tuple[float, float] | None = None
    hinge_damping_nm_s: float = 0.02
    tip_height_m: float | None = None
    base_half_m: float | None = None
    face_stiffness_n_m: float | None = None

    def tip_force_n(self) -> float | None:
        if self.tip_height_m is None or self.base_half_m is None:
            return None
        return self.mass_kg * G * self.base_half_m / self.tip_height_m


@dataclass(frozen=True)
class RobotSpec:
    """The platform: radius (m), mass (kg), limits (m/s, rad/s, m/s^2, rad/s^2), traction
    (N) and where the foam rod sits (its inner edge this far ahead of the centre, m)."""

    radius_m: float = 0.18
    mass_kg: float = 6.0
    v_max: float = 0.7
    omega_max: float = 3.0
    accel: float = 1.0
    alpha: float = 3.0
    traction_n: float = 40.0
    rod_offset_m: float = 0.18


@dataclass
class SimObject:
    spec: ObjectSpec
    body: pymunk.Body
    shape: pymunk.Shape
    friction: tuple[pymunk.Constraint, pymunk.Constraint] | None = None
    fallen: bool = False
    fell_at_s: float | None = None
    foam_force_n: float = 0.0
    face_m: float = 0.0             # how far its sprung face gives way (m)
    fell_towards: tuple[float, float] = (1.0, 0.0)
    resting: bool = False           # its friction limits were last set for rest

    @functools.cached_property
    def reach_m(self) -> float:
        """The radius of a circle about the body's centre that holds the shape (m); the
        shape is fixed to its body, so this never changes."""
        if isinstance(self.shape, pymunk.Circle):
            return self.shape.radius
        return max(math.hypot(v.x, v.y) for v in self.shape.get_vertices())


@dataclass
class FoamReading:
    """The rod's state after a step: deformation per sample (m) and the force each object
    takes (N)."""

    s_m: np.ndarray
    delta_m: np.ndarray
    force_n: dict[str, float] = field(default_factory=dict)


class World:
    """Build with walls, objects and a robot; :meth:`drive` sets (v, omega), :meth:`step`
    advances the physics by ``dt_s``. Step hooks (:meth:`add_step_hook`) run after each
    step: that is where the simulated sensors sample the world, so their data follows
    simulated time and reading it changes nothing."""

    def __init__(self, foam: Foam, objects: list[ObjectSpec],
                 walls: list[tuple[float, float, float, float]] = (),
                 robot: RobotSpec | None = None, start: Pose2D | None = None,
                 dt_s: float = 1 / 240, foam_relaxation_s: float = 0.01,
                 drops: list = ()) -> None:
        self.foam = foam
        self.drops = [np.asarray(d, float).reshape(-1, 2) for d in drops]
        # each drop's bounding box (x0, y0, x1, y1), m
        self._drop_boxes = [(*map(float, d.min(axis=0)), *map(float, d.max(axis=0)))
                            for d in self.drops]
        self.stuck = False              # a wheel fell into a drop
        # how far each wheel (left, right) has rolled (m): what its encoder counts; it
        # turns at the commanded speed even when the body cannot follow (wheel slip)
        self.wheel_m = (0.0, 0.0)
        self.lifted: set[str] = set()   # wheels off the floor (a test picks the robot up)
        # a foam is viscoelastic (Kelvin-Voigt: force + relaxation time x its rate);
        # without it a pushed object would rattle on the springs instead of sliding
        self.foam_tau = foam_relaxation_s
        self._last_spring: dict[str, float] = {}
        self.law = FoamLaw(foam)
        self.dt = dt_s
        self.t = 0.0
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 20
        self.ground = self.space.static_body
        for x0, y0, x1, y1 in walls:
            seg = pymunk.Segment(self.ground, (x0, y0), (x1, y1), 0.01)
            seg.friction = 0.6
            self.space.add(seg)
        self.objects = {o.id: self._add_object(o) for o in objects}
        self.rspec = robot or RobotSpec()
        self._add_robot(start or Pose2D())
        self.cmd = (0.0, 0.0)
        self.vel = (0.0, 0.0)
        self.s = np.arange(-foam.length_m / 2, foam.length_m / 2 + 1e-9, FOAM_SPACING_M)
        self.reading = FoamReading(self.s, np.zeros(len(self.s)))
        self._step_hooks: list[Callable[[World], None]] = []

    # -- hooks
    def add_step_hook(self, hook: Callable[[World], None]) -> None:
        """Call ``hook(world)`` after every physics step (in the order added)."""
        self._step_hooks.append(hook)

    def remove_step_hook(self, hook: Callable[[World], None]) -> None:
        """Stop calling ``hook``; one that is not there is ignored."""
        if hook in self._step_hooks:
            self._step_hooks.remove(hook)

    # -- building
    def _add_object(self, o: ObjectSpec) -> SimObject:
        if (o.radius_m is None) == (o.vertices is None):
            raise ValueError(f"object {o.id}: needs exactly one of radius_m and vertices")
        if o.fixed:
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
        else:
            moment = (pymunk.moment_for_circle(o.mass_kg, 0, o.radius_m) if o.radius_m
                      else pymunk.moment_for_poly(o.mass_kg, o.vertices))
            body = pymunk.Body(o.mass_kg, moment)
        body.position = (o.pose.x, o.pose.y)
        body.angle = o.pose.theta
        shape = (pymunk.Circle(body, o.radius_m) if o.radius_m
                 else pymunk.Poly(body, o.vertices))
        shape.friction = 0.5
        self.space.add(body, shape)
        obj = SimObject(o, body, shape)
        if not o.fixed:
            pivot = pymunk.PivotJoint(self.ground, body, (0, 0), (0, 0))
            gear = pymunk.GearJoint(self.ground, body, 0.0, 1.0)
            for j in (pivot, gear):
                j.max_bias = 0.0            # friction: resists motion, never restores
            self.space.add(pivot, gear)
            obj.friction = (pivot, gear)
            if o.hinge is not None:
                hinge = pymunk.PivotJoint(self.ground, body, o.hinge)
                self.space.add(hinge)
            self._set_friction(obj, moving=False)
        return obj

    def _add_robot(self, start: Pose2D) -> None:
        r = self.rspec
        self.robot = pymunk.Body(r.mass_kg, pymunk.moment_for_circle(r.mass_kg, 0, r.radius_m))
        self.robot.position = (start.x, start.y)
        self.robot.angle = start.theta
        ring = pymunk.Circle(self.robot, r.radius_m)
        ring.friction = 0.3
        ring.filter = pymunk.ShapeFilter(group=1)       # the laser does not see the robot
        self.ring = ring
        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.control.position = self.robot.position
        self.control.angle = start.theta          # the gear holds the robot to this
        pivot = pymunk.PivotJoint(self.control, self.robot, (0, 0), (0, 0))
        pivot.max_bias, pivot.max_force = 0.0, r.traction_n
        gear = pymunk.GearJoint(self.control, self.robot, 0.0, 1.0)
        gear.error_bias, gear.max_bias = 0.0, 4.0
        gear.max_force = r.traction_n * r.radius_m
        self.space.add(self.robot, ring, self.control, pivot, gear)

    def _set_friction(self, obj: SimObject, moving: bool) -> None:
        o = obj.spec
        if not moving and obj.resting and o.hinge is None:
            return                  # a resting object's limits depend on nothing that changed
        obj.resting = not moving
        mu = o.mu_dynamic if moving else o.mu_static
        pivot, gear = obj.friction
        if o.hinge is not None:
            # a hinged wing: the hinge carries it; only a little damping in the turn
            pivot.max_force = 0.0
            gear.max_force = o.hinge_damping_nm_s * max(abs(obj.body.angular_velocity), 0.1)
            return
        gyration = math.sqrt(obj.body.moment / obj.body.mass)
        full = mu * o.mass_kg * G
        v = obj.body.velocity.length
        spin = abs(obj.body.angular_velocity) * gyration
        # one friction budget shared by sliding and turning (an ellipse-like limit
        # surface): a sliding object turns easily, a resting one resists both fully
        share = 0.5 if v + spin < 1e-4 else spin / (v + spin)
        pivot.max_force = full * max(0.1, 1.0 - share) if moving else full
        gear.max_force = full * gyration * (max(0.1, share) if moving else 1.0)

    # -- driving
    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        """The wheels' command, clipped to the platform's limits."""
        r = self.rspec
        self.cmd = (float(np.clip(v_m_s, -r.v_max, r.v_max)),
                    float(np.clip(omega_rad_s, -r.omega_max, r.omega_max)))

    @property
    def robot_pose(self) -> Pose2D:
        p = self.robot.position
        return Pose2D(p.x, p.y, self.robot.angle)

    def foam_pose(self) -> Pose2D:
        """The foam frame in the world: the rod's inner edge ahead of the robot's centre."""
        r = self.robot_pose
        off = self.rspec.rod_offset_m
        return Pose2D(r.x + off * math.cos(r.theta), r.y + off * math.sin(r.theta), r.theta)

    # -- the floor under the base
    def _over_drop(self, pts: np.ndarray) -> np.ndarray:
        on = np.zeros(len(pts), bool)
        xy = pts.tolist()               # a few points: plain floats beat numpy's overhead
        for d, (x0, y0, x1, y1) in zip(self.drops, self._drop_boxes, strict=True):
            near = [x0 <= x <= x1 and y0 <= y <= y1 for x, y in xy]
            if any(near):               # most steps no point is near any drop
                near = np.array(near)
                on[near] |= inside_polygon(pts[near], d)
        return on

    def _wheel_points(self) -> np.ndarray:
        r = self.robot_pose
        c, s = math.cos(r.theta), math.sin(r.theta)
        return np.array([[r.x - s * WHEEL_Y_M, r.y + c * WHEEL_Y_M],      # left, right
                         [r.x + s * WHEEL_Y_M, r.y - c * WHEEL_Y_M]])

    def cliffs(self) -> frozenset[str]:
        """The cliff sensors that look down into a drop."""
        if not self.drops:
            return frozenset()
        r = self.robot_pose
        d = CLIFF_RADIUS_SHARE * self.rspec.radius_m
        names = list(CLIFF_BEARINGS)
        pts = np.array([[r.x + d * math.cos(r.theta + CLIFF_BEARINGS[n]),
                         r.y + d * math.sin(r.theta + CLIFF_BEARINGS[n])] for n in names])
        return frozenset(n for n, on in zip(names, self._over_drop(pts), strict=True) if on)

    def wheel_drops(self) -> frozenset[str]:
        """The wheels hanging: over a drop, or lifted."""
        over = self._over_drop(self._wheel_points()) if self.drops else (False, False)
        return frozenset({n for n, on in zip(("left", "right"), over, strict=True) if on}
                         | self.lifted)

    # -- stepping
    def step(self, dt_s: float | None = None) -> None:
        dt = dt_s or self.dt
        r = self.rspec
        v, w = self.vel
        tv, tw = self.cmd
        if self.stuck or self.lifted:
            v = w = tv = tw = 0.0
        v += float(np.clip(tv - v, -r.accel * dt, r.accel * dt))
        w += float(np.clip(tw - w, -r.alpha * dt, r.alpha * dt))
        self.vel = (v, w)
        th = self.robot.angle
        self.control.velocity = (v * math.cos(th), v * math.sin(th))
        self.control.angular_velocity = w
        self._foam_forces()
        for obj in self.objects.values():
            if obj.friction is not None and not obj.fallen:
                moving = obj.body.velocity.length > 1e-3 or abs(obj.body.angular_velocity) > 1e-2
                self._set_friction(obj, moving)
        self.space.step(dt)
        self.t += dt
        self.wheel_m = (self.wheel_m[0] + (v - w * WHEEL_Y_M) * dt,
                        self.wheel_m[1] + (v + w * WHEEL_Y_M) * dt)
        if self.drops and not self.stuck and self._over_drop(self._wheel_points()).any():
            self.stuck = True           # a wheel fell in: no traction from here on
        for hook in tuple(self._step_hooks):
            hook(self)

    def _foam_forces(self) -> None:
        """Each rod sample's spring on the object it touches, and back on the robot."""
        fp = self.foam_pose()
        c, s = math.cos(fp.theta), math.sin(fp.theta)
        # only what can reach the rod: a bounding circle within the rod's own
        reach = math.hypot(self.foam.length_m / 2, self.foam.width_m)
        live = []
        for o in self.objects.values():
            if not o.fallen:
                px, py = o.body.position
                if math.hypot(px - fp.x, py - fp.y) < reach + o.reach_m:
                    live.append(o)
        shapes = [self.in_foam_frame(o, fp) for o in live]
        if not shapes:
            self.reading = FoamReading(self.s, np.zeros(len(self.s)))
            return
        depth, which = intrusion(self.foam, self.s, shapes)
        for k, obj in enumerate(live):
            if obj.spec.face_stiffness_n_m:
                m = which == k
                obj.face_m = self._face_give(depth[m], obj.spec.face_stiffness_n_m)
                depth[m] = np.maximum(depth[m] - obj.face_m, 0.0)
        press = self.law.pressure(depth / self.foam.width_m) * (depth > 0)
        per = press * self.foam.height_m * FOAM_SPACING_M             # N per sample
        forces: dict[str, float] = {}
        for k, obj in enumerate(live):
            m = which == k
            f = float(per[m].sum())
            forces[obj.spec.id] = f
            obj.foam_force_n = f
            if f <= 0:
                self._last_spring[obj.spec.id] = 0.0
                continue
            # the push's centre along the rod, on the rod's outer face
            y = float(np.sum(self.s[m] * per[m]) / f)
            x = self.foam.width_m - float(np.sum(depth[m] * per[m]) / f)
            at = (fp.x + c * x - s * y, fp.y + s * x + c * y)
            rate = (f - self._last_spring.get(obj.spec.id, 0.0)) / self.dt
            self._last_spring[obj.spec.id] = f
            f = max(0.0, f + self.foam_tau * rate)
            push = (c * f, s * f)
            tip = obj.spec.tip_force_n()
            if tip is not None and f > tip and obj.fell_at_s is None:
                self._fall(obj, (c, s))
                continue
            if obj.body.body_type == pymunk.Body.DYNAMIC:
                obj.body.apply_force_at_world_point(push, at)
            self.robot.apply_force_at_world_point((-push[0], -push[1]), at)
        self.reading = FoamReading(self.s, np.minimum(depth, self.foam.width_m), forces)

    def _face_give(self, depth: np.ndarray, k_n_m: float) -> float:
        """A sprung face's give c (m) under the rod reaching ``depth`` (m) into it: the
        foam's force at depth - c equals k c (bisection: one rises, the other falls)."""
        def foam_n(c: float) -> float:
            d = np.maximum(depth - c, 0.0)
            return float((self.law.pressure(d / self.foam.width_m) * (d > 0)).sum()
                         * self.foam.height_m * FOAM_SPACING_M)
        lo, hi = 0.0, float(depth.max(initial=0.0))
        if hi <= 0:
            return 0.0
        for _ in range(30):
            c = 0.5 * (lo + hi)
            lo, hi = (c, hi) if foam_n(c) > k_n_m * c else (lo, c)
        return 0.5 * (lo + hi)

    @staticmethod
    def in_foam_frame(obj: SimObject, fp: Pose2D) -> Circle | Polygon:
        """The object's footprint seen from the foam frame ``fp`` (a world pose), m."""
        c, s = math.cos(fp.theta), math.sin(fp.theta)

        def to_foam(px: float, py: float) -> tuple[float, float]:
            dx, dy = px - fp.x, py - fp.y
            return c * dx + s * dy, -s * dx + c * dy
        if isinstance(obj.shape, pymunk.Circle):
            x, y = to_foam(*obj.body.position)
            return Circle(x, y, obj.shape.radius)
        pts = [to_foam(*obj.body.local_to_world(v)) for v in obj.shape.get_vertices()]
        return Polygon(np.array(pts))

    def _fall(self, obj: SimObject, towards: tuple[float, float]) -> None:
        """It tips over ``towards`` (a world unit vector, the push): off the floor, out of
        the physics."""
        obj.fallen = True
        obj.fell_at_s = self.t
        obj.fell_towards = towards
        self.space.remove(obj.body, obj.shape, *obj.body.constraints)

    def put_back(self) -> None:
        """Every object back where the scene has it, at rest, standing (a fallen one
        stands up again): the world as built, the robot where it is."""
        for oid, obj in list(self.objects.items()):
            if not obj.fallen:
                self.space.remove(obj.body, obj.shape, *obj.body.constraints)
            self.objects[oid] = self._add_object(obj.spec)
        self._last_spring.clear()

    def touching(self) -> list[tuple[str, str]]:
        """What the robot's body (its ring, not the foam) touches now: ("wall", "") for a
        wall or a map's occupied cell, ("object", id) for an object."""
        by_shape = {id(o.shape): oid for oid, o in self.objects.items() if not o.fallen}
        out = []
        for info in self.space.shape_query(self.ring):
            if not info.contact_point_set.points:
                continue
            oid = by_shape.get(id(info.shape))
            out.append(("object", oid) if oid is not None else ("wall", ""))
        return out

    def add_map_walls(self, grid) -> int:
        """The occupied cells of an occupancy grid (map_server map) as static boxes, one
        per horizontal run of cells (far fewer shapes than cells); returns how many."""
        occ = grid.state == CellState.OCCUPIED
        res = grid.resolution
        n = 0
        a = grid.origin[2]
        for row in range(occ.shape[0]):
            line = np.r_[0, occ[row].astype(np.int8), 0]
            edges = np.flatnonzero(np.diff(line))
            for c0, c1 in zip(edges[0::2], edges[1::2], strict=True):
                x0, y0 = grid.cell_to_world(row, c0)
                x1, y1 = grid.cell_to_world(row, c1 - 1)
                cx, cy = (float(x0) + float(x1)) / 2, (float(y0) + float(y1)) / 2
                half_len, half_w = (c1 - c0) * res / 2, res / 2
                ca, sa = math.cos(a), math.sin(a)
                corners = [(cx + ca * u - sa * v, cy + sa * u + ca * v)
                           for u, v in ((-half_len, -half_w), (half_len, -half_w),
                                        (half_len, half_w), (-half_len, half_w))]
                box = pymunk.Poly(self.ground, corners)
                box.friction = 0.6
                self.space.add(box)
                n += 1
        return n

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.dt))):
            self.step()
