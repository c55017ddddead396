"""The Kobuki (TurtleBot 2) base: protocol, odometry, driver, emulator."""
