"""The robot's hierarchical state machine as data: the states (each with the behaviour
that runs in it), the transitions, and the documented refusals. One table serves the
running machine, the Mermaid diagram and the tests.

Reading the table: a transition whose source is a parent state (``teleop``) applies in
all its children (``teleop.manual``, ``teleop.mapping``). ``dest: None`` is an internal
transition: the event is accepted and handled without leaving the state. Every event
that a state neither takes nor lists in :data:`REFUSALS` is a bug the tests catch.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from transitions.extensions import HierarchicalGraphMachine
from transitions.extensions.nesting import HierarchicalMachine, NestedState

from behaviors import BEHAVIORS

#: The state tree. ``behavior`` names an entry of :data:`behaviors.BEHAVIORS`.
STATES: list[dict[str, Any]] = [
    {"name": "boot", "behavior": "boot",
     "doc": "drivers opening, the store opening; waits for base feedback and a scan"},
    {"name": "idle", "behavior": "idle", "doc": "standing, motors at zero, ready"},
    {"name": "teleop", "behavior": "teleop", "initial": "manual",
     "doc": "driven by DRIVE commands",
     "children": [
         {"name": "manual", "behavior": "manual",
          "doc": "back to idle when the last DRIVE has run out"},
         {"name": "mapping", "behavior": "mapping",
          "doc": "the live mapper builds a map from the laser and odometry"},
     ]},
    {"name": "navigate", "behavior": "navigate", "initial": "plan",
     "doc": "going to a GOTO's goal on the current map",
     "children": [
         {"name": "plan", "behavior": "plan_route",
          "doc": "a route from the localised pose on the cached graphs"},
         {"name": "follow", "behavior": "follow",
          "doc": "pure pursuit along the route, cost-map speed, laser stop zone"},
         {"name": "push", "behavior": "push", "initial": "goto_contact",
          "doc": "a push step: the foam's force watched on every frame",
          "children": [
              {"name": "goto_contact", "behavior": "goto_contact",
               "doc": "to just short of the planned contact, on the push line"},
              {"name": "align", "behavior": "align", "doc": "facing along the push line"},
              {"name": "push", "behavior": "pushing",
               "doc": "straight at the push speed until the push length or the capability"},
              {"name": "clear", "behavior": "clear",
               "doc": "backing off; the map and the graphs take the object's new place, or "
                      "its edges cost infinity after a failed push"},
          ]},
         {"name": "recover", "behavior": "recover",
          "doc": "one recovery action (back up, turn, wait), the laser's view added to "
                 "the map, then plan again; fault after the last"},
     ]},
    {"name": "explore", "behavior": "explore", "initial": "select",
     "doc": "probing candidate objects one by one (EXPLORE, PROBE)",
     "children": [
         {"name": "select", "behavior": "select",
          "doc": "the next object of the queue that has no tag yet"},
         {"name": "goto", "behavior": "goto_probe",
          "doc": "to the probe's start, facing the object"},
         {"name": "probe", "behavior": "probe", "initial": "approach",
          "doc": "the probe session reads every frame; the recording is written",
          "children": [
              {"name": "approach", "behavior": "approach",
               "doc": "at the approach speed, slowing near the object, until contact"},
              {"name": "contact", "behavior": "contact", "doc": "phase (a): pushing"},
              {"name": "motion", "behavior": "motion", "doc": "phase (b): the object moves"},
              {"name": "stop", "behavior": "stop",
               "doc": "phase (c): standing while a coasting object comes to rest"},
              {"name": "retreat", "behavior": "retreat", "doc": "backing off the rod's reach"},
          ]},
         {"name": "record", "behavior": "record",
          "doc": "the tag (or the failure) to the store; G_H takes it"},
     ]},
    {"name": "fault", "behavior": "fault",
     "doc": "motors held at zero until RESET finds every cause gone"},
    {"name": "shutdown", "behavior": "shutdown", "doc": "motors zero, store closed, exit 0"},
]

ALIVE = ["boot", "idle", "teleop", "navigate", "explore", "fault"]

#: Transitions: trigger, source(s), destination (None: internal), conditions (names of
#: model methods), and what it means.
TRANSITIONS: list[dict[str, Any]] = [
    {"trigger": "booted", "source": "boot", "dest": "idle",
     "doc": "base feedback and a laser scan arrived, the store is open"},
    {"trigger": "drive", "source": "idle", "dest": "teleop",
     "doc": "DRIVE from idle starts driving by hand"},
    {"trigger": "drive", "source": "teleop", "dest": None,
     "doc": "DRIVE in teleop sets the new speeds"},
    {"trigger": "drive_done", "source": "teleop.manual", "dest": "idle",
     "doc": "the last DRIVE ran out"},
    {"trigger": "mapping_start", "source": ["idle", "teleop.manual"],
     "dest": "teleop.mapping", "doc": "MAPPING START: a fresh live map"},
    {"trigger": "mapping_stop", "source": "teleop.mapping", "dest": "idle",
     "doc": "MAPPING STOP: the map built so far becomes the current map"},
    {"trigger": "goto", "source": "idle", "dest": "navigate",
     "doc": "GOTO: plan and drive to a goal on the current map"},
    {"trigger": "follow", "source": "navigate.plan", "dest": "navigate.follow",
     "doc": "a plan, or its next step, to drive"},
    {"trigger": "start_push", "source": "navigate.plan", "dest": "navigate.push",
     "doc": "the plan's next step is a push"},
    {"trigger": "at_contact", "source": "navigate.push.goto_contact",
     "dest": "navigate.push.align", "doc": "just short of the contact"},
    {"trigger": "aligned", "source": "navigate.push.align", "dest": "navigate.push.push",
     "doc": "facing along the push line"},
    {"trigger": "pushed", "source": "navigate.push.push", "dest": "navigate.push.clear",
     "doc": "driven the push length: the object is at its target"},
    {"trigger": "push_failed", "source": "navigate.push.push", "dest": "navigate.push.clear",
     "doc": "the force reached the push capability: heavier than its tag said"},
    {"trigger": "cleared", "source": "navigate.push.clear", "dest": "navigate.plan",
     "doc": "backed off, the map updated: plan again from here"},
    {"trigger": "next_step", "source": "navigate.follow", "dest": "navigate.plan",
     "doc": "a step of the plan is done; more follow"},
    {"trigger": "arrived", "source": "navigate.follow", "dest": "idle",
     "doc": "the goal is reached"},
    {"trigger": "blocked", "source": "navigate.follow", "dest": "navigate.recover",
     "doc": "something not in the map stands in the stop zone"},
    {"trigger": "plan_failed", "source": "navigate.plan", "dest": "navigate.recover",
     "doc": "no route from here (the goal unreachable, or the robot too near something)"},
    {"trigger": "retry", "source": "navigate.recover", "dest": "navigate.plan",
     "doc": "the recovery action is done: plan again around what the laser sees"},
    {"trigger": "explore", "source": "idle", "dest": "explore",
     "doc": "EXPLORE or PROBE: a queue of objects to probe"},
    {"trigger": "selected", "source": "explore.select", "dest": "explore.goto",
     "doc": "an object to probe"},
    {"trigger": "explored", "source": "explore.select", "dest": "idle",
     "doc": "the queue is empty"},
    {"trigger": "at_start", "source": "explore.goto", "dest": "explore.probe",
     "doc": "at the probe's start, facing the object"},
    {"trigger": "unreachable", "source": "explore.goto", "dest": "explore.record",
     "doc": "the probe's start cannot be reached: a failed exploration"},
    {"trigger": "contact", "source": "explore.probe.approach", "dest": "explore.probe.contact",
     "doc": "the segmenter's contact: the deformation grows"},
    {"trigger": "motion", "source": "explore.probe.contact", "dest": "explore.probe.motion",
     "doc": "the segmenter's motion: the object moves with the rod"},
    {"trigger": "stop_rule", "source": ["explore.probe.contact", "explore.probe.motion"],
     "dest": "explore.probe.stop",
     "doc": "densification, the push capability, past the rod's width, or a fall"},
    {"trigger": "waited", "source": "explore.probe.stop", "dest": "explore.probe.retreat",
     "doc": "stood long enough to see the object come to rest"},
    {"trigger": "retreated", "source": "explore.probe.retreat", "dest": "explore.record",
     "doc": "backed off: the tag is complete"},
    {"trigger": "probe_failed", "source": "explore.probe", "dest": "explore.record",
     "doc": "no contact, or the camera went silent: a failed exploration"},
    {"trigger": "recorded", "source": "explore.record", "dest": "explore.select",
     "doc": "stored; on to the next"},
    {"trigger": "fault", "source": ALIVE[:5], "dest": "fault",
     "doc": "a safety input, a lost driver, STOP or an internal error"},
    {"trigger": "fault", "source": "fault", "dest": None,
     "doc": "a further cause while in fault is added to the list"},
    {"trigger": "reset", "source": "fault", "dest": "idle", "conditions": ["causes_cleared"],
     "doc": "RESET, once every cause is gone"},
    {"trigger": "shutdown", "source": ALIVE, "dest": "shutdown",
     "doc": "SHUTDOWN, SIGTERM or SIGINT"},
]

#: Every trigger in the table.
EVENTS: list[str] = sorted({t["trigger"] for t in TRANSITIONS})

#: Events a state does not take, and why (the reply a person gets).
REFUSALS: dict[tuple[str, str], str] = {}


def _refuse(states: list[str], events: list[str], why: str) -> None:
    for s in states:
        for e in events:
            REFUSALS[(s, e)] = why


_refuse(["boot"], ["drive", "mapping_start"], "the robot is still booting")
_refuse(["boot", "idle", "teleop.manual", "teleop.mapping"], ["reset"],
        "there is no fault to reset")
_refuse(["boot", "idle", "teleop.manual", "fault"], ["mapping_stop"], "mapping is not running")
_refuse(["boot", "idle", "teleop.mapping", "fault"], ["drive_done"],
        "only a manual drive runs out")
_refuse(["idle", "teleop.manual", "teleop.mapping", "fault"], ["booted"],
        "the robot has booted already")
_refuse(["fault"], ["drive", "mapping_start"], "clear the fault with RESET first")
_refuse(["teleop.mapping"], ["mapping_start"], "mapping is running already")
NAVIGATING = ["navigate.plan", "navigate.follow", "navigate.recover",
              "navigate.push.goto_contact", "navigate.push.align", "navigate.push.push",
              "navigate.push.clear"]
NOT_NAVIGATING = ["boot", "idle", "teleop.manual", "teleop.mapping", "fault"]
_refuse(["boot", "teleop.manual", "teleop.mapping", "fault"] + NAVIGATING, ["goto"],
        "GOTO starts from idle only")
_refuse(NAVIGATING, ["drive", "mapping_start"], "the robot is navigating (STOP first)")
_refuse(NAVIGATING, ["reset"], "there is no fault to reset")
_refuse(NAVIGATING, ["mapping_stop"], "mapping is not running")
_refuse(NAVIGATING, ["drive_done"], "only a manual drive runs out")
_refuse(NAVIGATING, ["booted"], "the robot has booted already")
_NAV_EVENTS = {"follow": ["navigate.plan"], "start_push": ["navigate.plan"],
               "plan_failed": ["navigate.plan"], "next_step": ["navigate.follow"],
               "arrived": ["navigate.follow"], "blocked": ["navigate.follow"],
               "retry": ["navigate.recover"], "at_contact": ["navigate.push.goto_contact"],
               "aligned": ["navigate.push.align"], "pushed": ["navigate.push.push"],
               "push_failed": ["navigate.push.push"], "cleared": ["navigate.push.clear"]}
for _event, _takers in _NAV_EVENTS.items():
    _refuse([s for s in NOT_NAVIGATING + NAVIGATING if s not in _takers], [_event],
            "only its step of a navigation does that")
EXPLORING = ["explore.select", "explore.goto", "explore.probe.approach",
             "explore.probe.contact", "explore.probe.motion", "explore.probe.stop",
             "explore.probe.retreat", "explore.record"]
OTHERS = NOT_NAVIGATING + NAVIGATING
_refuse(EXPLORING, ["goto"], "GOTO starts from idle only")
_refuse(OTHERS[:1] + OTHERS[2:] + EXPLORING, ["explore"], "EXPLORE starts from idle only")
_refuse(EXPLORING, ["drive", "mapping_start"], "the robot is exploring (STOP first)")
_refuse(EXPLORING, ["reset"], "there is no fault to reset")
_refuse(EXPLORING, ["mapping_stop"], "mapping is not running")
_refuse(EXPLORING, ["drive_done"], "only a manual drive runs out")
_refuse(EXPLORING, ["booted"], "the robot has booted already")
_refuse(EXPLORING, list(_NAV_EVENTS), "only navigation does that")
_PHASE_EVENTS = {"selected": ["explore.select"], "explored": ["explore.select"],
                 "at_start": ["explore.goto"], "unreachable": ["explore.goto"],
                 "contact": ["explore.probe.approach"], "motion": ["explore.probe.contact"],
                 "stop_rule": ["explore.probe.contact", "explore.probe.motion"],
                 "waited": ["explore.probe.stop"], "retreated": ["explore.probe.retreat"],
                 "probe_failed": EXPLORING[2:7], "recorded": ["explore.record"]}
for _event, _takers in _PHASE_EVENTS.items():
    _refuse([s for s in OTHERS + EXPLORING if s not in _takers], [_event],
            "only its phase of an exploration does that")
_refuse(["shutdown"], EVENTS, "the robot is shutting down")


class DotState(NestedState):
    """State names joined with '.', so names such as ``teleop.mapping`` read naturally."""

    separator = "."


class RobotMachine(HierarchicalMachine):
    state_cls = DotState


class _DiagramMachine(HierarchicalGraphMachine):
    state_cls = DotState


def events() -> list[str]:
    """Every trigger in the table."""
    return list(EVENTS)


def occupiable_states() -> list[str]:
    """The states the machine can rest in: leaves, and parents without an initial child."""
    def walk(states: list[dict], prefix: str = "") -> list[str]:
        out = []
        for s in states:
            full = prefix + s["name"]
            if not s.get("children") or "initial" not in s:
                out.append(full)
            out += walk(s.get("children", []), full + ".")
        return out
    return walk(STATES)


def state_names(states: list[dict] | None = None, prefix: str = "") -> list[str]:
    """Every state's full dotted name, parents before children."""
    out = []
    for s in STATES if states is None else states:
        name = prefix + s["name"]
        out.append(name)
        out += state_names(s.get("children", []), name + ".")
    return out


