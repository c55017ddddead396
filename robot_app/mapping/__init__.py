"""Mapping: laser scans + odometry -> occupancy grid (logs, ray casting; SLAM to come)."""
