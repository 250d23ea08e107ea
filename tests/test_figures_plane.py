"""The plane figures and the VPLs drawn in the VPL figures: the numbers they show."""

import numpy as np

from flatland import load_scene
from flatland.figures import plane
from flatland.integrators.plane import render_plane
from flatland.integrators.vpl import vpl_positions


def test_cornell_by_length_figure_shows_lengths_that_add_up_to_the_total():
    sc = load_scene("cornell")
    r = render_plane(sc, max_length=6, paths=4000, size=(40, 40), extent=(-1, 1, -1, 1), by_length=True)
    np.testing.assert_allclose(r.by_length.sum(axis=0), r.image, rtol=1e-12, atol=1e-12)
    img = plane.cornell_lengths_figure(sc, r)
    assert img.width > 5 * 400 and img.height > 400


def test_pool_figure_draws_the_light_beside_the_importance():
    pool = plane._pool_scene()
    assert all(l.intensity > 0 for l in pool.lights)     # a point lamp: L S D S E is unsampleable
    fl = render_plane(pool, "fluence", 1, 4, 4000, (60, 54), plane.POOL_EXTENT, 0)
    im = render_plane(pool, "importance", 1, 4, 4000, (60, 54), plane.POOL_EXTENT, 1)
    img = plane.pool_figure(pool, fl, im)
    assert img.width > 1200
    # light reaches the bottom of the pool, and so does the camera's importance
    xs, ys = fl.centres()
    bottom = (ys > -0.8) & (ys < -0.6)
    assert fl.image[bottom].sum() > 0 and im.image[bottom].sum() > 0


def test_vpls_drawn_are_the_ones_rendered_and_first_hits_carry_the_lamp_power():
    sc = load_scene("cornell")
    # the lamp's power: a one-sided segment light, Φ = 2 Le ℓ (docs/conventions.md)
    lamp = next(s for s in sc.shapes if sc.materials[s.materials[0]].emission > 0)
    a, b = lamp.segments()
    phi = 2 * sc.materials[lamp.materials[0]].emission * float(np.hypot(*(b - a).T).sum())
    v = vpl_positions(sc, 4, 32, seed=21)
    first = v["vertex"] == 1
    np.testing.assert_allclose(v["power"][first], phi, rtol=1e-12)   # nothing scattered yet
    assert np.all(v["power"][~first] < phi)
    from flatland.kernels.vpl import vpl_render
    from flatland.scene import compile_scene
    _, n_vpl = vpl_render(compile_scene(sc), 3, 4, 32, 1, 21, 1, np.array([np.inf]))
    assert len(v["power"]) == n_vpl[0] - 32          # the render's VPLs, less the 32 on the lamp
    # every VPL lies on a wall or a box of the room
    assert np.all(np.abs(v["position"]) <= 1 + 1e-9)
