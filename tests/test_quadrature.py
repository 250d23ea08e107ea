"""The exact references checked against closed forms.

The quadrature reference (flatland.reference.quadrature) is what the Monte Carlo
renderers are compared with, so it is itself checked here against results derived by
hand: the point-light floor (closed-form antiderivative), a segment light's pixel
coverage, the penumbra of a segment light behind an occluder, the analytic furnace
(in a convex and a non-convex room), the scaling law, its own error estimate, and a
lamp close to a long wall (multi-scale: k = 3 against an independent nested integral,
across scales and against bidirectional path tracing).
"""

from dataclasses import replace

import numpy as np
import pytest

from flatland.errors import SceneError
from flatland.reference import quadrature, scenes
from flatland.reference.furnace import furnace_value
from flatland.reference.quadrature import (MAX_LENGTH, quadrature_image,
                                           quadrature_image_with_error)
from flatland.integrators.bpt import render_bpt
from flatland.scene import Camera, Material, PointLight, Scene, Shape


def pixel_edges(camera):
    return -camera.tan_half + camera.pixel_width * np.arange(camera.pixels + 1)


def gl_integral(f, lo, hi, n=200):
    """∫_lo^hi f by n-point Gauss–Legendre (f smooth on [lo, hi])."""
    if hi <= lo:
        return 0.0
    x, w = np.polynomial.legendre.leggauss(n)
    u = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x
    return 0.5 * (hi - lo) * float(np.dot(w, f(u)))


def cut(lo, hi, holes):
    """The interval [lo, hi] minus the union of intervals ``holes``, as a list."""
    pieces = [(lo, hi)]
    for h0, h1 in holes:
        h0, h1 = min(h0, h1), max(h0, h1)
        nxt = []
        for a, b in pieces:
            if h1 <= a or h0 >= b:
                nxt.append((a, b))
                continue
            if a < h0:
                nxt.append((a, h0))
            if h1 < b:
                nxt.append((h1, b))
        pieces = nxt
    return pieces


# --------------------------------------------------------------------- furnace value

def test_furnace_value():
    assert furnace_value(0.5, 2.0, 1) == 2.0
    assert furnace_value(0.5, 2.0, 3) == pytest.approx(0.5)
    # the sum over lengths is Le / (1 − ρ)
    assert sum(furnace_value(0.3, 1.0, k) for k in range(1, 60)) == pytest.approx(1 / 0.7)
    for bad in [(1.5, 1.0, 1), (0.5, -1.0, 1), (0.5, 1.0, 0), (0.5, 1.0, 1.5)]:
        with pytest.raises(ValueError):
            furnace_value(*bad)


# ------------------------------------------------ (i) point light over a floor (k = 2)
#
# A floor point x sees the light at (x_l, h) with cos θ = h / r, so E = I cos θ / r =
# I h / r² (2D: one power of r) and the floor reflects L = ρ/2 · E.  The camera ray
# c + t (d + u r) meets y = 0 at x − x_l = (A0 + A1 u) / (B0 + B1 u), so
#     L(u) = ρ/2 · I h (B0 + B1 u)² / [(A0 + A1 u)² + h² (B0 + B1 u)²],
# a ratio of quadratics Q(u) = a u² + b u + c, with the antiderivative
#     F(u) = (B1²/a) u + p/(2a) ln Q + (s − p b/(2a)) · 2/√Δ · atan((2a u + b)/√Δ),
#     p = 2 B0 B1 − B1² b/a,  s = B0² − B1² c/a,  Δ = 4ac − b² > 0.

def floor_antiderivative(scene):
    cam = scene.camera
    light = scene.lights[0]
    rho = scene.materials["floor"].albedo
    xl, h = light.position
    cx, cy = cam.position[0] - xl, cam.position[1]
    (al0, be0), (al1, be1) = cam.direction, cam.right
    A0, A1 = cx * be0 - cy * al0, cx * be1 - cy * al1
    B0, B1 = be0, be1
    a = A1**2 + h**2 * B1**2
    b = 2 * (A0 * A1 + h**2 * B0 * B1)
    c = A0**2 + h**2 * B0**2
    disc = 4 * a * c - b**2
    p = 2 * B0 * B1 - B1**2 * b / a
    s = B0**2 - B1**2 * c / a
    k = 0.5 * rho * light.intensity * h

    def F(u):
        return k * (B1**2 / a * u + p / (2 * a) * np.log(a * u * u + b * u + c)
                    + (s - p * b / (2 * a)) * 2 / np.sqrt(disc)
                    * np.arctan((2 * a * u + b) / np.sqrt(disc)))

    def u_of_floor_x(x):          # inverse of the camera ray's floor hit
        xr = x - xl
        return (A0 - xr * B0) / (xr * B1 - A1)

    return F, u_of_floor_x


