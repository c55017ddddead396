"""What the physics says of one probe: the ground truth a probe's tag is checked against.

:class:`ProbeTruth` is a world step hook. It watches one object and the base's command
while something (the firmware's probe behaviour) probes it, and reads the truth from the
physics, not from the camera: the largest force before the object moved (static
friction), the mean force while it slid under the push (dynamic friction), how long it
kept moving after the platform stopped (deceleration), the share of the platform's travel
the object's face took up at the largest force (deformability), its turn per metre
pushed, and whether it stayed fixed or fell. The push is over when the base is first
commanded to anything but forward after the contact: the prober's own stop.
"""

from __future__ import annotations

import math

import numpy as np

from sim.world import World

CONTACT_N = 0.05              # the rod touches the object above this force (N)
MOVED_M = 5e-4                # the object has moved once this far from where it stood (m)
MOVING_M_S = 2e-3             # the object is still moving above this speed (m/s)


class ProbeTruth:
    """Call with the world after each physics step (``world.add_step_hook(truth)``);
    :meth:`tag` gives the truth as the documented ``true_tag.json`` fields."""

    def __init__(self, world: World, object_id: str) -> None:
        if object_id not in world.objects:
            raise KeyError(object_id)
        self.object_id = object_id
        obj = world.objects[object_id]
        self.home = obj.body.position
        self.contact_pose = None
        self.delta_at_contact = 0.0
        self.moved_at: float | None = None
        self.stopped_at: float | None = None
        self.max_before = 0.0
        self.deform_at_max = 0.0
        self.sliding: list[float] = []
        self.last_move_t: float | None = None
        self.turn_from = None             # (object's angle, platform pose) as it moves
        self.turn_to = None               # the same when the push stops

    def __call__(self, world: World) -> None:
        obj = world.objects[self.object_id]
        f = world.reading.force_n.get(self.object_id, 0.0)
        pose = world.robot_pose
        pushing = world.cmd[0] > 0.0
        if self.contact_pose is None:
            if f <= CONTACT_N:
                return
            self.contact_pose = pose
            self.delta_at_contact = float(np.max(world.reading.delta_m))
        pos = obj.body.position
        if self.moved_at is None and (pos - self.home).length > MOVED_M:
            self.moved_at = world.t
            self.turn_from = (obj.body.angle, pose)
        if self.stopped_at is None and not pushing:
            self.stopped_at = world.t
            self.turn_to = (obj.body.angle, pose)
        if self.moved_at is None:
            if f > self.max_before:
                travel = math.dist((self.contact_pose.x, self.contact_pose.y), (pose.x, pose.y))
                squeezed = float(np.max(world.reading.delta_m)) - self.delta_at_contact
                self.deform_at_max = max(0.0, 1.0 - squeezed / travel) if travel > 1e-3 \
                    else 0.0
            self.max_before = max(self.max_before, f)
        elif self.stopped_at is None:
            self.sliding.append(f)
        if obj.body.velocity.length > MOVING_M_S and not obj.fallen:
            self.last_move_t = world.t

    def tag(self, world: World) -> dict:
        """static_friction_n, dynamic_friction_n, deceleration_s, deformability,
        rotation_rad_per_m, fixed, fall (null where the probe did not show it)."""
        obj = world.objects[self.object_id]
        slid = bool(self.sliding) and not obj.fallen
        rotation = None
        if slid and self.turn_from is not None and self.turn_to is not None:
            (a0, p0), (a1, p1) = self.turn_from, self.turn_to
            pushed = math.dist((p0.x, p0.y), (p1.x, p1.y))
            rotation = round((a1 - a0) / pushed, 4) if pushed > 1e-3 else None
        decel = None
        if slid and self.stopped_at is not None:
            decel = round(max(0.0, (self.last_move_t or self.stopped_at) - self.stopped_at), 3)
        return {"static_friction_n": round(self.max_before, 4),
                "dynamic_friction_n": round(float(np.mean(self.sliding)), 4) if slid else None,
                "deceleration_s": decel, "deformability": round(self.deform_at_max, 4),
                "rotation_rad_per_m": rotation,
                "fixed": self.moved_at is None and not obj.fallen, "fall": bool(obj.fallen)}
