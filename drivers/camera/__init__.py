"""The USB camera (OpenCV, V4L2), and the same code path on video files and images."""
