"""Every technique of every length k = 1 … 6 against the furnace: Le·ρ^(k−1) per pixel.

A closed enclosure whose surfaces are all Lambertian with albedo ρ and emit Le has
L = Le / (1 − ρ) everywhere, and the length-k part of every pixel is Le·ρ^(k−1)
(flatland.reference.furnace), whatever the shape — also when surfaces hide each
other (the L-shaped room with a free-standing fin) and whatever the camera.
"""

import pytest

from flatland import Camera, Material, Scene, Shape, load_scene
from flatland.reference.furnace import furnace_value
from flatland.integrators.bpt import render_lengths

from stats import assert_techniques_match

RHO, LE = 0.6, 1.5
MATS = {"furnace": Material("furnace", albedo=RHO, emission=LE)}
SQUARE = Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], materials="furnace", closed=True, name="room")
L_ROOM = Shape(points=[[-1, -1], [1, -1], [1, 0], [0, 0], [0, 1], [-1, 1]], materials="furnace",
               closed=True, name="L-room")
FIN = Shape(points=[[-0.7, 0.3], [-0.3, -0.2]], materials="furnace", name="fin")

SCENES = {
    "square-pinhole": Scene(camera=Camera(position=(0.1, -0.3), look_at=(0.4, 1.0), fov=100, pixels=12),
                            materials=MATS, shapes=[SQUARE], name="square"),
    "L-room-pinhole": Scene(camera=Camera(position=(-0.5, -0.7), look_at=(0.6, -0.2), fov=120, pixels=12),
                            materials=MATS, shapes=[L_ROOM, FIN], name="L-room"),
    "L-room-thin-lens": Scene(camera=Camera(position=(-0.6, -0.6), look_at=(0.5, -0.3), fov=90, pixels=8,
                                            type="thin_lens", aperture=0.3, focus_distance=0.8),
                              materials=MATS, shapes=[L_ROOM, FIN], name="L-room lens"),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_every_technique_matches_the_furnace(name):
    results = render_lengths(SCENES[name], 1, 6, spp=1500, seed=7)
    for r in results:
        assert r.can_sample.sum() == r.length + 2 - (SCENES[name].camera.type == "pinhole")
        assert_techniques_match(r, furnace_value(RHO, LE, r.length), name)


@pytest.mark.parametrize("name", ["furnace", "furnace_nonconvex"])
def test_builtin_furnaces(name):
    scene = load_scene(name).with_camera(pixels=16)
    mat = next(iter(scene.materials.values()))
    for r in render_lengths(scene, 1, 6, spp=800, seed=3):
        assert_techniques_match(r, furnace_value(mat.albedo, mat.emission, r.length), name)
