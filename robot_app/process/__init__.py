"""How the process talks to the system that runs it (systemd)."""
