"""Small reference scenes for the exact quadrature (:mod:`flatland.reference.quadrature`).

Each builder returns a :class:`~flatland.scene.Scene` with a pinhole camera and a few
segments, chosen so that the interesting path lengths are nonzero and fall in known
pixels.  Coordinates are metres; radiance in W·m⁻¹·rad⁻¹, intensity in W·rad⁻¹.
"""

from __future__ import annotations

from ..scene import Camera, Material, PointLight, Scene, Shape


def point_light_floor(blocker: bool = False, pixels: int = 12) -> Scene:
    """A point light (I = 1) at height h = 1 over a long diffuse floor (ρ = 0.8).

    The floor runs along y = 0 from x = 20 to x = −20, so its front normal points up.
    The light is at (1, 1); the camera at (−2, 2.5) looks down at (−0.5, 0) with a 50°
    field of view, so it sees the floor x ∈ [−1.74, 1.71] (the bright spot below the
    light included) but not the light itself.  Every camera ray hits the floor, so the
    k = 2 image has the closed form L(x) = ρ/2 · I h / ((x − 1)² + h²) integrated over
    each pixel; k = 1 is zero (no area light, point light out of view) and so is k = 3
    (a flat floor cannot see itself).

    ``blocker=True`` adds a black (ρ = 0) horizontal segment from (1.2, 0.3) to
    (0.8, 0.3): it casts the hard shadow x ∈ [5/7, 9/7] on the floor and hides part of
    the floor from the camera — visibility jumps inside pixels.
    """
    materials = {"floor": Material("floor", "diffuse", albedo=0.8)}
    shapes = [Shape([(20.0, 0.0), (-20.0, 0.0)], "floor", name="floor")]
    if blocker:
        materials["black"] = Material("black", "diffuse", albedo=0.0)
        shapes.append(Shape([(1.2, 0.3), (0.8, 0.3)], "black", name="blocker"))
    return Scene(
        camera=Camera(position=(-2.0, 2.5), look_at=(-0.5, 0.0), fov=50.0, pixels=pixels),
        materials=materials,
        shapes=shapes,
        lights=[PointLight((1.0, 1.0), intensity=1.0, name="bulb")],
        name="point_light_floor" + ("_blocker" if blocker else ""),
    )


def light_two_walls(pixels: int = 12) -> Scene:
    """A segment light over two diffuse walls at an angle, one shadowing the other.

    The walls (ρ = 0.7) are one polyline: a floor from (3, 0) to the corner (−1, 0) and
    a wall leaning over it from the corner to (0, 2) (63° from the floor); both front
    normals face into the wedge.  The lamp (Le = 2, emitting downward only, ρ = 0.5) is
    the segment from (−0.2, 3.2) to (−1.2, 3.2), on the far side of the leaning wall's
    line, so the leaning wall shadows the floor: umbra for x < 1/3, penumbra for
    1/3 < x < 2, fully lit beyond.  The camera at (3.5, 1.5), looking left, sees the
    lamp (k = 1), the lit, penumbral and shadowed floor (k = 2), and at k = 3 the
    underside of the leaning wall and of the lamp, both lit only by the floor.  (The
    floor's own k = 3 is zero: the surfaces it sees get no direct light.)
    """
    return Scene(
        camera=Camera(position=(3.5, 1.5), look_at=(0.0, 1.2), fov=90.0, pixels=pixels),
        materials={
            "wall": Material("wall", "diffuse", albedo=0.7),
            "lamp": Material("lamp", "diffuse", albedo=0.5, emission=2.0,
                             emission_side="back"),
        },
        shapes=[
            Shape([(3.0, 0.0), (-1.0, 0.0), (0.0, 2.0)], "wall", name="walls"),
            Shape([(-0.2, 3.2), (-1.2, 3.2)], "lamp", name="lamp"),
        ],
        name="light_two_walls",
    )


def mirror_lamp(pixels: int = 12) -> Scene:
    """A mirror (ρ_s = 0.8) that shows the camera a segment lamp (Le = 1.5).

    Camera at the origin looking up (+y), fov 60°.  The lamp, black (ρ = 0) and
    emitting on both sides, spans x ∈ [−0.6, −0.1] at y = 3: seen directly at
    u ∈ [−0.2, −1/30] (k = 1; pixel 4 of 12 fully covered).  The vertical mirror at
    x = 0.3, y ∈ [0.5, 3.5], shows its image (x ↦ 0.6 − x) at u ∈ [7/30, 0.4]
    (k = 2 = ρ_s Le; pixel 9 of 12 fully covered).  Nothing reflects diffusely, so
    k = 3 is zero.
    """
    return Scene(
        camera=Camera(position=(0.0, 0.0), look_at=(0.0, 1.0), fov=60.0, pixels=pixels),
        materials={
            "mirror": Material("mirror", "mirror", reflectance=0.8),
            "lamp": Material("lamp", "diffuse", albedo=0.0, emission=1.5),
        },
        shapes=[
            Shape([(0.3, 3.5), (0.3, 0.5)], "mirror", name="mirror"),
            Shape([(-0.1, 3.0), (-0.6, 3.0)], "lamp", name="lamp"),
        ],
        name="mirror_lamp",
    )
