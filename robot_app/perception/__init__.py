"""Perception: the visuo-haptic sensor (SPEC sections 2-5) and, later, scene motion."""
