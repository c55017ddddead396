"""The experiment's pictures: a pushed object shows at both its places."""

from types import SimpleNamespace

import numpy as np

from robot_app.experiment import Experiment, Trace
from robot_app.render_experiment import pushed_picture
from tests.conftest import grid_of, room_grid


def test_a_long_push_shows_the_object_before_and_after():
    grid = grid_of(room_grid(8.0, 5.0))
    box = SimpleNamespace(id="stool", radius_m=None,
                          vertices=[(-0.2, -0.2), (0.2, -0.2), (0.2, 0.2), (-0.2, 0.2)])
    e = Experiment({}, Trace(), grid, [box], {"stool": (2.0, 2.5, 0.0)},
                   {"stool": (4.5, 2.5, 0.3)}, {})
    img = pushed_picture(e, "stool")
    grey = np.all(img == (160, 160, 160), axis=2)
    red = (img[:, :, 2] > 200) & (img[:, :, 0] < 60) & (img[:, :, 1] < 60)
    assert grey.sum() > 20 and red.sum() > 20
    # the two lie 2.5 m apart: the picture holds both, side by side with room round them
    cols_grey, cols_red = np.nonzero(grey)[1], np.nonzero(red)[1]
    assert cols_grey.max() < cols_red.min()
    assert cols_grey.min() > 0 and cols_red.max() < img.shape[1] - 1
    assert img.shape[1] > 2 * img.shape[0] * 0.8
