"""The simulator: the foam rod's physics, the camera renderer, the world, simulated drivers."""
