"""The platform's travel through a probe: the camera's ego-motion from the floor beside
the rod, the wheels' odometry where the camera cannot measure it.

Wheels slip against what they push; the floor does not. From the first touch on (the
tag measures nothing before it), each frame's step is the ego-motion
(:class:`~robot_app.perception.scene_tracking.EgoMotion`) from the floor patches less
what the touched object may hide of them (:func:`hidden_floor`, whatever its height and
depth); where the floor left in view gives no motion (a big face filling the view ahead,
a floor without texture) the step is the odometry's, and says so. While the wheels stand
still, so does the platform.

The camera's travel is trusted only once it has agreed with the wheels while they
were far from slipping (the rod pressed with less than ``UNLOADED_SHARE`` of what the
platform can push: wheels slip near their traction's limit, not before), over the first
millimetres the platform drives, where the object is farthest and hides the least (and,
if it did not agree there, once more over the first millimetres after the touch, with
what the object hides left out): a floor that is not where the configuration puts it
(``[scene] floor_drop_m``), or frames whose floor does not move with the platform, give
another scale, and such a probe keeps the odometry's travel throughout (``scale_note``
says why). Once it agreed, the ego-motion rests until the touch (it costs as much as
the foam's tracking).
"""

from __future__ import annotations

import math

from robot_app.perception.camera import Camera
from robot_app.perception.foam import Contact, Foam
from robot_app.perception.primitives import Primitive
from robot_app.perception.scene_tracking import (
    PATCH_INSET_PX,
    EgoMotion,
    SceneParams,
    hidden_floor,
)

#: an object's span across (m) is taken this much wider than its contact on either side
#: when judging what of the floor it may hide (a face seldom ends where the rod stops
#: feeling it)
OCCLUDER_MARGIN_M = 0.02
#: the object's hidden floor is made again when its face comes this much nearer or its
#: contact this much wider (m)
OCCLUDER_UPDATE_M = 0.003
#: an odometry step this short (m) is the wheels standing still
STANDSTILL_M = 1e-6
#: the rod pressed with less than this share of the platform's push capability: the
#: wheels are far from their traction's limit and do not slip
UNLOADED_SHARE = 0.5
#: the camera's travel must agree with the odometry's within this share over this much
#: unloaded travel (m) before it counts (wheel odometry's own noise is some 5 % over it)
SCALE_TOLERANCE = 0.2
SCALE_CHECK_M = 0.005


