"""The renderer's textures and sensor noise (sim/textures.py) and the layers of a
frame: what the fast paths draw is what the slow definitions say."""

import numpy as np
import pytest

from sim import foam_camera, textures
from sim.foam_camera import FOAM_BGR, Scene, render
from tests.sensor_helpers import camera, foam

SHAPE = (120, 200, 3)


def test_noise_has_sigma_on_every_channel_and_a_zero_mean():
    bank = textures.NoiseBank(SHAPE, 6.0)
    d = bank.add(np.full(SHAPE, 128, np.uint8), 3).astype(float) - 128
    assert d.mean() == pytest.approx(0.0, abs=0.1)
    for c in range(3):
        assert d[..., c].std() == pytest.approx(6.0, rel=0.05)


def test_noise_is_white_and_no_shift_of_one_frame_matches_the_next():
    bank = textures.NoiseBank(SHAPE, 6.0)
    a = bank.add(np.full(SHAPE, 128, np.uint8), 1)[..., 1].astype(float) - 128
    b = bank.add(np.full(SHAPE, 128, np.uint8), 2)[..., 1].astype(float) - 128
    assert not np.array_equal(a, b)
    # within a frame: neighbours independent
    assert abs(np.corrcoef(a[:, :-1].ravel(), a[:, 1:].ravel())[0, 1]) < 0.05
    assert abs(np.corrcoef(a[:-1].ravel(), a[1:].ravel())[0, 1]) < 0.05
    # across frames: no displacement within +-8 px lines the two noises up
    core = a[10:-10, 10:-10]
    for dy in range(-8, 9):
        for dx in range(-8, 9):
            other = b[10 + dy:b.shape[0] - 10 + dy, 10 + dx:b.shape[1] - 10 + dx]
            assert abs(np.corrcoef(core.ravel(), other.ravel())[0, 1]) < 0.06, (dy, dx)


def test_noise_saturates_at_the_ends_of_the_range():
    bank = textures.NoiseBank(SHAPE, 20.0)
    assert bank.add(np.full(SHAPE, 250, np.uint8), 0).max() == 255
    assert bank.add(np.full(SHAPE, 5, np.uint8), 0).min() == 0


@pytest.mark.parametrize("kind", ["noise", "stripes", "checker"])
def test_a_sampled_tile_is_the_texture_at_the_surface_point(kind):
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.2, 0.2, (40, 50)).astype(np.float32)
    y = rng.uniform(-0.2, 0.2, (40, 50)).astype(np.float32)
    angle, t, scale, colour = 0.7, (3.1, -12.4), 0.004, (150, 160, 170)
    k = textures.px_per_m(kind, scale)
    got = textures.sample(textures.coloured_tile(kind, 11, colour, 0.25), x, y, k, angle, t,
                          0.3).astype(float)
    c, s = np.cos(angle), np.sin(angle)
    u, v = c * x - s * y + t[0], s * x + c * y + t[1]
    want = np.asarray(colour)[None, None] * (1 + 0.25 * textures.value(kind, u, v, scale, 11)
                                             [..., None])
    err = np.abs(got - want)
    # a bar's edge falls within a tile pixel of where the analytic pattern has it
    assert np.median(err) <= 1.0 and np.mean(err > 3) < (0.05 if kind != "noise" else 0.001)


def test_far_texture_coordinates_wrap_like_near_ones():
    x = np.linspace(-0.2, 0.2, 64, dtype=np.float32).reshape(8, 8)
    tile = textures.coloured_tile("noise", 3, (100, 120, 140), 0.3)
    k = textures.px_per_m("noise", 0.0002)          # beyond int16 tile coordinates
    near = textures.sample(tile, x, x.T.copy(), k, 0.0, (0.0, 0.0), 0.3)
    period = textures.TILE_PX / k
    far = textures.sample(tile, x, x.T.copy(), k, 0.0, (40 * period, -7 * period), 0.3)
    assert np.abs(near.astype(int) - far.astype(int)).max() <= 1