def test_point_light_floor_closed_form():
    scene = scenes.point_light_floor()
    F, _ = floor_antiderivative(scene)
    e = pixel_edges(scene.camera)
    expect = (F(e[1:]) - F(e[:-1])) / scene.camera.pixel_width
    img, err = quadrature_image_with_error(scene, 2)
    assert np.all(expect > 0)
    np.testing.assert_allclose(img, expect, rtol=1e-10, atol=0)
    assert np.all(np.abs(img - expect) <= err)
    # nothing emits an area light and a flat floor cannot see itself
    assert np.all(quadrature_image(scene, 1) == 0)
    assert np.all(quadrature_image(scene, 3) == 0)


def test_point_light_floor_with_blocker_hard_shadow():
    """A black blocker hides part of the floor from the camera and casts a hard shadow
    (x ∈ [5/7, 9/7]): both visibility jumps fall inside pixels."""
    scene = scenes.point_light_floor(blocker=True)
    cam = scene.camera
    F, u_of_x = floor_antiderivative(scene)
    c, d, r = np.asarray(cam.position), cam.direction, cam.right
    blocker = scene.shapes[1].points
    u_block = [((p - c) @ r) / ((p - c) @ d) for p in blocker]
    lx, h = scene.lights[0].position
    shadow_x = [lx + (p[0] - lx) * h / (h - p[1]) for p in blocker]   # from the light
    assert shadow_x == pytest.approx([9 / 7, 5 / 7])
    u_shadow = [u_of_x(x) for x in shadow_x]
    e = pixel_edges(cam)
    expect = np.array([sum(F(b) - F(a) for a, b in cut(e[j], e[j + 1], [u_block, u_shadow]))
                       for j in range(cam.pixels)]) / cam.pixel_width
    img = quadrature_image(scene, 2)
    np.testing.assert_allclose(img, expect, rtol=1e-10, atol=1e-14)
    # the jumps really are inside pixels: some pixels are partly lit
    partial = (expect > 0) & (expect < 0.99 * quadrature_image(scenes.point_light_floor(), 2))
    assert partial.sum() >= 2


# ------------------------------------- (ii) a segment light seen directly (k = 1)

def lamp_scene(x1, x2, side="front", pixels=10):
    """Camera at the origin looking up; a lamp at y = 2 drawn from x1 to x2 (x1 < x2),
    so its front normal, (e_y, −e_x)/|e| = (0, −1), faces the camera."""
    return Scene(camera=Camera((0.0, 0.0), (0.0, 1.0), fov=90.0, pixels=pixels),
                 materials={"lamp": Material("lamp", albedo=0.3, emission=1.7,
                                             emission_side=side)},
                 shapes=[Shape([(x1, 2.0), (x2, 2.0)], "lamp")])


def test_segment_light_coverage():
    x1, x2 = -1.07, 0.53            # u = x / 2 ∈ [−0.535, 0.265]
    scene = lamp_scene(x1, x2)
    e = pixel_edges(scene.camera)
    covered = np.clip(np.minimum(e[1:], x2 / 2) - np.maximum(e[:-1], x1 / 2), 0, None)
    expect = 1.7 * covered / scene.camera.pixel_width
    img = quadrature_image(scene, 1)
    np.testing.assert_allclose(img, expect, rtol=1e-12, atol=1e-14)
    full = np.isclose(expect, 1.7, rtol=1e-12)
    assert full.sum() >= 2 and np.sum((expect > 0) & ~full) == 2      # two edge pixels
    # the lamp emits on its front only: seen from its back side it is dark
    assert np.all(quadrature_image(lamp_scene(x1, x2, side="back"), 1) == 0)
    np.testing.assert_allclose(quadrature_image(lamp_scene(x1, x2, side="both"), 1), expect,
                               rtol=1e-12, atol=1e-14)


