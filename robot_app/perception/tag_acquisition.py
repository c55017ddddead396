"""Haptic-tag acquisition (SPEC section 7): an online segmenter of a probe.

Fed frame by frame with the foam's contacts and forces, the platform's odometry and the
scene tracking, it cuts the probe into phases by events and measures each phase:

- ``contact``: the rod starts to deform. Phase (a): static friction HF = the largest
  force; deformability HD = 1 - (foam compression) / (platform travel), both taken when
  the compression is largest (linear compression: a rigid object gives 0).
- ``motion``: the deformation stays or falls while the platform keeps moving (the object
  gave way), judged over a stretch of driving rather than of time, so at any probe speed.
  Phase (b): dynamic friction HF' = mean force; drift HS = sideways shift of the
  contact's centre per metre pushed; rotation HR = the object's turn per metre pushed.
- ``stopped``: the platform stands still. Phase (c): deceleration HI = how long the object
  goes on moving by itself.
- stop conditions, for the behaviour to stop the platform: ``densification`` (strain past
  the calibration), ``force_limit`` (the platform's push capability), ``moved_past_width``
  (farther than the rod's width past contact: the object is movable), each an event the
  first time it holds; :meth:`TagSegmenter.stop_reason` is the rule itself, frame by
  frame, and the one place it is written.
- ``fall`` (the object's track was lost at once and the foam no longer felt it within
  two frames, or the force vanished while pushing and stayed gone) and
  ``textureless`` (the object shows no features: the tag rests on forces alone).

A phase that never happened leaves its properties undefined (None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from robot_app.haptic_tag import HapticTag
from robot_app.perception.foam import Contact
from robot_app.perception.scene_tracking import ObjectStep


def stop_rule(densified: bool, force_n: float, past_contact_m: float, fell: bool,
              capability_n: float, width_m: float) -> str | None:
    """The probe's stop rule (SPEC section 7), once for every caller: "densification"
    (the strain reached the foam's densification), "capability" (``force_n`` at least
    ``capability_n``, N), "moved_past_width" (the platform ``past_contact_m`` beyond
    where the contact began, more than the rod's ``width_m``, m), "fall", in that order;
    None while pushing should go on. The segmenter applies it to what it perceives; a
    simulator driving a platform by ground truth applies it to the truth."""
    if densified:
        return "densification"
    if force_n >= capability_n:
        return "capability"
    if past_contact_m > width_m:
        return "moved_past_width"
    if fell:
        return "fall"
    return None


#: a frame where the platform moved slower than this share of its median speed through
#: the contact is one where it was stopping: the foam's reading lags behind it there
MOVING_SHARE = 0.5

@dataclass(frozen=True)
class ProbeParams:
    """Thresholds: forces N, lengths m, times s."""

    push_capability_n: float = 20.0
    width_m: float = 0.02              # the rod's width: the probe's travel budget
    contact_force_n: float = 0.05
    motion_travel_m: float = 0.0025    # the rod steady over this much driving: motion
    steady_delta_m: float = 2e-4       # the deformation "does not grow" within this
    still_speed_m_s: float = 0.002     # the platform is stopped below this
    object_still_m: float = 2e-4       # the object's step per frame below this: at rest
    fall_force_drop: float = 0.2       # the force falls below this share in one frame


@dataclass(frozen=True)
class Event:
    name: str
    t_s: float


@dataclass
class _Sample:
    t: float
    travel: float           # platform travel since the start (m)
    force: float
    delta: float            # the main contact's peak deformation (m)
    centre: float | None    # the main contact's centre along the rod (m)
    turned: float | None = None   # the object's turn since its tracking began (rad)
    shift: tuple[float, float] | None = None   # the object's step since the last frame (m)
    xy: tuple[float, float] = (0.0, 0.0)       # the platform's position (m)
    odometry: bool = True   # the step to here is the wheels' odometry, not the camera's


#: the share of the platform's travel the object must be seen to go along for the rod's
#: steady deformation to count as motion (where the object's features are followed)
MOTION_OBJECT_SHARE = 0.4
#: frames after a lost track within which the force must go for it to be a fall
LOST_CONFIRM_FRAMES = 2
#: the least evidence a tag stands on: frames in contact and platform travel (m) from
#: the touch to the stop; a probe with less is refused as a failure, not a measurement
MIN_FRAMES = 3
MIN_TRAVEL_M = 0.001
#: after the motion event, the force rising past this many times the motion's own (and
#: at least MOTION_REVOKE_N above it) while the platform drives means the object had not
#: given way: what looked like motion was a touch that did not grow (an object's
#: edge nearing the rod's, a light touch before the real one)
MOTION_REVOKE_GAIN = 2.0
MOTION_REVOKE_N = 0.5


@dataclass
class TagSegmenter:
    """Feed :meth:`update` every frame; :meth:`tag` at the end."""

    params: ProbeParams = field(default_factory=ProbeParams)

    def __post_init__(self) -> None:
        self.events: list[Event] = []
        self.samples: list[_Sample] = []
        self._last_pose: tuple[float, float] | None = None
        self._travel = 0.0
        self._t_contact: float | None = None
        self._t_motion: float | None = None
        self._motion_force = 0.0           # the mean force over the motion's window (N)
        self._t_stopped: float | None = None
        self._t_object_rest: float | None = None
        self._contact_travel = 0.0
        self._contact_xy = (0.0, 0.0)
        self._c_over = False               # the platform moved again after its stop
        self._object_moved_in_c = False
        self._primitives: list[str] = []
        self._textureless_frames = 0
        self._object_frames = 0
        self._prev_force = 0.0
        self._drop_at: float | None = None
        self._drop_from = 0.0
        # a sudden loss of the object's track: when, the force before it, frames since
        self._lost_at: float | None = None
        self._lost_from = 0.0
        self._lost_frames = 0
        self._speed = 0.0
        # the latest frame, for the stop rule
        self._force_now = 0.0
        self._dense_now = False
        self._xy_now: tuple[float, float] = (0.0, 0.0)

    # -- feeding
    def _emit(self, name: str, t: float) -> None:
        if not any(e.name == name for e in self.events):
            self.events.append(Event(name, round(t, 4)))

    def has(self, name: str) -> bool:
        return any(e.name == name for e in self.events)

    def update(self, t_s: float, platform_xy: tuple[float, float], contacts: list[Contact],
               contact_centres: list[float] | None = None, saturated: bool = False,
               primitive: str | None = None, object_step: ObjectStep | None = None,
               from_odometry: bool = True) -> None:
        """One frame: its time (s), the platform's position (m), the foam's
        contacts (forces N) with their centres along the rod (m; None for a contact
        whose place along the rod cannot be told, one over an end of it), whether any strain is
        past the calibration (the main contact's own ``saturated`` counts too), the main
        contact's primitive kind and the object's step. The main contact is the one with
        the largest force. ``from_odometry``: the platform's step to this position is
        the wheels' odometry (the camera's ego-motion could not measure it)."""
        p = self.params
        if self._last_pose is not None:
            step = math.dist(self._last_pose, platform_xy)
            dt = t_s - self.samples[-1].t if self.samples else 0.0
            self._speed = step / dt if dt > 0 else 0.0
            self._travel += step
        self._last_pose = platform_xy
        force = float(sum(c.force_n for c in contacts))
        main = max(range(len(contacts)), key=lambda i: contacts[i].force_n) if contacts else None
        delta = contacts[main].peak_delta_m if main is not None else 0.0
        centre = (contact_centres[main] if main is not None and contact_centres else None)
        om = object_step.motion if object_step is not None else None
        self._force_now, self._xy_now = force, platform_xy
        self._dense_now = bool(saturated or (main is not None and contacts[main].saturated))
        self.samples.append(_Sample(t_s, self._travel, force, delta, centre,
                                    object_step.turned_rad if om else None,
                                    (om.dx_m, om.dy_m) if om else None,
                                    platform_xy, from_odometry))

        if self._t_contact is None:
            if force > p.contact_force_n:
                self._t_contact = t_s
                self._contact_travel = self._travel
                self._contact_xy = platform_xy
                self._emit("contact", t_s)
            self._prev_force = force
            return
        if object_step is not None:
            self._object_frames += 1
            self._textureless_frames += object_step.textureless
            if self._textureless_frames >= 3:
                self._emit("textureless", t_s)
            if object_step.lost and self._t_stopped is None and self._lost_at is None:
                self._lost_at, self._lost_from, self._lost_frames = t_s, self._prev_force, 0
        if self._lost_at is not None:
            # a lost track is a fall only once the foam no longer holds the object: a
            # force still there means the tracking, not the object, went (glare, blur)
            if force < max(p.contact_force_n, p.fall_force_drop * self._lost_from):
                self._emit("fall", self._lost_at)
                self._lost_at = None
            else:
                self._lost_frames += 1
                if self._lost_frames >= LOST_CONFIRM_FRAMES:
                    self._lost_at = None
        moving = self._speed > p.still_speed_m_s
        # the force vanished while the platform drove on, and stays gone on the next
        # frame with the platform still driving (a platform stopping frees a door too)
        if self._drop_at is not None:
            # ... unless the camera still follows the object moving off (a door wing
            # swinging away): then it did not fall
            followed = (object_step is not None and object_step.motion is not None
                        and not object_step.lost and not object_step.textureless)
            if moving and force < p.fall_force_drop * self._drop_from and \
                    not self.has("stopped") and not followed:
                self._emit("fall", self._drop_at)
            self._drop_at = None
        elif (self._prev_force > 4 * p.contact_force_n
              and force < p.fall_force_drop * self._prev_force
              and moving and not self.has("stopped")):
            self._drop_at, self._drop_from = t_s, self._prev_force
        self._prev_force = force
        if self._t_motion is not None and self._t_stopped is None and moving:
            self._check_motion(force)
        if primitive and self._t_motion is None:
            self._primitives.append(primitive)

        if self._t_motion is None and self._t_stopped is None:
            self._detect_motion(t_s)
        # stop conditions, as events the first time they hold (travel past the width only
        # while pushing: backing off after the stop passes the touch point again)
        dense, capable, past = self._conditions()
        if dense:
            self._emit("densification", t_s)
        if capable:
            self._emit("force_limit", t_s)
        if past and not self.has("stopped"):
            self._emit("moved_past_width", t_s)
        # the platform stopped
        if self._t_stopped is None and not moving and self._travel > self._contact_travel:
            self._t_stopped = t_s
            self._emit("stopped", t_s)
        elif self._t_stopped is not None and moving and not self._c_over:
            # the platform drives again (backing off): phase (c) is over, and the object's
            # apparent motion from now on is the platform's own
            self._c_over = True
            if self._t_object_rest is None:
                self._t_object_rest = t_s
        elif self._t_stopped is not None and not self._c_over and object_step is not None \
                and object_step.motion is not None:
            m = object_step.motion
            if math.hypot(m.dx_m, m.dy_m) > p.object_still_m:
                self._object_moved_in_c = True
                self._t_object_rest = None
            elif self._t_object_rest is None:
                self._t_object_rest = t_s

    def _conditions(self) -> tuple[bool, bool, bool]:
        """Stop conditions (a), (b), (c) of SPEC section 7 on the latest frame."""
        p = self.params
        # how far past the touch the platform is (not the path: backing off comes back)
        past = math.dist(self._contact_xy, self._xy_now) > p.width_m
        return self._dense_now, self._force_now >= p.push_capability_n, past

    def stop_reason(self) -> str | None:
        """Which stop condition of the probe (SPEC section 7) holds on the latest frame, or
        None: the platform should stop pushing when this is not None. The one home of the
        probe's stop rule; in this order, the first that holds:

        - ``"densification"``, condition (a): the strain reached the foam's densification.
          Decided from what :meth:`update` receives, no strain is recomputed here: the main
          contact's ``Contact.saturated``, which :func:`robot_app.perception.foam.contacts`
          sets when some strain ``delta / width_m`` in the region is above the top of the
          calibrated ``strain_range`` (the plateau ends there and the foam densifies; the
          force read beyond is not valid), or the frame's ``saturated`` argument (the
          caller's verdict; :class:`~robot_app.perception.probe.ProbeSession` passes
          "any contact saturated").
        - ``"capability"``, condition (b): the total force (all contacts) is at least
          ``params.push_capability_n``, what the platform can push. (Its event is named
          ``force_limit``.)
        - ``"moved_past_width"``, condition (c): the platform is more than
          ``params.width_m`` (the rod's width) from where the contact began, straight-line
          odometry distance: the object gave way and the force is its friction.
        - ``"fall"``: the ``fall`` event fired (the object's track was lost at once, or the
          force vanished while pushing); it holds from then on.

        (a) and (b) mean the object is fixed for this platform; (c) means it is movable.
        (a) to (c) are judged on the latest frame alone (backing off clears (c)); their
        events come from the same test, the first time each holds after the contact frame
        (``moved_past_width`` only before the platform stops). Before the contact
        event nothing holds (None). ``stopped`` (the platform stands still) is an event,
        not a stop condition: it is what follows a stop."""
        if self._t_contact is None:
            return None
        p = self.params
        return stop_rule(self._dense_now, self._force_now,
                         math.dist(self._contact_xy, self._xy_now), self.has("fall"),
                         p.push_capability_n, p.width_m)

    @property
    def in_contact(self) -> bool:
        """The rod touches something on the latest frame (total force above
        ``params.contact_force_n``)."""
        return self._force_now > self.params.contact_force_n

    def _detect_motion(self, t: float) -> None:
        """Over the last ``motion_travel_m`` of driving (whatever the speed) the rod did not
        give more: the object moves since that stretch began."""
        p = self.params
        now = self.samples[-1].travel
        j = next((k for k in range(len(self.samples) - 1, -1, -1)
                  if now - self.samples[k].travel >= p.motion_travel_m), None)
        if j is None or len(self.samples) - j < 3 or self.samples[j].t < self._t_contact:
            return
        window = self.samples[j:]
        if max(s.delta for s in window) - window[0].delta > p.steady_delta_m:
            return
        # the rod's steadiness is half the evidence: the camera must also see the object
        # go with the rod, where it can follow it (a misread deformation alone would
        # make a fixed object movable). The camera rides on the platform, which drives
        # along the foam's x: an object going with the rod stands still in the image,
        # a fixed one comes towards it by the platform's travel
        steps = [s.shift for s in window[1:] if s.shift is not None]
        driven = now - window[0].travel
        if len(steps) >= max(2, (len(window) - 1) // 2):
            dx, dy = np.sum(steps, axis=0)
            if math.hypot(driven + dx, dy) < MOTION_OBJECT_SHARE * driven:
                return
        self._t_motion = window[0].t
        self._motion_force = float(np.mean([s.force for s in window]))
        self._emit("motion", window[0].t)

    def _check_motion(self, force: float) -> None:
        """Withdraw the motion when the force climbs well past the motion's while the
        platform drives on; the contact then starts where that climb began."""
        base = self._motion_force
        if force <= max(MOTION_REVOKE_GAIN * base, base + MOTION_REVOKE_N):
            return
        k = len(self.samples) - 1
        while k > 0 and self.samples[k - 1].force > 1.5 * base + self.params.contact_force_n:
            k -= 1
        start = self.samples[max(k - 1, 0)]
        self._t_contact = start.t
        self._contact_travel = start.travel
        self._contact_xy = start.xy
        self._t_motion = None
        self._primitives = []
        self.events = [Event("contact", round(start.t, 4)) if e.name == "contact" else e
                       for e in self.events if e.name not in ("motion", "moved_past_width")]

    # -- the result
    def _evidence(self) -> tuple[int, float, float]:
        """Frames in contact, the platform's travel (m) from the touch to the stop, and
        how much of that travel rests on the wheels' odometry alone (m)."""
        end = self._t_stopped if self._t_stopped is not None else math.inf
        inside = [s for s in self.samples if self._t_contact <= s.t <= end]
        if not inside:
            return 0, 0.0, 0.0
        odometry = sum(q.travel - p_.travel for p_, q in zip(inside, inside[1:], strict=False)
                       if q.odometry)
        return len(inside), inside[-1].travel - inside[0].travel, odometry

    @property
    def refused(self) -> str | None:
        """Why this probe gives no tag (no contact, too little evidence), or None."""
        if self._t_contact is None:
            return "no contact"
        frames, travel, _ = self._evidence()
        if frames < MIN_FRAMES or travel < MIN_TRAVEL_M:
            return (f"too little evidence: {frames} frames and {travel * 1000:.1f} mm of "
                    f"travel in contact (at least {MIN_FRAMES} and {MIN_TRAVEL_M * 1000:g} mm)")
        return None

    def tag(self, primitive: str | None = None) -> HapticTag:
        """The tag of this probe (one exploration; a probe without contact is a failure),
        measured phase by phase between the events."""
        if self.refused is not None:
            return HapticTag(explorations=1, failures=1)
        frames, travel, odometry = self._evidence()
        fell = self.has("fall")
        moved = self._t_motion is not None and not fell
        end_a = self._t_motion if self._t_motion is not None else math.inf
        a = [s for s in self.samples if self._t_contact <= s.t <= end_a]
        hf = max(s.force for s in a)
        # deformability up to where the rod was compressed most (linear compression): of
        # the platform's travel, how much the rod took, as the slope of the compression
        # over the travel fitted to every frame from the first touch while the platform
        # still drove on (up to the motion, not into it: the object may have moved within
        # that frame). Two frames alone carry their tracking noise, and the one where the
        # platform has just stopped carries the foam's lag behind it.
        a = [s for s in a if s.t < end_a] or a[:1]
        k = max(range(len(a)), key=lambda i: a[i].delta)
        a = a[:k + 1]
        platform = a[-1].travel - a[0].travel
        rate = [(q.travel - p_.travel) / max(q.t - p_.t, 1e-9)
                for p_, q in zip(a, a[1:], strict=False)]
        cruise = float(np.median(rate)) if rate else 0.0
        moving = [a[0]] + [q for q, v in zip(a[1:], rate, strict=False)
                           if v > MOVING_SHARE * cruise]
        if platform <= 1e-3:
            hd = 0.0 if a[-1].delta > 0 else None
        elif len(moving) >= 3 and np.ptp([q.travel for q in moving]) > 1e-3:
            slope = float(np.polyfit([q.travel for q in moving],
                                     [q.delta for q in moving], 1)[0])
            hd = float(np.clip(1.0 - slope, 0.0, 1.0))
        else:
            hd = float(np.clip(1.0 - (a[-1].delta - a[0].delta) / platform, 0.0, 1.0))
        hf2 = hs = hr = hi = None
        stop = self._t_stopped if self._t_stopped is not None else math.inf
        b = [s for s in self.samples if end_a <= s.t <= stop]
        if moved and len(b) >= 2:
            # the first and the last frame of (b) hold the break-away and the stop
            core = b[1:-1] if len(b) >= 4 else b
            hf2 = float(np.mean([s.force for s in core]))
            pushed = b[-1].travel - b[0].travel
            # the sideways shift per metre: the slope of the contact's place along the rod
            # over the travel, fitted to every frame (a push over the rod's width is a
            # few cm, so the two ends alone would be mostly their tracking noise)
            tc = [(s.travel, s.centre) for s in b if s.centre is not None]
            if len(tc) >= 3 and pushed > 1e-3 and np.ptp([t for t, _ in tc]) > 1e-3:
                hs = abs(float(np.polyfit(*np.array(tc).T, 1)[0]))
            elif len(tc) >= 2 and pushed > 1e-3:
                hs = abs(tc[-1][1] - tc[0][1]) / pushed
            # the turn per metre: the slope of the object's turn over the platform's
            # travel through (b), fitted to every frame (two ends alone carry their noise)
            tv = [(s.travel, s.turned) for s in b if s.turned is not None]
            if not self.textureless and pushed > 1e-3 and len(tv) >= 3:
                x, y = np.array(tv).T
                if np.ptp(x) > 1e-3:
                    hr = float(np.polyfit(x, y, 1)[0])
        if moved and self._t_stopped is not None:
            rest = self._t_object_rest if self._object_moved_in_c else self._t_stopped
            hi = max(0.0, (rest if rest is not None else self.samples[-1].t) - self._t_stopped)
        kinds = self._primitives
        prim = primitive or (max(set(kinds), key=kinds.count) if kinds else None)
        return HapticTag(static_friction_n=hf, dynamic_friction_n=hf2, deceleration_s=hi,
                         drift=hs, deformability=hd, rotation_rad_per_m=hr, primitive=prim,
                         fixed=not moved and not fell, fall=fell, explorations=1,
                         failures=0, frames=frames, travel_m=travel,
                         odometry_travel_m=odometry)

    @property
    def textureless(self) -> bool:
        return self._object_frames > 0 and self._textureless_frames >= 0.5 * self._object_frames
