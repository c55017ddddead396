"""robot_app: firmware of a mobile robot with a visuo-haptic foam sensor."""

__version__ = "0.1.0"
