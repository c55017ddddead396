"""Behaviors: what each state of the robot's state machine does."""
