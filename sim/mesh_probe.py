"""Probe recordings made with the mesh renderer (:mod:`sim.mesh_camera`): the robot
drives straight at an object at a constant speed, pushes it, stops and waits, written
as the documented probe folder (camera.toml, foam.toml, probe.toml, frames/*.png,
frames.csv, odometry.csv) for ``robot-app tag``.

The push is its own quasi-static script, not :mod:`sim.probe_sequence`: the object stays
put until the rod's force (the rig's indentation model) reaches its static friction,
then slides with the platform at the indentation where the rod holds its dynamic
friction, drifting sideways and turning per metre pushed; a fixed one never moves and the
platform stops at its push capability; a sprung object gives way by force / stiffness; a
tippable one falls away out of view when the force reaches its tipping force; a swinging
one (a door wing) coasts on for a while after the platform stops, slowing to rest. The
platform stops when it is farther than the rod's width past the first touch, at its
capability, or, after a fall, at the same travel. Lengths m, forces N, times s.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2

from sim import mesh_camera as mc


@dataclass(frozen=True)
class Body:
    """An object to probe: its look at the start (foam frame, the platform at rest) and
    its physics."""

    look: mc.Cylinder | mc.Block
    static_friction_n: float = 5.0
    dynamic_friction_n: float = 4.5
    fixed: bool = False
    stiffness_n_m: float | None = None
    tip_force_n: float | None = None
    drift: float = 0.0                   # sideways m per m pushed
    rotation_rad_per_m: float = 0.0
    coast_s: float = 0.0                 # how long it keeps moving after the stop


@dataclass
class Recording:
    """What the frames show and what really happened."""

    t_s: list[float] = field(default_factory=list)
    platform_m: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    object_m: list[tuple[float, float, float]] = field(default_factory=list)
    true_tag: dict = field(default_factory=dict)


def table_one(rig: mc.Rig, gap_m: float = 0.012) -> dict[str, Body]:
    """Objects like the paper's Table I (its forces, drift, coasting; a sprung stool, a
    tipping cleaner, a vase turned as it is pushed), each ``gap_m`` (m) beyond the idle
    rod at the start, in front of its middle."""
    w = rig.rod_width_m
    x0 = w + gap_m

    def block(name, depth, width, colour, y=0.0, height=0.5):
        return mc.Block(x0 + depth / 2, y, depth, width, height, 0.0, colour, name)

    def cyl(name, r, colour, y=0.0, height=0.5):
        return mc.Cylinder(x0 + r, y, r, height, colour, name)
    return {
        "pc_tower": Body(block("pc_tower", 0.45, 0.2, (40, 40, 46)), 15.3, 15.3, fixed=True),
        "stool": Body(block("stool", 0.04, 0.12, (40, 95, 150)), 8.1, 7.5,
                      stiffness_n_m=60000.0, drift=0.03),
        "paper_bin": Body(cyl("paper_bin", 0.12, (60, 60, 150)), 1.5, 1.4, drift=0.03),
        "door": Body(block("door", 0.04, 0.3, (120, 160, 190)), 2.8, 2.6, drift=0.1,
                     coast_s=0.6),
        # a small vase: its top in view, which shows its turn (a tall one's wall alone
        # shows a turn as a shift)
        "vase": Body(cyl("vase", 0.05, (160, 120, 60), y=0.01, height=0.12), 0.6, 0.6,
                     drift=0.3, rotation_rad_per_m=-3.0),
        "cleaner": Body(cyl("cleaner", 0.06, (50, 50, 200)), 5.0, 4.0, tip_force_n=1.3),
    }


def _moved(t: mc.Cylinder | mc.Block, dx: float, dy: float, dyaw: float):
    return replace(t, x_m=t.x_m + dx, y_m=t.y_m + dy, yaw_rad=t.yaw_rad + dyaw)


def _force(rig: mc.Rig, thing) -> float:
    return mc.indentation(rig, (thing,)).force_n


def _depth_for(rig: mc.Rig, thing, force_n: float) -> float:
    """How far (m) ``thing`` must come towards the robot to take ``force_n``."""
    return mc.depth_for_force(rig, lambda d: _moved(thing, -d, 0.0, 0.0), force_n, 0.08)


def record(rig: mc.Rig, body: Body, folder: str | Path, *, look: mc.Look | None = None,
           speed_m_s: float = 0.04, fps: float = 30.0, push_capability_n: float = 16.0,
           settle_s: float = 1.5, lead_s: float = 0.4, max_s: float = 6.0) -> Recording:
    """Simulate the probe and write its folder; returns what really happened."""
    look = look or mc.Look()
    folder = Path(folder)
    (folder / "frames").mkdir(parents=True, exist_ok=True)
    rig.write_calibration(folder)
    (folder / "probe.toml").write_text(f"push_capability_n = {push_capability_n}\n"
                                       f"speed_m_s = {speed_m_s}\n")
    rec = Recording()
    dt = 1.0 / fps
    # the object's own offset in the world (x, y, yaw) and its sprung face's give
    ox = oy = oyaw = 0.0
    give = 0.0
    state = "rest"                          # rest, sliding, tipping, fallen
    fall_at = stop_at = touch_at = None
    coast_v = 0.0
    travel = -speed_m_s * lead_s            # the platform's travel; the frames start idle
    first = True
    k = 0
    while k * dt <= max_s:
        t = k * dt
        moving = stop_at is None
        if not first and moving:
            travel += speed_m_s * dt
        plat = max(travel, 0.0)
        rel = None
        if state == "tipping":
            state = "fallen"
        elif state != "fallen":
            # where the object is relative to the rod (the foam frame rides on the platform)
            x_off = ox - plat + give
            f = _force(rig, _moved(body.look, x_off, oy, oyaw))
            level = None
            if body.tip_force_n is not None and f >= body.tip_force_n:
                # it starts to tip over its edge, pressed at its tipping force this frame
                level, state, fall_at = body.tip_force_n, "tipping", t
            elif not body.fixed and moving and (state == "sliding"
                                                or f >= body.static_friction_n):
                # it breaks away at its static friction, then slides at its dynamic one
                level = body.static_friction_n if state == "rest" else body.dynamic_friction_n
                state = "sliding"
            if level is not None:
                target = -_depth_for(rig, _moved(body.look, 0.0, oy, oyaw), level)
                if x_off < target:
                    step = target - x_off
                    ox += step
                    if state == "sliding":
                        oy += body.drift * step
                        oyaw += body.rotation_rad_per_m * step
            if body.stiffness_n_m:
                give = _force(rig, _moved(body.look, ox - plat + give, oy, oyaw)) \
                    / body.stiffness_n_m
            rel = _moved(body.look, ox - plat + give, oy, oyaw)
        if stop_at is not None and body.coast_s and state == "sliding":
            # a swinging wing goes on away from the rod, slowing to rest in coast_s
            since = t - stop_at
            v = coast_v * max(0.0, 1.0 - since / body.coast_s)
            ox += v * dt
            oy += body.drift * v * dt
            rel = _moved(body.look, ox - plat + give, oy, oyaw)
        force = 0.0 if rel is None else _force(rig, rel)
        if touch_at is None and force > 0.02:
            touch_at = plat
        if moving and touch_at is not None and (
                plat - touch_at > rig.rod_width_m or force >= push_capability_n):
            stop_at, coast_v = t, speed_m_s
        shown = () if rel is None else (rel,)
        if state == "fallen" and t - fall_at < 3 * dt:
            # falling away: it tips forwards out of the camera's view within three frames
            away = _moved(body.look, ox - plat + 0.05 * (1 + (t - fall_at) / dt) ** 2, oy,
                          oyaw)
            shown = (replace(away, height_m=away.height_m * 0.5),)
        img, _ = mc.render(rig, shown, replace(look, seed=look.seed + k,
                                               floor_shift_m=(plat, 0.0)))
        cv2.imwrite(str(folder / "frames" / f"frame{k:06d}.png"), img)
        rec.t_s.append(t)
        rec.platform_m.append(plat)
        rec.force_n.append(force)
        rec.object_m.append((ox, oy, oyaw))
        first = False
        k += 1
        if stop_at is not None and t - stop_at >= settle_s:
            break
    with open(folder / "frames.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "t_s"])
        for i, t in enumerate(rec.t_s):
            w.writerow([f"frame{i:06d}.png", f"{t:.6f}"])
    with open(folder / "odometry.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "x_m", "y_m", "theta_rad"])
        for t, x in zip(rec.t_s, rec.platform_m, strict=True):
            w.writerow([f"{t:.6f}", f"{x:.7f}", "0", "0"])
    rec.true_tag = {
        "static_friction_n": (push_capability_n if body.fixed else
                              body.tip_force_n if body.tip_force_n is not None
                              else body.static_friction_n),
        "dynamic_friction_n": None if body.fixed or body.tip_force_n is not None
        else body.dynamic_friction_n,
        "deceleration_s": body.coast_s, "drift": body.drift,
        "rotation_rad_per_m": body.rotation_rad_per_m, "fixed": body.fixed,
        "fall": body.tip_force_n is not None}
    return rec
