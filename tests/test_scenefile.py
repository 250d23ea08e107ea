"""Scene files: the built-in scenes, every error message, and a TOML round trip."""

import copy
import json
import math
import tomllib

import numpy as np
import pytest

from flatland.errors import SceneError
from flatland.scene import (CAMERA_TYPES, MATERIAL_TYPES, Scene, builtin_names, load_scene,
                            scene_from_dict)
from flatland.scene import file as scenefile

BUILTINS = ("cornell", "furnace", "furnace_nonconvex", "glossy_plates", "pool", "thin_lens", "veach_mis")
ENCLOSURES = ("furnace", "furnace_nonconvex", "cornell")


def builtin_dict(name):
    with open(scenefile.SCENE_DIR / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def shape_named(scene, name):
    (shape,) = [s for s in scene.shapes if s.name == name]
    return shape


# --- small 2D geometry, independent of the renderer --------------------------------


def segments_of(scene):
    """All segments as arrays a, b [n, 2] and the (shape index, segment index) of each."""
    a, b, tag = [], [], []
    for i, s in enumerate(scene.shapes):
        sa, sb = s.segments()
        a.append(sa)
        b.append(sb)
        tag.extend((i, j) for j in range(len(sa)))
    return np.concatenate(a), np.concatenate(b), tag


def first_hit(a, b, o, d):
    """Index of the first segment hit by the ray o + t d (t > 0), and t; (-1, inf) if none."""
    e = b - a
    det = d[0] * -e[:, 1] + e[:, 0] * d[1]
    r = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (r[:, 0] * -e[:, 1] + e[:, 0] * r[:, 1]) / det
        s = (d[0] * r[:, 1] - d[1] * r[:, 0]) / det
    ok = (np.abs(det) > 1e-15) & (t > 1e-9) & (s >= 0) & (s <= 1)
    if not ok.any():
        return -1, math.inf
    t = np.where(ok, t, np.inf)
    i = int(np.argmin(t))
    return i, float(t[i])


def front_normal(a, b):
    e = np.subtract(b, a)
    return np.array([e[1], -e[0]]) / np.hypot(*e)


def reflect(d, n):
    return d - 2 * np.dot(d, n) * n


def signed_area(points):
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def inside(points, p):
    """Point in polygon (even-odd rule)."""
    x, y = p
    n = len(points)
    c = False
    for i in range(n):
        (x0, y0), (x1, y1) = points[i], points[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            c = not c
    return c


def segments_cross(p, q, r, s):
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return (orient(p, q, r) != orient(p, q, s)) and (orient(r, s, p) != orient(r, s, q))


# --- the built-in scenes ---------------------------------------------------------------


def test_builtin_names():
    assert builtin_names() == sorted(BUILTINS)


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_loads(name):
    scene = load_scene(name)
    assert isinstance(scene, Scene)
    assert scene.name == name
    lo, hi = scene.bounds()
    if name == "veach_mis":
        # Veach's layout needs room: four plates stepped apart and four lights 0.2 apart
        # in [-1.1, 1.3]², and 768 pixels to resolve highlights one light apart
        assert scene.camera.pixels == 768 and np.all(lo >= -1.5) and np.all(hi <= 1.5), (lo, hi)
        return
    assert 64 <= scene.camera.pixels <= 128
    assert np.all(lo >= -1.0) and np.all(hi <= 1.0), (lo, hi)


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_has_a_comment_header(name):
    text = (scenefile.SCENE_DIR / f"{name}.toml").read_text()
    header = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        header.append(line)
    assert header[0].startswith(f"# {name}.toml:")
    assert len(header) >= 5


def test_load_by_path_equals_load_by_name():
    path = scenefile.SCENE_DIR / "cornell.toml"
    assert_same_scene(load_scene(path), load_scene("cornell"))
    assert_same_scene(load_scene(str(path)), load_scene("cornell"))


@pytest.mark.parametrize("name", ENCLOSURES)
def test_enclosures_are_closed(name):
    """The room is a simple, closed, counter-clockwise polygon around everything else."""
    data = builtin_dict(name)
    assert all(entry.get("closed") is True for entry in data["shapes"])
    scene = load_scene(name)
    user_shapes = scene.shapes[:len(data["shapes"])]
    assert all(s.closed for s in user_shapes)
    room = user_shapes[0]
    pts = room.points
    assert signed_area(pts) > 0
    n = len(pts)
    for i in range(n):
        for j in range(i + 2, n):
            if (j + 1) % n == i:
                continue            # neighbours share a corner
            assert not segments_cross(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]), (i, j)
    assert inside(pts, scene.camera.position)
    for s in scene.shapes[1:]:      # (nudged toward their own centre: boxes touch the floor)
        centre = s.points.mean(axis=0)
        assert all(inside(pts, p + 1e-9 * (centre - p)) for p in s.points), s.name
    for light in scene.lights:
        assert inside(pts, light.position)


@pytest.mark.parametrize("name", ["furnace", "furnace_nonconvex"])
def test_furnace_material(name):
    scene = load_scene(name)
    assert scene.lights == []
    for s in scene.shapes:
        for m in s.materials:
            mat = scene.materials[m]
            assert (mat.type, mat.albedo, mat.emission, mat.emission_side) == \
                ("diffuse", 0.5, 1.0, "both")


def test_furnace_nonconvex_hides_walls():
    scene = load_scene("furnace_nonconvex")
    pts = scene.shapes[0].points
    edges = np.roll(pts, -1, axis=0) - pts
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    assert (turns < 0).any(), "no reflex corner: the room is convex"
    a, b, _ = segments_of(scene)
    c = np.array(scene.camera.position)
    hidden = 0
    for i, mid in enumerate(0.5 * (a + b)):
        d = (mid - c) / np.hypot(*(mid - c))
        j, _ = first_hit(a, b, c, d)
        assert j >= 0                   # the room is closed
        hidden += j != i
    assert hidden >= 4


def test_cornell_box():
    scene = load_scene("cornell")
    albedo = {n: m.albedo for n, m in scene.materials.items() if m.emission == 0}
    assert albedo == {"white": 0.75, "red": 0.3, "green": 0.55}
    walls = shape_named(scene, "walls")
    sides = {}
    for p, q, m in zip(*walls.segments(), walls.materials):
        key = ("x", p[0]) if p[0] == q[0] else ("y", p[1])
        sides[key] = m
    assert sides == {("x", -1.0): "red", ("x", 1.0): "green",
                     ("y", -1.0): "white", ("y", 1.0): "white"}
    boxes = [shape_named(scene, "short box"), shape_named(scene, "tall box")]
    assert all(b.closed and signed_area(b.points) > 0 for b in boxes)
    assert all(b.points[:, 1].min() == -1.0 for b in boxes)         # standing on the floor
    assert boxes[0].points[:, 1].max() < boxes[1].points[:, 1].max()
    light = shape_named(scene, "ceiling light")
    emitter = scene.materials[light.materials[0]]
    assert emitter.emission > 0 and emitter.albedo == 0 and emitter.emission_side == "front"
    (a,), (b,) = light.segments()
    assert 0.9 < a[1] == b[1] < 1.0
    assert np.allclose(front_normal(a, b), [0, -1])                 # shines down
    cam = scene.camera
    assert cam.position[0] < -0.8 and cam.direction[0] > 0.8       # near red, facing green
    assert 65 <= cam.fov <= 75


def test_pool():
    scene = load_scene("pool")
    water = shape_named(scene, "water surface")
    pool = shape_named(scene, "pool and ground")
    mat = scene.materials[water.materials[0]]
    assert (mat.type, mat.ior, mat.ior_outside) == ("dielectric", 1.33, 1.0)
    a, b = water.segments()
    assert 32 <= len(a) <= 64
    assert all(front_normal(p, q)[1] > 0 for p, q in zip(a, b))      # air up, water down
    assert np.ptp(water.points[:, 1]) > 0.01                          # wavy
    # both ends lie on a tiled wall, and the surface spans the pool wall to wall
    pa, pb = pool.segments()
    walls = [(p, q) for p, q, m in zip(pa, pb, pool.materials) if m == "tiles" and p[0] == q[0]]
    assert len(walls) == 2
    for end in (water.points[0], water.points[-1]):
        on = [p for p, q in walls
              if abs(end[0] - p[0]) < 1e-12 and min(p[1], q[1]) < end[1] < max(p[1], q[1])]
        assert len(on) == 1, end
    assert sorted([water.points[0][0], water.points[-1][0]]) == sorted(p[0] for p, _ in walls)
    # a small light above the water, shining down (not a point light: with a pinhole
    # camera, nothing could sample the L S D S E paths to the bottom)
    assert scene.lights == []
    lamp = shape_named(scene, "lamp")
    (la,), (lb,) = lamp.segments()
    assert np.hypot(*(lb - la)) <= 0.05 and min(la[1], lb[1]) > 0.5
    assert np.allclose(front_normal(la, lb), [0, -1])
    assert scene.materials[lamp.materials[0]].emission_side == "front"
    # a camera above, looking down through the surface
    cam = scene.camera
    assert cam.direction[1] < 0 and cam.position[1] > 0.5
    sa, sb, tag = segments_of(scene)
    i, _ = first_hit(sa, sb, np.array(cam.position), cam.direction)
    assert i >= 0 and scene.shapes[tag[i][0]] is water


def test_glossy_plates_mirror_geometry():
    """The mirror reflection of the camera ray through each plate centre hits the row of
    lights, and each plate's mirror fan shows all four lights."""
    scene = load_scene("glossy_plates")
    cam = scene.camera
    c = np.array(cam.position)
    plates = [s for s in scene.shapes if scene.materials[s.materials[0]].type == "glossy"]
    lights = [s for s in scene.shapes if scene.materials[s.materials[0]].emission > 0]
    exps = [scene.materials[p.materials[0]].exponent for p in plates]
    assert exps == [10.0, 100.0, 1000.0, 10000.0]
    assert all(scene.materials[p.materials[0]].albedo == 0.8 for p in plates)
    # four lights of increasing size and equal power, in a row on one line
    ends = np.array([s.points for s in lights])                    # [4, 2, 2]
    lengths = np.hypot(*(ends[:, 1] - ends[:, 0]).T)
    assert np.all(np.diff(lengths) > 0)
    power = [2 * scene.materials[s.materials[0]].emission * ell for s, ell in zip(lights, lengths)]
    assert np.allclose(power, power[0], rtol=1e-9)
    start = ends[0, 0]
    along = (ends[-1, 1] - start) / np.hypot(*(ends[-1, 1] - start))
    offsets = (ends - start) @ along                                # [4, 2] along the row
    across = (ends - start) @ np.array([along[1], -along[0]])
    assert np.allclose(across, 0, atol=1e-12)
    assert np.all(np.diff(offsets.ravel()) > 0)                     # in order, no overlaps
    row_length = offsets[-1, 1]
    sa, sb, tag = segments_of(scene)
    index = {id(s): k for k, s in enumerate(scene.shapes)}
    light_index = {index[id(s)] for s in lights}
    cos_half = math.cos(math.radians(cam.fov) / 2)
    for plate in plates:
        p, q = plate.points
        n = front_normal(p, q)
        # the centre ray: inside the field of view, on the plate's front side,
        # reflected onto the row of lights
        m = 0.5 * (p + q)
        d = (m - c) / np.hypot(*(m - c))
        assert np.dot(d, cam.direction) > cos_half
        assert np.dot(d, n) < 0
        r = reflect(d, n)
        # where the reflected ray m + t r crosses the row's line start + w along
        t, w = np.linalg.solve(np.array([r, -along]).T, start - m)
        assert t > 0 and 0 < w < row_length, plate.name
        assert abs(w - row_length / 2) < 0.01, plate.name       # aimed at the middle
        for light in lights:            # the lights face the plates
            assert np.dot(front_normal(*light.points), m - light.points.mean(axis=0)) > 0
        # the mirror fan over the whole plate sees every light, nothing in the way
        seen = set()
        for u in np.linspace(0.01, 0.99, 999):
            x = p + u * (q - p)
            d = (x - c) / np.hypot(*(x - c))
            i, t = first_hit(sa, sb, c, d)
            assert i >= 0 and tag[i][0] == index[id(plate)], plate.name
            j, _ = first_hit(sa, sb, c + t * d, reflect(d, n))
            if j >= 0 and tag[j][0] in light_index:
                seen.add(tag[j][0])
        assert len(seen) == 4, plate.name


def test_thin_lens_focus():
    scene = load_scene("thin_lens")
    cam = scene.camera
    assert cam.type == "thin_lens" and cam.aperture == 0.1
    depth = {s.name: (s.points - cam.position) @ cam.direction for s in scene.shapes}
    F = cam.focus_distance
    assert depth["middle box"].min() <= F <= depth["middle box"].max()
    assert depth["near box"].max() < F < depth["far box"].min()
    assert any(m.emission > 0 for m in scene.materials.values())


# --- errors ------------------------------------------------------------------------------

FULL = {
    "name": "everything",
    "camera": {"type": "thin_lens", "position": [0.0, -0.8], "look_at": [0.0, 1.0],
               "fov": 60.0, "pixels": 32, "aperture": 0.1, "focus_distance": 1.2},
    "materials": {
        "wall": {"type": "diffuse", "albedo": 0.5},
        "lamp": {"type": "diffuse", "albedo": 0.2, "emission": 2.0, "emission_side": "front"},
        "chrome": {"type": "mirror", "reflectance": 0.9},
        "glass": {"type": "dielectric", "ior": 1.5, "ior_outside": 1.0},
        "brushed": {"type": "glossy", "albedo": 0.7, "exponent": 50.0},
    },
    "shapes": [
        {"name": "room", "points": [[-1, -1], [1, -1], [1, 1], [-1, 1]], "closed": True,
         "materials": ["wall", "wall", "lamp", "wall"]},
        {"name": "floor", "points": [[-0.5, -0.5], [0.5, -0.5]], "material": "chrome"},
        {"points": [[-0.2, 0.0], [0.2, 0.0], [0.0, 0.3]], "closed": True, "material": "glass"},
        {"name": "plate", "points": [[0.5, 0.2], [0.7, 0.4]], "material": "brushed"},
    ],
    "lights": [
        {"type": "point", "name": "bulb", "position": [0.0, 0.5], "intensity": 1.0},
        {"type": "segment", "points": [[-0.1, 0.9], [0.1, 0.9]], "radiance": 5.0,
         "side": "both", "closed": False},
    ],
}
SRC = "everything.toml"


def test_full_example_loads():
    scene = scene_from_dict(copy.deepcopy(FULL), SRC)
    assert {m.type for m in scene.materials.values()} == set(MATERIAL_TYPES)
    assert len(scene.shapes) == 5 and len(scene.lights) == 1
    light = scene.materials[scene.shapes[-1].materials[0]]
    assert (light.type, light.albedo, light.emission) == ("diffuse", 0.0, 5.0)
    # optional keys take the dataclasses' defaults
    data = copy.deepcopy(FULL)
    data["camera"] = {"position": [0, 0], "look_at": [0, 1], "pixels": 8}
    data["shapes"][1]["closed"] = True
    data["shapes"][1]["points"].append([0.0, 0.0])
    del data["shapes"][2]["closed"]
    cam = scene_from_dict(data, SRC).camera
    assert (cam.type, cam.fov) == ("pinhole", 90.0)
    shapes = scene_from_dict(data, SRC).shapes
    assert shapes[1].closed and not shapes[2].closed and len(shapes[2].materials) == 2


def _set(*path_and_value):
    *path, value = path_and_value

    def edit(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


def _del(*path):
    def edit(d):
        for k in path[:-1]:
            d = d[k]
        del d[path[-1]]
    return edit


NAN, INF = float("nan"), float("inf")

# (edit of FULL, the place the message must name, words it must contain)
ERRORS = {
    # the camera
    "no position": (_del("camera", "position"), "camera", "missing required key 'position'"),
    "no look_at": (_del("camera", "look_at"), "camera", "missing required key 'look_at'"),
    "no pixels": (_del("camera", "pixels"), "camera", "missing required key 'pixels'"),
    "zero pixels": (_set("camera", "pixels", 0), "camera", "'pixels' must be at least 1"),
    "float pixels": (_set("camera", "pixels", 64.0), "camera", "'pixels' must be a whole number"),
    "string pixels": (_set("camera", "pixels", "64"), "camera", "'pixels' must be a whole number"),
    "thin lens, no aperture": (_del("camera", "aperture"), "camera",
                               "missing required key 'aperture'"),
    "thin lens, no focus": (_del("camera", "focus_distance"), "camera",
                            "missing required key 'focus_distance'"),
    "zero aperture": (_set("camera", "aperture", 0.0), "camera", "'aperture' must be > 0"),
    "pinhole with aperture": (_set("camera", "type", "pinhole"), "camera",
                              "'aperture' does not apply to a pinhole camera"),
    "camera type": (_set("camera", "type", "thinlens"), "camera",
                    "unknown camera type 'thinlens'; did you mean 'thin_lens'?"),
    "camera typo": (_set("camera", "field_of_view", 60.0), "camera",
                    "unknown thin_lens camera key 'field_of_view'"),
    "nan camera": (_set("camera", "position", [0.0, NAN]), "camera",
                   "'position[1]' must be finite"),
    "string position": (_set("camera", "position", "origin"), "camera",
                        "'position' must be a pair [x, y]"),
    "three coordinates": (_set("camera", "look_at", [0, 1, 2]), "camera",
                          "'look_at' must be a pair [x, y]"),
    "look at itself": (_set("camera", "look_at", [0.0, -0.8]), "camera", "view direction"),
    "fov 180": (_set("camera", "fov", 180.0), "camera", "'fov' must be below 180"),
    "string fov": (_set("camera", "fov", "60"), "camera", "'fov' must be a number"),
    "no camera": (_del("camera"), "", "missing required table [camera]"),
    "camera not a table": (_set("camera", [1, 2]), "camera", "must be a table"),
    # materials
    "typo": (_set("materials", "wall", "albedoo", 0.5), "materials.wall",
             "unknown diffuse material key 'albedoo'; did you mean 'albedo'?"),
    "ior on diffuse": (_set("materials", "wall", "ior", 1.5), "materials.wall",
                       "'ior' does not apply to a diffuse material"),
    "exponent on mirror": (_set("materials", "chrome", "exponent", 10.0), "materials.chrome",
                           "'exponent' does not apply to a mirror material"),
    "albedo on mirror": (_set("materials", "chrome", "albedo", 0.5), "materials.chrome",
                         "'albedo' does not apply to a mirror material"),
    "no type": (_del("materials", "wall", "type"), "materials.wall",
                "missing required key 'type'"),
    "material type": (_set("materials", "wall", "type", "lambert"), "materials.wall",
                      "unknown material type 'lambert'"),
    "no albedo": (_del("materials", "wall", "albedo"), "materials.wall",
                  "missing required key 'albedo'"),
    "no ior": (_del("materials", "glass", "ior"), "materials.glass", "missing required key 'ior'"),
    "no exponent": (_del("materials", "brushed", "exponent"), "materials.brushed",
                    "missing required key 'exponent'"),
    "albedo > 1": (_set("materials", "wall", "albedo", 1.5), "materials.wall",
                   "'albedo' must be <= 1"),
    "string albedo": (_set("materials", "wall", "albedo", "0.5"), "materials.wall",
                      "'albedo' must be a number"),
    "bool albedo": (_set("materials", "wall", "albedo", True), "materials.wall",
                    "'albedo' must be a number"),
    "nan albedo": (_set("materials", "wall", "albedo", NAN), "materials.wall",
                   "'albedo' must be finite"),
    "inf emission": (_set("materials", "lamp", "emission", INF), "materials.lamp",
                     "'emission' must be finite"),
    "zero ior": (_set("materials", "glass", "ior", 0.0), "materials.glass", "'ior' must be > 0"),
    "emission side": (_set("materials", "lamp", "emission_side", "up"), "materials.lamp",
                      "'emission_side' must be one of both, front, back"),
    "side without emission": (_set("materials", "wall", "emission_side", "front"),
                              "materials.wall", "'emission_side' is set but 'emission' is not"),
    "material not a table": (_set("materials", "wall", 0.5), "materials.wall", "must be a table"),
    "materials not a table": (_set("materials", [1]), "materials", "must be a table"),
    # shapes
    "unknown material": (_set("shapes", 1, "material", "chrom"), "shapes[1] (name 'floor'), segment 0",
                         "unknown material 'chrom'; did you mean 'chrome'?"),
    "unknown material in a list": (_set("shapes", 0, "materials", ["wall", "wall", "wall", "lmap"]),
                                   "shapes[0] (name 'room'), segment 3", "unknown material 'lmap'"),
    "zero-length segment": (_set("shapes", 1, "points", [[-0.5, -0.5], [-0.5, -0.5]]),
                            "shapes[1] (name 'floor'), segment 0", "zero-length segment"),
    "repeated first point": (_set("shapes", 2, "points", [[-0.2, 0.0], [0.2, 0.0], [-0.2, 0.0]]),
                             "shapes[2], segment 2", "do not repeat the first point"),
    "unnamed shape": (_set("shapes", 2, "points", [[0, 0], [0, 0], [1, 0]]),
                      "shapes[2], segment 0", "zero-length segment"),
    "nan point": (_set("shapes", 3, "points", [[0.5, NAN], [0.7, 0.4]]),
                  "shapes[3] (name 'plate')", "'points[0][1]' must be finite"),
    "inf point": (_set("shapes", 3, "points", [[0.5, 0.2], [INF, 0.4]]),
                  "shapes[3] (name 'plate')", "'points[1][0]' must be finite"),
    "string point": (_set("shapes", 3, "points", [[0.5, 0.2], ["0.7", 0.4]]),
                     "shapes[3] (name 'plate')", "'points[1][0]' must be a number"),
    "one point": (_set("shapes", 3, "points", [[0.5, 0.2]]), "shapes[3] (name 'plate')",
                  "at least two points"),
    "points not a list": (_set("shapes", 3, "points", "abc"), "shapes[3] (name 'plate')",
                          "'points' must be a list"),
    "no points": (_del("shapes", 1, "points"), "shapes[1] (name 'floor')",
                  "missing required key 'points'"),
    "no material": (_del("shapes", 1, "material"), "shapes[1] (name 'floor')",
                    "give either 'material'"),
    "both materials": (_set("shapes", 1, "materials", ["chrome"]), "shapes[1] (name 'floor')",
                       "not both"),
    "material count": (_set("shapes", 0, "materials", ["wall"] * 3), "shapes[0] (name 'room')",
                       "'materials' lists 3 names for 4 segments"),
    "material not a string": (_set("shapes", 1, "material", 3), "shapes[1] (name 'floor')",
                              "'material' must be a string"),
    "materials not a list": (_set("shapes", 0, "materials", "wall"), "shapes[0] (name 'room')",
                             "'materials' must be an array"),
    "closed not a bool": (_set("shapes", 0, "closed", "yes"), "shapes[0] (name 'room')",
                          "'closed' must be true or false"),
    "name not a string": (_set("shapes", 1, "name", 7), "shapes[1]", "'name' must be a string"),
    "shape typo": (_set("shapes", 1, "matrial", "chrome"), "shapes[1] (name 'floor')",
                   "unknown key 'matrial'; did you mean 'material'?"),
    "shapes not an array": (_set("shapes", {"points": []}), "shapes", "must be an array of tables"),
    # lights
    "light type": (_set("lights", 0, "type", "spot"), "lights[0] (name 'bulb')",
                   "unknown light type 'spot'"),
    "no light type": (_del("lights", 0, "type"), "lights[0] (name 'bulb')",
                      "missing required key 'type'"),
    "no light position": (_del("lights", 0, "position"), "lights[0] (name 'bulb')",
                          "missing required key 'position'"),
    "light typo": (_set("lights", 0, "intensty", 1.0), "lights[0] (name 'bulb')",
                   "did you mean 'intensity'?"),
    "radiance on point": (_set("lights", 0, "radiance", 1.0), "lights[0] (name 'bulb')",
                          "'radiance' does not apply to a point light"),
    "nan position": (_set("lights", 0, "position", [NAN, 0.0]), "lights[0] (name 'bulb')",
                     "'position[0]' must be finite"),
    "inf intensity": (_set("lights", 0, "intensity", INF), "lights[0] (name 'bulb')",
                      "'intensity' must be finite"),
    "negative intensity": (_set("lights", 0, "intensity", -1.0), "lights[0] (name 'bulb')",
                           "'intensity' must be >= 0"),
    "no radiance": (_del("lights", 1, "radiance"), "lights[1]", "missing required key 'radiance'"),
    "nan radiance": (_set("lights", 1, "radiance", NAN), "lights[1]", "'radiance' must be finite"),
    "light side": (_set("lights", 1, "side", "down"), "lights[1]", "'side' must be one of"),
    "intensity on segment": (_set("lights", 1, "intensity", 1.0), "lights[1]",
                             "'intensity' does not apply to a segment light"),
    "zero-length light": (_set("lights", 1, "points", [[0.1, 0.9], [0.1, 0.9]]),
                          "lights[1], segment 0", "zero-length segment"),
    "lights not an array": (_set("lights", 3), "lights", "must be an array of tables"),
    # the document
    "top-level typo": (_set("materails", {}), "", "unknown top-level key 'materails'; "
                       "did you mean 'materials'?"),
    "scene name not a string": (_set("name", 3), "", "'name' must be a string"),
}


def _no_light(d):
    del d["lights"]
    del d["materials"]["lamp"]["emission"]
    del d["materials"]["lamp"]["emission_side"]


ERRORS["no light"] = (_no_light, "lights", "the scene has no light")


@pytest.mark.parametrize("case", list(ERRORS))
def test_error_names_file_and_place(case):
    edit, place, words = ERRORS[case]
    data = copy.deepcopy(FULL)
    edit(data)
    with pytest.raises(SceneError) as info:
        scene_from_dict(data, SRC)
    message = str(info.value)
    prefix = f"{SRC}: {place}: " if place else f"{SRC}: "
    assert message.startswith(prefix), message
    assert words in message, message
    assert "np." not in message, message


def test_error_in_a_quoted_material_name():
    data = copy.deepcopy(FULL)
    data["materials"]["it's a wall"] = {"type": "diffuse", "albedo": 2.0}
    with pytest.raises(SceneError) as info:
        scene_from_dict(data, SRC)
    assert str(info.value) == (f"{SRC}: materials.\"it's a wall\": 'albedo' must be <= 1.0, "
                               "got 2.0")


def test_errors_from_a_file(tmp_path):
    """TOML literals (nan, inf) and the file name as given."""
    text = (scenefile.SCENE_DIR / "furnace.toml").read_text()
    path = tmp_path / "broken.toml"
    path.write_text(text.replace("[1.0, -1.0], [1.0, 1.0]", "[1.0, -1.0], [nan, 1.0]"))
    with pytest.raises(SceneError, match=r"broken\.toml: shapes\[0\] \(name 'room'\): "
                                         r"'points\[2\]\[0\]' must be finite, got nan"):
        load_scene(path)
    path.write_text(text.replace("albedo = 0.5", "albedo = inf"))
    with pytest.raises(SceneError, match=r"broken\.toml: materials\.wall: 'albedo' must be finite"):
        load_scene(str(path))


def test_toml_syntax_error_gives_line_and_column(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n[camera]\nfov = 90.0.\n')
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: TOML syntax error")
    assert "line 3, column" in message


def test_unknown_builtin_lists_the_builtins():
    with pytest.raises(SceneError) as info:
        load_scene("nonexistent")
    message = str(info.value)
    assert message.startswith("nonexistent: ")
    assert all(name in message for name in BUILTINS)
    with pytest.raises(SceneError, match="did you mean 'cornell'"):
        load_scene("cornel")
    with pytest.raises(SceneError, match=r"no such file.*furnace_nonconvex"):
        load_scene("missing/scene.toml")


def test_unreadable_sources(tmp_path):
    with pytest.raises(SceneError, match="not a file"):
        load_scene(tmp_path)
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    with pytest.raises(SceneError, match="latin1.toml: the file is not UTF-8"):
        load_scene(path)
    with pytest.raises(SceneError):
        load_scene(3)
    with pytest.raises(SceneError, match="a scene must be a table"):
        scene_from_dict([1, 2], SRC)


def test_schema_covers_scene_types():
    assert tuple(scenefile._MATERIAL_KEYS) == MATERIAL_TYPES
    assert tuple(scenefile._CAMERA_KEYS) == CAMERA_TYPES


JUNK = ["x", True, 0, -1, 1e300, NAN, INF, [], [1.0], [[0.0, 0.0]], [["a", "b"]], {}, {"a": 1}]


def _tables(d, path=()):
    """Every (path, key) of every table in a parsed document."""
    for k, v in d.items():
        yield path, k
        if isinstance(v, dict):
            yield from _tables(v, path + (k,))
        elif isinstance(v, list) and v and all(isinstance(t, dict) for t in v):
            for i, t in enumerate(v):
                yield from _tables(t, path + (k, i))


@pytest.mark.parametrize("name", ["FULL", "cornell", "pool"])
def test_only_scene_errors(name):
    """Whatever a key holds, or if it is missing, the loader answers or raises SceneError."""
    base = FULL if name == "FULL" else builtin_dict(name)
    for path, key in list(_tables(base)):
        for value in JUNK + [None]:
            data = copy.deepcopy(base)
            table = data
            for k in path:
                table = table[k]
            if value is None:
                del table[key]
            else:
                table[key] = value
            try:
                scene_from_dict(data, "junk.toml")
            except SceneError as e:
                assert str(e).startswith("junk.toml"), str(e)


# --- round trip -------------------------------------------------------------------------


_toml_key = scenefile._key      # bare if it can be, quoted otherwise


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == INF else "-inf" if v == -INF else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_dumps(data, path=()):
    """A small TOML writer: tables as [sections], arrays of tables as [[sections]]."""
    def is_aot(v):
        return isinstance(v, list) and v and all(isinstance(t, dict) for t in v)

    head = ".".join(_toml_key(k) for k in path)
    lines = [f"[{head}]"] if path else []
    lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in data.items()
              if not isinstance(v, dict) and not is_aot(v)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", toml_dumps(v, path + (k,))]
        elif is_aot(v):
            for t in v:
                lines += ["", f"[[{'.'.join(_toml_key(p) for p in path + (k,))}]]"]
                lines += [f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in t.items()]
    return "\n".join(lines)


def assert_same_scene(a, b):
    assert (a.name, a.camera, a.materials, a.lights) == (b.name, b.camera, b.materials, b.lights)
    assert len(a.shapes) == len(b.shapes)
    for s, t in zip(a.shapes, b.shapes):
        assert (s.name, s.materials, s.closed) == (t.name, t.materials, t.closed)
        assert np.array_equal(s.points, t.points)


@pytest.mark.parametrize("name", ["FULL"] + list(BUILTINS))
def test_round_trip(name, tmp_path):
    data = copy.deepcopy(FULL) if name == "FULL" else builtin_dict(name)
    data["materials"]['odd "name".x'] = {"type": "mirror"}     # a key that must be quoted
    text = toml_dumps(data)
    assert tomllib.loads(text) == data
    path = tmp_path / "written.toml"
    path.write_text(text)
    assert_same_scene(load_scene(path), scene_from_dict(data, "written.toml"))
    # without a name, the scene is named after the file
    del data["name"]
    path.write_text(toml_dumps(data))
    assert load_scene(path).name == "written"