def _machine_states(states: list[dict], hooks: Callable[[str], dict] | None,
                    prefix: str = "") -> list[dict]:
    out = []
    for s in states:
        full = prefix + s["name"]
        d: dict[str, Any] = {"name": s["name"]}
        if "initial" in s:
            d["initial"] = s["initial"]
        if hooks is not None:
            d.update(hooks(full))
        if s.get("children"):
            d["children"] = _machine_states(s["children"], hooks, full + ".")
        out.append(d)
    return out


def _machine_transitions(resolve: Callable[[str], Callable] | None) -> list[dict]:
    out = []
    for t in TRANSITIONS:
        d = {k: t[k] for k in ("trigger", "source", "dest")}
        if t.get("conditions"):
            d["conditions"] = [resolve(c) for c in t["conditions"]] if resolve else \
                list(t["conditions"])
        out.append(d)
    return out


def check_table(model: object) -> None:
    """Fail at start-up, not when a transition first fires, if the table names a
    behaviour or a condition that does not exist."""
    problems = []

    def walk(states: list[dict], prefix: str = "") -> None:
        for s in states:
            full = prefix + s["name"]
            cls = BEHAVIORS.get(s.get("behavior", ""))
            if cls is None:
                problems.append(f"state {full}: behaviour {s.get('behavior')!r} is not in "
                                f"behaviors.BEHAVIORS ({', '.join(sorted(BEHAVIORS))})")
            else:
                for method in ("enter", "tick", "exit"):
                    if not callable(getattr(cls, method, None)):
                        problems.append(f"state {full}: behaviour {cls.__name__} has no "
                                        f"{method}()")
            walk(s.get("children", []), full + ".")

    walk(STATES)
    known = set(state_names())
    for t in TRANSITIONS:
        for c in t.get("conditions", []):
            if not callable(getattr(model, c, None)):
                problems.append(f"transition {t['trigger']}: condition {c!r} is not a method "
                                f"of {type(model).__name__}")
        sources = t["source"] if isinstance(t["source"], list) else [t["source"]]
        for s in sources + ([t["dest"]] if t["dest"] else []):
            if s not in known:
                problems.append(f"transition {t['trigger']}: unknown state {s!r}")
    if problems:
        raise RuntimeError("state machine table: " + "; ".join(problems))


def build_machine(model: object, hooks: Callable[[str], Mapping[str, Any]],
                  on_exception: Callable, after_state_change: Callable) -> RobotMachine:
    """The running machine on ``model``; ``hooks(state)`` gives each state's on_enter /
    on_exit callables."""
    check_table(model)
    return RobotMachine(model=model, states=_machine_states(STATES, hooks),
                        transitions=_machine_transitions(lambda c: getattr(model, c)),
                        initial="boot", queued=True, auto_transitions=False,
                        ignore_invalid_triggers=False, send_event=True,
                        on_exception=on_exception,
                        after_state_change=after_state_change)


def mermaid() -> str:
    """The machine as a Mermaid state diagram (no graphviz needed)."""

    class _Model:
        def causes_cleared(self, event: object = None) -> bool:
            return True

    m = _DiagramMachine(model=_Model(), states=_machine_states(STATES, None),
                        transitions=_machine_transitions(None), initial="boot",
                        auto_transitions=False, graph_engine="mermaid",
                        show_conditions=True)
    return m.model.get_graph().draw(None)
