"""The Hokuyo URG-04LX laser scanner: SCIP 2.0 protocol, driver, emulator."""
