"""Simulation: the foam rod's physics, the camera renderer and (later) the world."""
