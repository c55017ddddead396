"""Shared fixtures: the ``../shared`` test data (skipped with a reason when absent) and
small synthetic maps built in the tests."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import pytest

from robot_app.planning.grid import CellState, OccupancyGrid

REPO = Path(__file__).resolve().parent.parent
SHARED = Path(os.environ.get("ROBOT_APP_SHARED", REPO.parent / "shared"))
SKIP_SHARED = (f"shared test data not found at {SHARED} (a user's clone has no ../shared; "
               f"set ROBOT_APP_SHARED to point at it)")


def shared_path(*parts: str) -> Path:
    """A path under ../shared, or skip the test with a clear reason."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(SKIP_SHARED if not SHARED.exists() else f"{p} is missing")
    return p


def shared_map_yamls() -> list[Path]:
    return sorted(SHARED.glob("maps/*/*.yaml")) if SHARED.exists() else []


def shared_ipa_images() -> list[Path]:
    return sorted(SHARED.glob("segmentation_maps/*.png")) if SHARED.exists() else []


def shared_params(paths: list[Path]) -> list:
    """Parameters for a test over shared files: the files, or one skipped parameter that
    says why when ../shared is absent."""
    if paths:
        return paths
    return [pytest.param(None, marks=pytest.mark.skip(reason=SKIP_SHARED), id="no-shared")]


def room_grid(width_m: float, height_m: float, res: float = 0.05,
              wall_m: float = 0.1) -> np.ndarray:
    """A trivalent state array: free room with walls all round."""
    h, w = int(round(height_m / res)), int(round(width_m / res))
    state = np.full((h, w), CellState.FREE, dtype=np.uint8)
    k = max(1, int(round(wall_m / res)))
    state[:k, :] = state[-k:, :] = CellState.OCCUPIED
    state[:, :k] = state[:, -k:] = CellState.OCCUPIED
    return state


def fill_m(state: np.ndarray, x0: float, y0: float, x1: float, y1: float, value: int,
           res: float = 0.05) -> None:
    """Fill a rectangle given in metres (origin at the lower-left corner, y up)."""
    h = state.shape[0]
    c0, c1 = int(round(x0 / res)), int(round(x1 / res))
    r0, r1 = h - int(round(y1 / res)), h - int(round(y0 / res))
    state[max(r0, 0):r1, max(c0, 0):c1] = value


def grid_of(state: np.ndarray, res: float = 0.05, origin=(0.0, 0.0, 0.0)) -> OccupancyGrid:
    return OccupancyGrid.from_state(state, res, origin, source="<test>")


@functools.cache
def cached_nav(path: str, radius: float = 0.18):
    """Navigation graph of a shared map, built once per test session."""
    from robot_app.planning.mapio import load_any
    from robot_app.planning.navgraph import GraphParams, build_nav_graph

    return build_nav_graph(load_any(path), GraphParams(radius_m=radius))


#: test files whose tests take a minute or more of one core: run first, so that on two
#: workers (``make test``) neither is left with a long one at the end
LONG_FIRST = ("test_experiment.py", "test_explore_resume.py", "test_process_sim.py",
              "test_slam.py", "test_candidates.py")


def pytest_collection_modifyitems(session, config, items) -> None:
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
