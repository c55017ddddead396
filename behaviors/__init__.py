"""Behaviours: what each state of the robot's state machine does, one small module per
state or family of states. :data:`BEHAVIORS` is what the machine's table names."""

from behaviors.base import Behavior
from behaviors.boot import Boot
from behaviors.explore import Explore, Goto, Record, Select
from behaviors.fault import Fault
from behaviors.idle import Idle
from behaviors.mapping import Mapping
from behaviors.navigate import Follow, Navigate, PlanRoute, Recover
from behaviors.probe import Approach, Contact, Motion, Probe, Retreat, Stop
from behaviors.push import Align, Clear, GotoContact, Push, Pushing
from behaviors.shutdown import Shutdown
from behaviors.teleop import Manual, Teleop

BEHAVIORS: dict[str, type[Behavior]] = {
    "boot": Boot,
    "idle": Idle,
    "teleop": Teleop,
    "manual": Manual,
    "mapping": Mapping,
    "navigate": Navigate,
    "plan_route": PlanRoute,
    "follow": Follow,
    "recover": Recover,
    "push": Push,
    "goto_contact": GotoContact,
    "align": Align,
    "pushing": Pushing,
    "clear": Clear,
    "explore": Explore,
    "select": Select,
    "goto_probe": Goto,
    "probe": Probe,
    "approach": Approach,
    "contact": Contact,
    "motion": Motion,
    "stop": Stop,
    "retreat": Retreat,
    "record": Record,
    "fault": Fault,
    "shutdown": Shutdown,
}

__all__ = ["BEHAVIORS", "Behavior"]
