"""User-facing errors: each names the thing, the place and the rule.

The CLI and the service catch :class:`RobotAppError` and report its text; anything else
is a bug and keeps its traceback.
"""


class RobotAppError(Exception):
    """Bad input from a file, a port or a user, with a message fit to show as it is."""


class ConfigError(RobotAppError):
    """A configuration file is missing, malformed or out of range."""


class MapError(RobotAppError):
    """A map file (YAML or image) cannot be loaded or saved."""


class PlanningError(RobotAppError):
    """A planning query cannot be answered (bad start or goal, no route)."""
