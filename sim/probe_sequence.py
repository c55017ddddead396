"""Rendered probe sequences: the robot drives slowly straight at an object, pushes it,
stops and waits, as the camera sees it, for testing the scene tracking and the tag
segmenter on known phases.

A scripted, quasi-static push (the simulator's rigid-body physics is another module):
the foam's force is the rod physics of :mod:`sim.foam_rod` at each frame's
geometry. A free object stays put until that force reaches its static friction, then
slides at the depth where the rod holds its dynamic friction, drifting and turning per
metre pushed as given; a fixed one never moves; a sprung face (a cushion) shares the
approach with the foam so that both forces agree; a tippable one falls (fades out with
blur) when the force passes its tipping force; a door wing keeps swinging away for a while
after the platform stops. The platform stops on the probe's stop conditions (SPEC section
7): densification, its push capability, or farther than the rod's width past contact.

Coordinates: the world is the robot's start frame (x ahead); the foam frame rides on the
platform, which drives along +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from robot_app.perception.camera import Camera
from robot_app.perception.foam import Foam
from robot_app.perception.tag_acquisition import stop_rule
from sim.foam_camera import Scene, SceneObject, Truth, deform, render
from sim.foam_rod import Circle, Polygon


@dataclass(frozen=True)
class ProbeBody:
    """An object to probe, its footprint in the world at the start (m) and its physics:
    forces N, stiffness N/m, drift m/m, rotation rad/m, coasting s."""

    look: SceneObject
    static_friction_n: float = 5.0
    dynamic_friction_n: float = 4.5
    fixed: bool = False
    stiffness_n_m: float | None = None      # a sprung face: deformable
    tip_force_n: float | None = None        # falls over beyond this
    drift: float = 0.0
    rotation_rad_per_m: float = 0.0
    coast_s: float = 0.0                    # keeps moving after the platform stops


@dataclass
class ProbeRun:
    """The frames and what really happened: per frame its time (s), the platform's pose
    (x, y, theta in the world) and the rod's truth; the true tag values."""

    frames: list[np.ndarray] = field(default_factory=list)
    t_s: list[float] = field(default_factory=list)
    platform: list[tuple[float, float, float]] = field(default_factory=list)
    truth: list[Truth] = field(default_factory=list)
    true_tag: dict = field(default_factory=dict)


def _in_foam(obj: SceneObject, px: float) -> SceneObject:
    """``obj`` (world) seen from the foam frame of a platform at (px, 0, 0)."""
    return obj.moved(-px, 0.0)


def _force(foam: Foam, obj: SceneObject) -> tuple[float, Truth]:
    t = deform(foam, Scene(objects=(obj,)))
    return float(sum(t.object_force_n.values())), t


def _gap_for_force(foam: Foam, obj: SceneObject, px: float, force_n: float) -> float:
    """How far (m) to move ``obj`` along x so that the rod holds ``force_n`` (bisection)."""
    lo, hi = -0.02, 0.02
    for _ in range(18):
        mid = 0.5 * (lo + hi)
        if _force(foam, _in_foam(obj.moved(mid, 0.0), px))[0] > force_n:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def simulate_probe(cam: Camera, foam: Foam, body: ProbeBody, *, speed_m_s: float = 0.04,
                   fps: float = 20.0, push_capability_n: float = 20.0,
                   settle_s: float = 1.2, max_s: float = 8.0, scene: Scene | None = None,
                   substeps: int = 4, render_frames: bool = True) -> ProbeRun:
    """Drive at ``body`` from the start, push, stop on a stop condition, wait ``settle_s``.
    The physics takes ``substeps`` steps per frame (a stiff contact builds up fast)."""
    base = scene or Scene()
    run = ProbeRun()
    st = _State(obj=body.look)
    n_sub = 1 if body.stiffness_n_m else substeps
    dt = 1.0 / fps / n_sub
    k = 0
    while k / fps <= max_s:
        pushing = st.stopped_at is None
        for i in range(n_sub if k else 1):
            _step(foam, body, st, (k - 1) / fps + (i + 1) * dt if k else 0.0,
                  dt if k else 0.0, speed_m_s, push_capability_n)
        t = k / fps
        run.t_s.append(t)
        run.platform.append((st.px, 0.0, 0.0))
        run.truth.append(st.truth)
        st.frame_forces.append((t, float(sum(st.truth.object_force_n.values()))
                                if st.truth is not None else 0.0, st.sliding, pushing))
        if render_frames:
            shown = () if st.view.opacity <= 0 else (_in_foam(st.view, st.px),)
            run.frames.append(render(cam, foam, replace(base, objects=shown,
                                                        floor_pose=(st.px, 0.0, 0.0),
                                                        seed=base.seed + k))[0])
        k += 1
        if st.stopped_at is not None and t - st.stopped_at >= settle_s:
            break
    run.true_tag = _true_tag(body, st)
    return run