def test_mirror_lamp_direct_and_mirrored():
    scene = scenes.mirror_lamp()
    e = pixel_edges(scene.camera)
    dw = scene.camera.pixel_width

    def coverage(u0, u1):
        return np.clip(np.minimum(e[1:], u1) - np.maximum(e[:-1], u0), 0, None) / dw

    k1, k2, k3 = (quadrature_image(scene, k) for k in (1, 2, 3))
    np.testing.assert_allclose(k1, 1.5 * coverage(-0.2, -1 / 30), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(k2, 0.8 * 1.5 * coverage(0.7 / 3, 0.4), rtol=1e-12, atol=1e-14)
    assert k1[4] == pytest.approx(1.5) and k2[9] == pytest.approx(1.2)
    assert np.all(k1 * k2 == 0)       # the two images fall in different pixels
    assert np.all(k3 == 0)


def test_periscope_two_mirrors():
    """camera → mirror → mirror → lamp: k = 3, ρ_s² Le where the lamp fills the pixel."""
    scene = Scene(camera=Camera((0, 0), (0, 1), fov=20.0, pixels=4),
                  materials={"m": Material("m", "mirror", reflectance=0.9),
                             "lamp": Material("lamp", albedo=0.0, emission=2.0)},
                  shapes=[Shape([(-0.5, 1.5), (0.5, 2.5)], "m"),
                          Shape([(2.5, 1.5), (3.5, 2.5)], "m"),
                          Shape([(1.5, 4.0), (4.5, 4.0)], "lamp")])
    assert np.all(quadrature_image(scene, 1) == 0) and np.all(quadrature_image(scene, 2) == 0)
    k3 = quadrature_image(scene, 3)
    np.testing.assert_allclose(k3[1:3], 0.81 * 2.0, rtol=1e-12)
    assert np.all(k3 <= 0.81 * 2.0 * (1 + 1e-12))


def test_mirror_view_equals_unfolded_view():
    """A camera looking at a floor through a mirror (the line x = 0) sees ρ_s times what
    its mirror image sees directly, with the pixel order reversed (a reflection turns
    'right' into 'left'): k = 3 via the mirror is ρ_s × k = 2 direct, pixel by pixel."""
    floor = Shape([(20.0, 0.0), (0.0, 0.0)], "floor")
    mats = {"floor": Material("floor", albedo=0.8), "m": Material("m", "mirror", reflectance=0.7)}
    light = [PointLight((2.0, 1.5), intensity=1.3)]
    via_mirror = Scene(camera=Camera((3.0, 3.0), (0.0, 1.5), fov=30.0, pixels=8),
                       materials=mats, shapes=[floor, Shape([(0.0, 0.0), (0.0, 4.0)], "m")],
                       lights=light)
    unfolded = Scene(camera=Camera((-3.0, 3.0), (0.0, 1.5), fov=30.0, pixels=8),
                     materials=mats, shapes=[floor], lights=light)
    direct = quadrature_image(unfolded, 2)
    assert direct.min() > 0
    np.testing.assert_allclose(quadrature_image(via_mirror, 3)[::-1], 0.7 * direct, rtol=1e-10)
    # the unfolded camera sees the point light itself (a delta, one pixel); the other
    # sees it in the mirror
    seen = quadrature_image(unfolded, 1)
    assert np.count_nonzero(seen) == 1
    np.testing.assert_allclose(quadrature_image(via_mirror, 2)[::-1], 0.7 * seen, rtol=1e-12)
    # … a path (point light → mirror → pinhole) that no technique can sample
    assert np.all(quadrature_image(via_mirror, 2, unsampleable=False) == 0)
    np.testing.assert_array_equal(quadrature_image(unfolded, 1, unsampleable=False), seen)


def test_point_light_in_view_is_a_delta():
    """A pinhole sees a point light at distance r and u_p = tan θ_p as the radiance
    (I/r) δ(θ − θ_p): its pixel gets (1/Δu) ∫ L du = I (1 + u_p²) / (r Δu)."""
    scene = Scene(camera=Camera((0.0, 0.0), (1.0, 2.0), fov=60.0, pixels=7),
                  materials={"m": Material("m")}, shapes=[Shape([(-5, -1), (5, -1)], "m")],
                  lights=[PointLight((0.3, 2.2), intensity=1.7)])
    cam = scene.camera
    v = np.array([0.3, 2.2])
    u = (v @ cam.right) / (v @ cam.direction)
    expect = np.zeros(cam.pixels)
    expect[int((u + cam.tan_half) // cam.pixel_width)] = \
        1.7 * (1 + u * u) / (np.hypot(*v) * cam.pixel_width)
    np.testing.assert_allclose(quadrature_image(scene, 1), expect, rtol=1e-13)
    # an occluder between them hides it
    hidden = replace(scene, shapes=scene.shapes + [Shape([(0.0, 1.0), (0.5, 1.0)], "m")])
    assert np.all(quadrature_image(hidden, 1) == 0)


# ---------------------------------------- the penumbra behind an occluder (k = 2)
#
# In light_two_walls a floor point (x, 0) sees the lamp y = 3.2, s ∈ [−1.2, −0.2]
# (emitting downward) past the top (0, 2) of the leaning wall: the visible part is
# s ∈ [max(−1.2, s_W), −0.2] with s_W = x + (0 − x)·3.2/2 (the ray from x through the
# wall's top).  E(x) = ∫ Le cos θ dθ = Le (sin φ(−0.2) − sin φ(s_lo)), with
# sin φ(s) = (s − x)/√((s − x)² + 3.2²).  Rays beyond the corner (−1, 0) see the
# leaning wall's underside, which the lamp (on the far side of its line) cannot light.

def test_light_two_walls_penumbra():
    scene = scenes.light_two_walls()
    cam = scene.camera
    rho, le = 0.7, 2.0
    c, d, r = np.asarray(cam.position), cam.direction, cam.right

    def x_floor(u):
        dx, dy = d[0] + u * r[0], d[1] + u * r[1]
        return c[0] - c[1] * dx / dy

    def radiance(u):
        x = x_floor(u)
        s_w = x - 1.6 * x
        s_lo = np.maximum(-1.2, s_w)
        sin = lambda s: (s - x) / np.hypot(s - x, 3.2)
        return np.where(s_w < -0.2, 0.5 * rho * le * (sin(-0.2) - sin(s_lo)), 0.0)

    def u_of(p):
        p = np.asarray(p) - c
        return (p @ r) / (p @ d)

    u_corner = u_of((-1.0, 0.0))
    # the kinks of E: full light from x = 2 (s_W = −1.2), umbra below x = 1/3
    kinks = sorted([u_of((2.0, 0.0)), u_of((1 / 3, 0.0))])
    e = pixel_edges(cam)
    expect = []
    for j in range(cam.pixels):
        lo, hi = e[j], min(e[j + 1], u_corner)
        cuts = [lo] + [k for k in kinks if lo < k < hi] + [hi]
        expect.append(sum(gl_integral(radiance, a, b) for a, b in zip(cuts[:-1], cuts[1:])))
    expect = np.array(expect) / cam.pixel_width
    img = quadrature_image(scene, 2)
    assert (expect > 0).sum() >= 3 and ((expect > 0) & (expect < expect.max() / 2)).any()
    np.testing.assert_allclose(img, expect, rtol=1e-9, atol=1e-13)


def test_light_two_walls_all_lengths_nonzero():
    scene = scenes.light_two_walls()
    for k in (1, 2, 3):
        assert quadrature_image(scene, k).max() > 0


# ----------------------------------------- three edges against a nested integral (k = 3)
#
# Lamp (Le = 1, black, emitting downward) at y = 2, x ∈ [−0.5, 0.5]; floor A at y = 0,
# x ∈ [−1, 1] (ρ_A = 0.6); wall B at x = 1.5, y ∈ [0, 2] (ρ_B = 0.8), seen by the camera.
# Nothing occludes anything.  The floor's direct irradiance is the projected angle the
# lamp subtends, E_A(y) = Le (sin φ(0.5) − sin φ(−0.5)), sin φ(s) = (s − y)/√((s − y)² + 4),
# so  L_3(x_B) = ρ_B/2 ∫_A cos θ_B cos θ_A / r · ρ_A/2 · E_A(y) dy,  integrated over pixels.

def test_three_edge_paths_against_nested_integral():
    scene = Scene(camera=Camera((-0.5, 1.0), (1.5, 1.0), fov=40.0, pixels=6),
                  materials={"lamp": Material("lamp", albedo=0.0, emission=1.0,
                                              emission_side="back"),
                             "A": Material("A", albedo=0.6), "B": Material("B", albedo=0.8)},
                  shapes=[Shape([(0.5, 2.0), (-0.5, 2.0)], "lamp"),
                          Shape([(1.0, 0.0), (-1.0, 0.0)], "A"),
                          Shape([(1.5, 0.0), (1.5, 2.0)], "B")])
    cam = scene.camera
    y, wy = np.polynomial.legendre.leggauss(200)          # over the floor, x ∈ [−1, 1]
    sin = lambda s: (s - y) / np.hypot(s - y, 2.0)
    E_A = sin(0.5) - sin(-0.5)

    def L3(u):
        out = []
        for uu in np.atleast_1d(u):
            hb = 1.0 + 2.0 * uu                           # the ray meets x = 1.5 at height hb
            dx, dy = 1.5 - y, hb
            r = np.hypot(dx, dy)
            kernel = (dx / r) * (dy / r) / r              # cos θ_B cos θ_A / r
            out.append(0.4 * np.dot(wy, kernel * 0.3 * E_A))
        return np.array(out)

    # the camera looks along +x, so u = (y_B − 1)/2 maps the image line onto B
    assert np.allclose(cam.right, (0.0, -1.0))
    e = pixel_edges(cam)
    expect = np.array([gl_integral(lambda u: L3(-u), e[j], e[j + 1], n=40)
                       for j in range(cam.pixels)]) / cam.pixel_width
    img, err = quadrature_image_with_error(scene, 3)
    np.testing.assert_allclose(img, expect, rtol=1e-10)
    assert np.all(np.abs(img - expect) <= err)


# ------------------------------------------ (iii) convergence and the error estimate

@pytest.mark.parametrize("build,k", [(scenes.light_two_walls, 2), (scenes.light_two_walls, 3),
                                     (lambda: scenes.point_light_floor(True), 2)])
@pytest.mark.parametrize("nodes", [6, 8])
def test_error_estimate_bounds_the_change_with_doubled_nodes(build, k, nodes):
    scene = build()
    img, err = quadrature_image_with_error(scene, k, nodes=nodes)
    fine = quadrature_image(scene, k, nodes=2 * nodes)
    assert np.all(np.abs(fine - img) <= err)
    assert err.max() < 1e-4 * img.max()


# ------------------------------------------------------------- (iv) furnace rooms

def square_room():
    # counter-clockwise: front normals point out, the room's inside is the back side
    return Scene(camera=Camera((-0.3, -0.2), (1.0, 1.0), fov=100.0, pixels=9),
                 materials={"w": Material("w", albedo=0.5, emission=1.0, emission_side="back")},
                 shapes=[Shape([(-1, -1), (1, -1), (1, 1), (-1, 1)], "w", closed=True)])


def l_room():
    # non-convex: the reflex corner at (0, 0) occludes, so visibility is exercised
    return Scene(camera=Camera((-0.5, -0.5), (1.0, 0.2), fov=120.0, pixels=10),
                 materials={"w": Material("w", albedo=0.6, emission=2.0)},
                 shapes=[Shape([(-1, -1), (2, -1), (2, 0), (0, 0), (0, 2), (-1, 2)], "w",
                               closed=True)])


@pytest.mark.parametrize("build,rho,le", [(square_room, 0.5, 1.0), (l_room, 0.6, 2.0)])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_furnace(build, rho, le, k):
    img, err = quadrature_image_with_error(build(), k)
    expect = furnace_value(rho, le, k)
    np.testing.assert_allclose(img, expect, rtol=1e-9)
    assert np.all(np.abs(img - expect) <= err)


# ---------------------------------------------------------------------- scaling law

def test_scaling():
    """Images lit by segment lights are scale invariant; point-lit ones scale as 1/a."""
    a = 2.5
    for k in (1, 2, 3):
        s = scenes.light_two_walls()
        np.testing.assert_allclose(quadrature_image(s.scaled(a), k), quadrature_image(s, k),
                                   rtol=1e-10, atol=1e-14)
    s = scenes.point_light_floor(blocker=True)
    np.testing.assert_allclose(quadrature_image(s.scaled(a), 2), quadrature_image(s, 2) / a,
                               rtol=1e-10, atol=1e-14)


# ----------------------------------------------------------- (v) unsupported inputs

def with_material(scene, name, **changes):
    mats = dict(scene.materials)
    mats[name] = replace(mats[name], **changes)
    return replace(scene, materials=mats)


@pytest.mark.parametrize("mtype", ["glossy", "dielectric"])
def test_unsupported_materials(mtype):
    scene = with_material(scenes.light_two_walls(), "wall", type=mtype)
    with pytest.raises(SceneError, match=mtype):
        quadrature_image(scene, 2)


def test_unsupported_camera_and_lengths():
    scene = scenes.light_two_walls()
    with pytest.raises(SceneError, match="pinhole"):
        quadrature_image(scene.with_camera(type="thin_lens", aperture=0.1), 1)
    for bad in (0, MAX_LENGTH + 1, 2.0, True):
        with pytest.raises(SceneError, match="length"):
            quadrature_image(scene, bad)
    with pytest.raises(SceneError, match="nodes"):
        quadrature_image(scene, 1, nodes=0)
    with pytest.raises(TypeError):
        quadrature_image("scene.toml", 1)


def test_emitting_mirror_rejected():
    scene = with_material(scenes.mirror_lamp(), "mirror", emission=1.0)
    with pytest.raises(SceneError, match="emitting mirror"):
        quadrature_image(scene, 1)


def test_mirror_inside_the_path_rejected():
    """A reflecting lamp sees the mirror: light → mirror → lamp → camera (k = 3) has a
    mirror vertex off the camera ray, which the reference does not integrate."""
    scene = with_material(scenes.mirror_lamp(), "lamp", albedo=0.5)
    quadrature_image(scene, 2)                       # k ≤ 2 is still fine
    with pytest.raises(SceneError, match="mirror"):
        quadrature_image(scene, 3)


def test_point_light_behind_the_camera():
    scene = Scene(camera=Camera((0, 0), (0, 1), pixels=4),
                  materials={"m": Material("m")},
                  shapes=[Shape([(-1, 1), (1, 1)], "m")],
                  lights=[PointLight((0, -0.5))])
    assert np.all(quadrature_image(scene, 1) == 0)
    assert quadrature_image(scene, 2).min() > 0


# ------------------------------ (vi) a lamp close to a long wall: multi-scale, k = 3
#
# A floor (1,0)→(0,0) and a wall (0,0)→(0,1) (ρ = 0.7, fronts into the quadrant); a
# black lamp (d,4d)–(3d,4d), Le = 1 on both sides; the camera at (3d, 2d) looking at the
# corner.  R_1 varies on the scale d next to a wall of length 1: the R_1 table used to
# interpolate it on pieces like [0.75, 1 − 3d] (24 Chebyshev points, none of them
# within ~10 d of the lamp) and got k = 3 wrong by 22 % at d = 1e-5 while claiming 1e-4.
#
# Independent reference, in units of d (walls of length L = 1/d).  Nothing but the lamp
# occludes, and the lamp is always wholly visible from the floor and the wall, so R_1 is
# ρ/2 times the projected angle it subtends: on the wall (0, t), normal (1, 0),
#     R_1 = ρ/2 |h/√(9 + h²) − h/√(1 + h²)|,   h = 4 − t,
# and on the floor (s, 0), normal (0, 1),
#     R_1 = ρ/2 |(3 − s)/√((3 − s)² + 16) − (1 − s)/√((1 − s)² + 16)|.
# Floor (s, 0) and wall (0, t) see each other with G = s t / (s² + t²)^{3/2} unless the
# lamp is in between: 1 < s (1 − 4/t) < 3 (the chord meets y = 4 at x = s (1 − 4/t)).
# So R_2 at a floor point is ρ/2 ∫_0^L V G R_1,wall dt and at a wall point ρ/2 ∫ V G
# R_1,floor ds; the flat floor and wall see no other reflector.  Every integral is
# composite Gauss–Legendre, cut at the blocked interval's ends and the kink t = 4, graded
# toward the corner (x at distance a: pieces a 2^j) and uniform (0.5) where R_1 varies.

RHO_CORNER = 0.7


def near_corner(d, pixels=8):
    return Scene(camera=Camera(position=(3 * d, 2 * d), look_at=(0.0, 0.0), fov=90.0,
                               pixels=pixels),
                 materials={"w": Material("w", albedo=RHO_CORNER),
                            "lamp": Material("lamp", albedo=0.0, emission=1.0)},
                 shapes=[Shape([(1.0, 0.0), (0.0, 0.0), (0.0, 1.0)], "w"),
                         Shape([(1 * d, 4 * d), (3 * d, 4 * d)], "lamp")],
                 name=f"near corner d={d}")


def composite_gl(edges, n):
    """Nodes and weights of n-point Gauss–Legendre on every piece of edges [..., M]."""
    x, w = np.polynomial.legendre.leggauss(n)
    lo, h = edges[..., :-1], np.diff(edges, axis=-1)
    shape = edges.shape[:-1] + (-1,)
    return ((lo[..., None] + 0.5 * h[..., None] * (x + 1)).reshape(shape),
            (0.5 * h[..., None] * w).reshape(shape))


def brute_near_corner_k3(L, n):
    """The k = 3 image of near_corner(1/L) by the nested integral above (no table)."""
    rho = RHO_CORNER
    cam = near_corner(1.0 / L).scaled(L).camera          # in units of d: at (3, 2)
    c, dr, rt = np.asarray(cam.position), cam.direction, cam.right

    def r1_wall(t):
        h = 4.0 - t
        return 0.5 * rho * np.abs(h / np.hypot(3.0, h) - h / np.hypot(1.0, h))

    def r1_floor(s):
        return 0.5 * rho * np.abs((3 - s) / np.hypot(3 - s, 4.0) - (1 - s) / np.hypot(1 - s, 4.0))

    fixed = np.concatenate([np.linspace(0, 16, 33), 16 * 2.0 ** np.arange(1, 60)])
    fixed = fixed[fixed < L]

    def blocked(s, t):
        with np.errstate(divide="ignore", invalid="ignore"):
            xm = s * (1 - 4 / t)
        return (t > 4) & (xm > 1) & (xm < 3)

    def r2(a, on_floor):
        """R_2 at distance a from the corner, on the floor or on the wall."""
        if len(a) == 0:
            return np.zeros(0)
        with np.errstate(divide="ignore", invalid="ignore"):
            if on_floor:     # blocked wall t ∈ (4a/(a−1), 4a/(a−3))
                b0 = np.where(a > 1, 4 * a / (a - 1), L)
                b1 = np.where(a > 3, 4 * a / (a - 3), L)
            else:            # blocked floor s ∈ (a/(a−4), 3a/(a−4))
                b0 = np.where(a > 4, a / (a - 4), L)
                b1 = np.where(a > 4, 3 * a / (a - 4), L)
        n_x = len(a)
        brk = np.concatenate([np.broadcast_to(fixed, (n_x, len(fixed))),
                              a[:, None] * 2.0 ** np.arange(-40, 60),
                              np.stack([b0, b1, np.full(n_x, float(L))], 1)], 1)
        brk = np.sort(np.clip(brk, 0.0, L), axis=1)
        y, w = composite_gl(brk, n)
        mid = 0.5 * (brk[:, :-1] + brk[:, 1:])
        A = a[:, None]
        vis = ~(blocked(A, mid) if on_floor else blocked(mid, A))
        vis = np.repeat(vis, n, axis=1)
        G = A * y / (A ** 2 + y ** 2) ** 1.5
        return 0.5 * rho * (w * vis * G * (r1_wall(y) if on_floor else r1_floor(y))).sum(1)

    def radiance(u):
        dd = dr[None] + u[:, None] * rt[None]
        with np.errstate(divide="ignore"):
            t_wall, t_floor = -c[0] / dd[:, 0], -c[1] / dd[:, 1]
        t_wall = np.where(t_wall > 0, t_wall, np.inf)
        t_floor = np.where(t_floor > 0, t_floor, np.inf)
        f = t_floor < t_wall
        out = np.zeros(len(u))
        out[f] = r2(c[0] + t_floor[f] * dd[f, 0], True)
        out[~f] = r2(c[1] + t_wall[~f] * dd[~f, 1], False)
        return out

    P, du, th = cam.pixels, cam.pixel_width, cam.tan_half
    image = np.zeros(P)
    for j in range(P):
        u0, u1 = -th + j * du, -th + (j + 1) * du
        edges = [np.linspace(u0, u1, 5)]
        for end, other in ((u0, u1), (u1, u0)):       # the corner is seen at u = 0
            if abs(end) < 1e-12:
                edges.append(other * 2.0 ** -np.arange(1, 40))
        u, w = composite_gl(np.unique(np.concatenate(edges)), n)
        image[j] = (w * radiance(u)).sum() / du
    return image


@pytest.mark.parametrize("d", [1e-3, 1e-5, 1e-6])
def test_near_corner_k3_against_brute_force(d):
    exact = brute_near_corner_k3(1.0 / d, 20)
    # the reference itself has converged
    np.testing.assert_allclose(brute_near_corner_k3(1.0 / d, 12), exact, rtol=1e-9)
    assert exact.min() > 0
    img, err = quadrature_image_with_error(near_corner(d), 3)
    np.testing.assert_allclose(img, exact, rtol=1e-6)
    # the error estimate is honest, and not vacuous
    assert np.all(np.abs(img - exact) <= err)
    assert err.max() < 1e-5 * img.max()


def test_near_corner_k3_independent_of_the_scale():
    """The same scene scaled gives the same image (segment lights), and the walls'
    length, 1e3 … 1e6 lamp distances, makes no visible difference (beyond 1e3 d the
    walls get < 1e-9 of the light: 1e-11 between L = 1e3 and 1e5 by the nested
    integral).  The old table gave 0.0331, 0.0262, 0.0260 for d = 1e-3, 1e-5, 1e-6."""
    base = near_corner(1e-5)
    img = quadrature_image(base, 3)
    for factor in (1e5, 1e-3, 7.3):
        np.testing.assert_allclose(quadrature_image(base.scaled(factor), 3), img, rtol=1e-10)
    results = [quadrature_image_with_error(near_corner(d), 3) for d in (1e-3, 1e-5, 1e-6)]
    for a, ea in results:
        for b, eb in results:
            assert np.all(np.abs(a - b) <= ea + eb + 1e-9 * img.max())


def test_near_corner_k3_against_bidirectional_path_tracing():
    d = 1e-5
    q, qerr = quadrature_image_with_error(near_corner(d), 3)
    r = render_bpt(near_corner(d), 3, 3, spp=4096, seed=5).lengths[0]
    sigma = np.hypot(r.image_stderr, qerr)
    assert np.all(np.abs(r.image - q) <= 4 * sigma)
    P = len(q)
    assert abs(r.image.mean() - q.mean()) <= 4 * np.sqrt((sigma ** 2).sum()) / P


def test_near_corner_direct_table_near_the_lamp():
    """R_1 from the table against R_1 evaluated directly, on the floor 2d … 1000d from
    the lamp's end (the old table: 6.4e-4 for 0.091 at 5d)."""
    d = 1e-5
    geo = quadrature._Geometry(near_corner(d), 4)
    table = quadrature._DirectTable(geo, 12)
    floor = 0                                  # (1, 0) → (0, 0): t = 1 at the corner
    t = 1 - np.array([2, 5, 10, 30, 100, 1000]) * d
    X = geo.a[floor] + t[:, None] * geo.e[floor]
    for side in (1.0, -1.0):
        s = np.full(len(t), side)
        exact = quadrature._direct(geo, X, np.full(len(t), floor), s, 24)
        np.testing.assert_allclose(table.evaluator(floor)(t, s), exact, rtol=1e-9, atol=1e-15)
    assert table.residual < 1e-10


def test_direct_table_check_repairs_a_missing_grading(monkeypatch):
    """The safety net: without the geometric grading, the check between Chebyshev nodes
    bisects the table's pieces until R_1 is resolved (d = 1e-3: the lamp's scale is
    within reach of the checks) and the result stays within its claimed error."""
    monkeypatch.setattr(quadrature, "_refine", lambda edges, feats, ratio=1.0: edges)
    d = 1e-3
    img, err = quadrature_image_with_error(near_corner(d), 3)
    exact = brute_near_corner_k3(1.0 / d, 16)
    assert np.all(np.abs(img - exact) <= err)
    np.testing.assert_allclose(img, exact, rtol=1e-6)
