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


def glass_mirror_room(pixels: int = 64) -> Scene:
    """A room with a glass block, a mirror and a glossy floor: every kind of vertex.

    The room is the box [−1, 1]² (diffuse walls and ceiling, ρ = 0.7, front normals
    inward); its floor is glossy (albedo 0.7, exponent 20).  A segment lamp (Le = 6,
    emitting downward) hangs under the ceiling at y = 0.95, x ∈ [−0.3, 0.3].  A mirror
    (ρ_s = 0.9) stands in front of the right wall, x = 0.9, y ∈ [−0.7, 0.5]; a glass
    block (ior 1.5, a counter-clockwise square, so glass inside) sits on the floor at
    x ∈ [−0.2, 0.3], y ∈ [−1, −0.5].  The camera at (−0.9, 0.3), looking at
    (1, −0.45) with a 90° field of view, sees the mirror, the glass, the floor and the
    walls, not the lamp.  Paths of length 3 and 4 fall into classes of every kind (L D
    S E, L S D E, L G S E, …), and each connection technique misses the classes whose
    connection would touch the mirror or the glass: their unweighted images differ
    (the issue that asked for path classes measured s = 0 … 4 of length 4 at
    0.013 … 0.032 in such a room, against 0.07 for every s in the same room all
    diffuse).  Not for the quadrature (glass and gloss).
    """
    return Scene(
        camera=Camera(position=(-0.9, 0.3), look_at=(1.0, -0.45), fov=90.0, pixels=pixels),
        materials={
            "wall": Material("wall", "diffuse", albedo=0.7),
            "floor": Material("floor", "glossy", albedo=0.7, exponent=20.0),
            "mirror": Material("mirror", "mirror", reflectance=0.9),
            "glass": Material("glass", "dielectric", ior=1.5),
            "lamp": Material("lamp", "diffuse", albedo=0.0, emission=6.0, emission_side="front"),
        },
        shapes=[
            Shape([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)],
                  ("floor", "wall", "wall", "wall"), closed=True, name="room"),
            Shape([(0.9, 0.5), (0.9, -0.7)], "mirror", name="mirror"),
            Shape([(-0.2, -1.0), (0.3, -1.0), (0.3, -0.5), (-0.2, -0.5)], "glass",
                  closed=True, name="glass block"),
            Shape([(-0.3, 0.95), (0.3, 0.95)], "lamp", name="lamp"),
        ],
        name="glass_mirror_room",
    )


def mirror_floor_lamp(pixels: int = 12) -> Scene:
    """A lamp over a diffuse floor, seen directly on the floor and in a mirror.

    The floor (ρ = 0.8) runs along y = 0 from x = 3 to x = −3 (front up); the lamp
    (Le = 2, black, emitting downward) spans x ∈ [−0.5, 0.5] at y = 1.5; a vertical
    mirror (ρ_s = 0.8) stands at x = 1.5, y ∈ [0.2, 2.5].  The camera at (−1.5, 1)
    looks along (1, −0.1) with a 90° field of view: the lower pixels see the lit floor
    (length 2: L D E), the upper ones the mirror, which shows the lamp (L S E) and the
    floor (length 3).  The quadrature reference splits length 2 by the number of
    mirrors the camera ray meets (``mirrors=0``: L D E, ``mirrors=1``: L S E).
    """
    return Scene(
        camera=Camera(position=(-1.5, 1.0), look_at=(1.5, 0.7), fov=90.0, pixels=pixels),
        materials={
            "floor": Material("floor", "diffuse", albedo=0.8),
            "mirror": Material("mirror", "mirror", reflectance=0.8),
            "lamp": Material("lamp", "diffuse", albedo=0.0, emission=2.0, emission_side="front"),
        },
        shapes=[
            Shape([(3.0, 0.0), (-3.0, 0.0)], "floor", name="floor"),
            Shape([(1.5, 2.5), (1.5, 0.2)], "mirror", name="mirror"),
            Shape([(-0.5, 1.5), (0.5, 1.5)], "lamp", name="lamp"),
        ],
        name="mirror_floor_lamp",
    )
