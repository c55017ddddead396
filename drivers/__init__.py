"""Drivers: the camera, the laser scanner and the base, their fakes and emulators."""