class PlatformTravel:
    """Feed :meth:`touch` each frame's main contact, before :meth:`step`, every frame."""

    def __init__(self, cam: Camera, foam: Foam, scene: SceneParams | None = None,
                 push_capability_n: float = 20.0) -> None:
        self.cam = cam
        self.unloaded_n = UNLOADED_SHARE * push_capability_n
        self.foam = foam
        self.scene = scene or SceneParams()
        self.ego = EgoMotion(cam, foam.length_m, self.scene, foam.width_m)
        self.hidden = None                  # uint8 mask: the floor the object may hide
        self.occluder: tuple[float, float, float] | None = None    # face x, span y1, y2
        self._touched = False
        self._pose: tuple[float, float, float] | None = None    # x, y m, heading rad
        self._odo: tuple[float, float, float] | None = None
        #: frames whose step came from the camera, and from the odometry (the wheels
        #: standing still count as neither)
        self.ego_frames = 0
        self.odometry_frames = 0
        #: the camera's travel over the odometry's while unloaded, once judged; whether
        #: it agreed (None: not yet judged), and why not
        self.scale_ratio: float | None = None
        self.verified: bool | None = None
        self.scale_note: str | None = None
        self._free = [0.0, 0.0]         # unloaded travel so far: the camera's, the wheels'

    def touch(self, main: Contact, prim: Primitive | None, last: int) -> None:
        """This frame's main contact (and its primitive; ``last`` the snake's last point
        index): the ego-motion's steps count from now on, and the floor the object may
        hide is kept up to date: its face at the contact's deepest point, its span the
        contact's (a circle's own), wider by a margin, unbounded past an end of the rod
        it reaches."""
        if not self._touched and self.verified is not None:
            # it rested since it was judged: start afresh; judged against before the
            # touch, it is judged once more from here, the object's hidden floor left out
            # (an object near the rod may have covered the floor as the platform came)
            self.ego.reset()
            if not self.verified:
                self.verified, self.scale_ratio, self.scale_note = None, None, None
                self._free = [0.0, 0.0]
        self._touched = True
        front = self.foam.width_m - main.peak_delta_m
        y1, y2 = main.s1_m - OCCLUDER_MARGIN_M, main.s2_m + OCCLUDER_MARGIN_M
        if prim is not None and prim.kind == "circle":
            cy, r = prim.params["centre"][1], prim.params["radius_m"]
            y1, y2 = min(y1, cy - r - OCCLUDER_MARGIN_M), max(y2, cy + r + OCCLUDER_MARGIN_M)
        if main.i0 <= 0:
            y1 = -math.inf
        if main.i1 >= last:
            y2 = math.inf
        old = self.occluder
        if old is not None and front > old[0] - OCCLUDER_UPDATE_M \
                and y1 > old[1] - OCCLUDER_UPDATE_M and y2 < old[2] + OCCLUDER_UPDATE_M:
            return
        if old is not None:
            front, y1, y2 = min(front, old[0]), min(y1, old[1]), max(y2, old[2])
        self.occluder = (front, y1, y2)
        # grown by the flow's half window: it must not take in the object's foot either
        self.hidden = hidden_floor(self.cam, self.scene.floor_drop_m, front, y1, y2,
                                   PATCH_INSET_PX)

    def step(self, image, odometry_xy: tuple[float, float], heading_rad: float | None,
             force_n: float = 0.0) -> tuple[tuple[float, float], bool]:
        """The platform's position (m, in the odometry's frame) after this frame, and
        whether its step to here was the odometry's; ``force_n`` is the rod's on this
        frame (N). Without ``heading_rad`` the odometry's axes are taken as the
        platform's at the start."""
        # checked against the wheels first, then from the touch on; not if it failed
        run = self.verified is not False and (self._touched or self.verified is None)
        ego = self.ego.update(image, self.hidden) if run else None
        th = 0.0 if heading_rad is None else heading_rad
        if self._pose is None:
            self._pose = self._odo = (odometry_xy[0], odometry_xy[1], th)
            return (odometry_xy[0], odometry_xy[1]), True
        x, y, ph = self._pose
        ox, oy, oth = self._odo
        self._odo = (odometry_xy[0], odometry_xy[1], th)
        dx, dy = odometry_xy[0] - ox, odometry_xy[1] - oy
        if math.hypot(dx, dy) <= STANDSTILL_M and abs(th - oth) <= 1e-6:
            # the wheels stood still: so did the platform (wheels slip when they turn);
            # the camera would only add its noise
            return (x, y), False
        if ego is not None and ego.inliers < self.scene.min_features:
            ego = None
        if ego is not None:
            self._judge(ego, math.hypot(dx, dy), force_n)
        if ego is not None and self.verified and self._touched:
            # ego-motion is in the platform's frame of the previous frame
            c, s = math.cos(ph), math.sin(ph)
            x, y = x + c * ego.dx_m - s * ego.dy_m, y + s * ego.dx_m + c * ego.dy_m
            ph += ego.dtheta_rad
            self.ego_frames += 1
            from_odometry = False
        else:
            # the odometry's step (in its own frame, which ours shares), turned by how far
            # our heading has come off its own
            turn = ph - oth if heading_rad is not None else 0.0
            c, s = math.cos(turn), math.sin(turn)
            x, y = x + c * dx - s * dy, y + s * dx + c * dy
            ph += th - oth
            self.odometry_frames += 1
            from_odometry = True
        self._pose = (x, y, ph)
        return (x, y), from_odometry

    def _judge(self, ego, odometry_m: float, force_n: float) -> None:
        """Add an unloaded step to the comparison of the camera's travel with the
        wheels', and judge it once there is enough."""
        if self.verified is not None or force_n >= self.unloaded_n:
            return
        self._free[0] += math.hypot(ego.dx_m, ego.dy_m)
        self._free[1] += odometry_m
        if self._free[1] < SCALE_CHECK_M * (1 - 1e-9):      # (sums of float steps)
            return
        self.scale_ratio = self._free[0] / self._free[1]
        self.verified = abs(self.scale_ratio - 1.0) <= SCALE_TOLERANCE
        if not self.verified:
            self.scale_note = (f"the camera's floor moved {self.scale_ratio:.2f} times the "
                               f"wheels' travel while they could not slip: its scale is "
                               f"unknown (is [scene] floor_drop_m right, does the floor show "
                               f"texture, is it in view?); the odometry measured this "
                               f"probe's travel")
