"""``teleop.mapping``: the live mapper builds a map while the robot is driven.

Each tick hands the base's feedback to the mapper's odometry track and each new scan to
its graph SLAM; the map's pose becomes the robot's pose. Leaving the state (MAPPING STOP,
or a fault) ray-casts the scans into the current map, which MAP SAVE writes."""

from __future__ import annotations

from dataclasses import replace

from behaviors.base import Behavior
from behaviors.context import Inputs
from drivers.interfaces import Pose2D, between, compose
from robot_app.mapping.live import LiveMapper
from robot_app.mapping.occupancy import build_map
from robot_app.planning.grid import OccupancyGrid


def live_grid(mapper: LiveMapper) -> OccupancyGrid:
    """The occupancy grid of what ``mapper`` has seen so far (its optimised poses)."""
    poses = [p for _, p in mapper.slam.trajectory()]
    return build_map(mapper.scans, poses, free_range_m=mapper.max_range_m)


class Mapping(Behavior):
    def enter(self, now: float) -> None:
        # the map is built in the robot's current map frame (POSE sets it): the mapper
        # sees odometry carried into that frame as it stood when mapping began
        self.frame = self.ctx.pose_offset
        self.ctx.localiser = None
        las = self.ctx.config.laser
        self.ctx.mapper = LiveMapper(self.ctx.laser, self.ctx.base, las.mount_x_m,
                                     las.max_range_m)
        self.ctx.base.led("led2", "orange")
        self.ctx.emit("mapping started")

    def tick(self, now: float, inputs: Inputs) -> str | None:
        mapper = self.ctx.mapper
        fb = inputs.feedback
        if fb is not None:
            mapper.add_feedback(replace(fb, odometry=compose(self.frame, fb.odometry)))
        if inputs.scan is not None and mapper.add(inputs.scan):
            pose = mapper.pose()
            odo = mapper.odometry.at(inputs.scan.t_s)
            if pose is not None and odo is not None:
                # map <- odometry, from the optimised pose of the latest scan
                raw = compose(between(self.frame, Pose2D()), odo)
                self.ctx.pose_offset = compose(pose, between(raw, Pose2D()))
        return None

    def exit(self, now: float) -> None:
        mapper = self.ctx.mapper
        self.ctx.base.led("led2", "off")
        if mapper is not None and mapper.scans:
            fb = self.ctx.base.latest()
            odo = fb.odometry if fb is not None else Pose2D()
            self.ctx.use_map(live_grid(mapper), None, compose(self.ctx.pose_offset, odo))
            self.ctx.emit(f"mapping stopped: {len(mapper.scans)} scans, map "
                          f"{self.ctx.current_map.shape[1]}x{self.ctx.current_map.shape[0]} "
                          f"cells (MAP SAVE NAME=... to keep it)")
        self.ctx.mapper = None
