import numpy as np

from robot_app.planning.demo_map import DEMO_MAP, make_office_map
from robot_app.planning.mapio import load_map


def test_shipped_demo_map_is_what_the_generator_draws():
    shipped = load_map(DEMO_MAP)
    drawn = make_office_map()
    assert np.array_equal(shipped.state, drawn.state)
    assert shipped.resolution == drawn.resolution and shipped.origin == drawn.origin
