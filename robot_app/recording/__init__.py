"""Seeing the robot: its channels (Foxglove schemas) recorded as MCAP and served live."""