@dataclass
class _State:
    obj: SceneObject                  # world pose, as it moves
    view: SceneObject | None = None   # as drawn (a sprung face pushed in, a fall fading)
    px: float = 0.0
    contact_px: float | None = None
    sliding: bool = False
    stopped_at: float | None = None
    fall_at: float | None = None
    moved_m: float = 0.0
    face_m: float = 0.0
    max_force: float = 0.0
    foam_at_max: float = 0.0
    platform_at_max: float = 0.0
    sliding_forces: list[float] = field(default_factory=list)
    truth: Truth | None = None
    frame_forces: list[tuple] = field(default_factory=list)   # (t, force, sliding, stop)

    def __post_init__(self) -> None:
        self.view = self.obj


def _step(foam: Foam, body: ProbeBody, st: _State, t: float, dt: float, speed: float,
          capability_n: float) -> None:
    """One physics step of ``dt`` (s) ending at time ``t`` (s), platform at ``speed``."""
    ds = speed * dt
    if st.stopped_at is None:
        st.px += ds
        if st.sliding:
            st.obj = st.obj.moved(ds, body.drift * ds, body.rotation_rad_per_m * ds)
            st.moved_m += ds
    elif body.coast_s > 0 and st.sliding:
        # a door wing swings on, away from the rod, slowing to rest
        rest = max(0.0, 1.0 - (t - st.stopped_at) / body.coast_s)
        st.obj = st.obj.moved(ds * rest, 0.0, 0.0)
    if st.fall_at is not None:
        st.truth = deform(foam, Scene())
        fade = min(1.0, (t - st.fall_at) / 0.15)
        st.view = replace(st.obj, opacity=1.0 - fade, blur_px=6.0 * fade + 0.5)
        if st.stopped_at is None and _stop(foam, st.truth, 0.0, st.px - st.contact_px,
                                           capability_n, True):
            st.stopped_at = t
        return
    st.view = st.obj
    if body.stiffness_n_m and st.contact_px is not None:
        st.face_m = _face_share(foam, st.obj, st.px, body.stiffness_n_m)
        st.view = st.obj.moved(st.face_m, 0.0)
    force, st.truth = _force(foam, _in_foam(st.view, st.px))
    if st.contact_px is None and force > 0.05:
        st.contact_px = st.px
    if st.contact_px is not None and not st.sliding and force > st.max_force:
        st.max_force = force
        st.platform_at_max = st.px - st.contact_px
        st.foam_at_max = st.platform_at_max - st.face_m
    if body.tip_force_n is not None and force >= body.tip_force_n:
        st.fall_at = t
    elif (not body.fixed and not st.sliding and body.stiffness_n_m is None
          and st.stopped_at is None and force >= body.static_friction_n):
        # broken loose: it jumps ahead to where the rod holds the dynamic friction
        st.sliding = True
        jump = max(0.0, _gap_for_force(foam, st.obj, st.px, body.dynamic_friction_n))
        st.obj = st.obj.moved(jump, body.drift * jump, body.rotation_rad_per_m * jump)
        st.moved_m += jump
        st.view = st.obj
        force, st.truth = _force(foam, _in_foam(st.obj, st.px))
    if st.sliding and st.stopped_at is None:
        st.sliding_forces.append(force)
    if st.stopped_at is None and st.contact_px is not None and _stop(
            foam, st.truth, force, st.px - st.contact_px, capability_n,
            st.fall_at is not None):
        st.stopped_at = t


