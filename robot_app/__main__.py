"""`python -m robot_app` is the same as the `robot-app` console script."""

from robot_app.cli import main

raise SystemExit(main())