def test_unknown_texture_is_named():
    with pytest.raises(ValueError, match="'marble'"):
        textures.px_per_m("marble", 0.01)


def test_every_pixel_of_a_frame_is_drawn_by_some_layer():
    """The floor is skipped under the plate and under the foam's solid middle: every
    other pixel is floor, and those skipped are plate or foam."""
    cam = camera().scaled(0.5)
    floor = (10, 200, 30)
    scene = Scene(floor_colour=floor, floor_texture="none", noise_sigma=0, blur_sigma_px=0)
    img, _ = render(cam, foam(), scene)
    key = foam_camera._cam_key(cam)
    _, _, _, plate = foam_camera._plate(key, foam().length_m)
    layer = foam_camera._foam_layer(key, foam())
    r0, r1, c0, c1 = layer.roi
    in_band = np.zeros(plate.shape, bool)
    in_band[r0:r1, c0:c1] = True
    is_floor = np.all(img == floor, axis=2)
    foamy = np.abs(img.astype(int) - FOAM_BGR).max(axis=2) < 40
    assert np.all(is_floor | plate | (in_band & foamy) | (in_band & ~is_floor))
    assert np.all(is_floor[~plate & ~in_band])
    hole = foam_camera._foam_hole(key, foam(), foam_camera._foam_cover(
        cam, key, foam(), foam_camera.deform(foam(), scene)))
    assert hole is not None
    h0, h1, g0, g1 = hole
    assert np.all(foamy[h0:h1, g0:g1])


@pytest.mark.parametrize("shift", [(0, 400), (-900, 0), (500, -600)])
def test_a_camera_that_sees_neither_rod_nor_plate_still_renders(shift):
    import dataclasses

    from sim.foam_camera import SceneObject
    from sim.foam_objects import cylinder
    cam = camera().scaled(0.5)
    k = cam.K.copy()
    k[0, 2] += shift[0]
    k[1, 2] += shift[1]
    away = dataclasses.replace(cam, K=k)
    obj = SceneObject("c", cylinder(foam(), 0.005, 0.0, 0.06), opacity=0.5, blur_px=3.0)
    img, _ = render(away, foam(), Scene(objects=(obj,), floor_pose=(0.3, 0.1, 0.2)))
    assert img.shape == (cam.height, cam.width, 3) and img.std() > 1.0    # textured floor


@pytest.mark.parametrize("colour", [(235, 235, 235), (200, 110, 40), (35, 35, 35)])
def test_the_foam_is_drawn_in_the_scenes_colour(colour):
    """Foams of other colours: the rod's fully covered pixels take the scene's foam
    colour (with the foam's own shading), the floor and the plate stay as they were."""
    cam = camera().scaled(0.5)
    plain = dict(floor_texture="none", noise_sigma=0, blur_sigma_px=0)
    default, _ = render(cam, foam(), Scene(**plain))
    img, _ = render(cam, foam(), Scene(foam_colour=colour, **plain))
    key = foam_camera._cam_key(cam)
    cover = foam_camera._foam_cover(cam, key, foam(), foam_camera.deform(foam(), Scene()))
    h0, h1, g0, g1 = foam_camera._foam_hole(key, foam(), cover)
    core = img[h0:h1, g0:g1].reshape(-1, 3).astype(int)
    assert np.abs(np.median(core, axis=0) - colour).max() <= 0.1 * max(colour) + 3
    assert np.abs(np.median(default[h0:h1, g0:g1].reshape(-1, 3), axis=0)
                  - FOAM_BGR).max() <= 0.1 * max(FOAM_BGR) + 3
    changed = np.any(img != default, axis=2)
    band = foam_camera._foam_layer(key, foam()).roi
    outside = np.ones(changed.shape, bool)
    outside[band[0]:band[1], band[2]:band[3]] = False
    assert not changed[outside].any()              # nothing but the rod changed colour