def _face_share(foam: Foam, obj: SceneObject, px: float, k_n_m: float) -> float:
    """A sprung face's compression c (m): the rod's force at the approach left to it
    equals k c (bisection on c)."""
    lo, hi = 0.0, 0.05
    for _ in range(18):
        c = 0.5 * (lo + hi)
        f = _force(foam, _in_foam(obj.moved(c, 0.0), px))[0]
        if f > k_n_m * c:
            lo = c
        else:
            hi = c
    return 0.5 * (lo + hi)


def _stop(foam: Foam, truth: Truth | None, force: float, past_contact_m: float,
          capability_n: float, fell: bool) -> bool:
    """The probe's one stop rule, on the ground truth. A fall is the perception's to
    notice: the platform drives on to its travel budget."""
    dense = truth is not None and np.max(truth.delta_m) / foam.width_m >= foam.strain_range[1]
    return stop_rule(bool(dense), force, past_contact_m, False, capability_n,
                     foam.width_m) is not None


def _true_tag(body: ProbeBody, st: _State) -> dict:
    slid = st.sliding
    fell = st.fall_at is not None
    # forces as the camera's frames sample them (a peak between frames is not seen)
    before = [f for _, f, sl, push in st.frame_forces if not sl and push]
    during = [f for _, f, sl, push in st.frame_forces if sl and push]
    return {
        "static_friction_n": round(max(before), 4) if st.contact_px is not None else None,
        "dynamic_friction_n": round(float(np.mean(during)), 4) if during else None,
        "deformability": (round(1.0 - st.foam_at_max / st.platform_at_max, 4)
                          if st.platform_at_max > 0 else None),
        "deceleration_s": body.coast_s if slid else None,
        "drift": body.drift if slid else None,
        "rotation_rad_per_m": body.rotation_rad_per_m if slid else None,
        "fixed": not slid and not fell,
        "fall": fell,
    }


def box(id_: str, x_m: float, y_m: float, depth_m: float, width_m: float,
        **look) -> SceneObject:
    """A box whose near face is ``x_m`` ahead of the world origin, ``width_m`` wide."""
    h = width_m / 2
    return SceneObject(id_, Polygon(np.array([[x_m, y_m - h], [x_m, y_m + h],
                                              [x_m + depth_m, y_m + h],
                                              [x_m + depth_m, y_m - h]])), **look)


def disc(id_: str, x_m: float, y_m: float, r_m: float, **look) -> SceneObject:
    """A round object whose nearest point is ``x_m`` ahead of the world origin."""
    return SceneObject(id_, Circle(x_m + r_m, y_m, r_m), **look)


def start_gap(foam: Foam) -> float:
    """Where an object's near face starts (m from the platform): just out of view ahead."""
    return foam.width_m + 0.11



def drive_frames(cam: Camera, foam: Foam, *, speed_m_s: float = 0.05, turn_rad_s: float = 0.0,
                 seconds: float = 2.0, fps: float = 20.0, scene: Scene | None = None,
                 floor_change_at_s: float | None = None,
                 new_floor: dict | None = None) -> tuple[list[np.ndarray], list[tuple]]:
    """Frames of the robot driving over the floor along an arc (no object), the floor
    changing (another colour and texture) at ``floor_change_at_s``; and the true
    platform poses (x, y, theta) per frame."""
    base = scene or Scene()
    changed = replace(base, **(new_floor or {"floor_colour": (90, 120, 150),
                                             "floor_texture": "checker",
                                             "floor_texture_scale_m": 0.02}))
    frames, poses = [], []
    x = y = th = 0.0
    for k in range(int(round(seconds * fps)) + 1):
        if k:
            ds, dth = speed_m_s / fps, turn_rad_s / fps
            x += ds * np.cos(th + dth / 2)
            y += ds * np.sin(th + dth / 2)
            th += dth
        sc = changed if floor_change_at_s is not None and k / fps >= floor_change_at_s else base
        frames.append(render(cam, foam, replace(sc, floor_pose=(x, y, th),
                                                seed=base.seed + k))[0])
        poses.append((x, y, th))
    return frames, poses
