"""Emission on specular surfaces: the specular furnace and MIS over its paths.

A closed room whose walls all emit Le, half of them Lambertian with albedo ρ and
half mirrors with reflectance ρ, with an emitting mirror block inside: a surface
point leaves Le plus ρ times what arrives (from every direction, for the diffuse
walls; from the mirror direction, for the mirrors), so the uniform field
L = Le / (1 − ρ) solves the rendering equation, and by the same induction as the
diffuse furnace (reference/furnace.py) the length-k part of every pixel is
Le·ρ^(k−1).

Each technique alone is biased low here (a connection cannot end on a mirror), so
the test is on the MIS-combined image: its weights must sum to one over every
path, also over the paths that start on an emitting mirror.  (They did not, once:
x_0's mirror was taken for a delta vertex of the connection when the camera
sub-path hit it, but not when the light sub-path started there; +9 % at k = 1.)
"""

import pytest

from flatland import Camera, Material, Scene, Shape
from flatland.reference.furnace import furnace_value
from flatland.integrators.bpt import render_bpt

from stats import assert_image_matches

RHO, LE = 0.6, 1.0


def specular_furnace(pixels: int = 16) -> Scene:
    mats = {"wall": Material("wall", albedo=RHO, emission=LE),
            "mirror": Material("mirror", type="mirror", reflectance=RHO, emission=LE),
            # the block emits outward only: its inside is closed off from the room
            "block": Material("block", type="mirror", reflectance=RHO, emission=LE,
                              emission_side="front")}
    room = Shape(points=[[-1, -1], [0, -1], [1, -1], [1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0]],
                 closed=True, materials=["wall", "mirror"] * 4, name="room")
    block = Shape(points=[[0.2, 0.1], [0.6, 0.1], [0.6, 0.5], [0.2, 0.5]], closed=True,
                  materials="block", name="block")
    return Scene(camera=Camera(position=(-0.5, -0.6), look_at=(0.5, 0.5), fov=100, pixels=pixels),
                 materials=mats, shapes=[room, block], name="specular furnace")


@pytest.mark.parametrize("independent", [False, True], ids=["reuse", "independent"])
@pytest.mark.parametrize("mis", ["balance", "power", "max", "uniform"])
def test_combined_image_of_the_specular_furnace(mis, independent):
    result = render_bpt(specular_furnace(), 1, 5, spp=4000, seed=2, mis=mis, independent=independent)
    for r in result.lengths:
        assert_image_matches(r.image, r.image_stderr, furnace_value(RHO, LE, r.length),
                             f"specular furnace {mis} k={r.length}", samples=r.samples.max())
