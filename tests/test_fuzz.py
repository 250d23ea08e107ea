"""Fuzzed input (hypothesis): every scene either renders finite images or is refused in one line.

Three kinds of input, each drawn by a hypothesis strategy:

* scenes built in Python (``Scene``, ``Shape``, ``Material``, ``Camera``, ``PointLight``)
  from random polylines — self-intersecting, collinear, with coincident points, at
  huge and tiny scales — random materials of every type, and random cameras;
* parsed TOML documents (random tables and values, and built-in scenes with keys
  dropped, retyped or misspelt) given to ``scene_from_dict``;
* TOML-ish text: the built-in scene files with characters cut, doubled or replaced,
  given to ``load_scene`` and to the command line.

The property: building or loading either succeeds or raises :class:`SceneError` whose
message is one line naming a place; a scene that is accepted renders (every length
1 … 3, every technique) to finite, non-negative images and standard errors.  Any other
exception, a NaN or an Inf is a failure.  A watchdog (``faulthandler``) ends the run
with every thread's stack if one example hangs.

Reproducible in CI: the ``fuzz-ci`` profile is derandomized (the examples follow from
the test's source) with a fixed number of examples and no example database; it is
the profile of the quick suite.  ``fuzz-slow`` draws many more examples, in the
tests marked slow.  ``HYPOTHESIS_PROFILE=fuzz-slow`` selects it for a whole run.
"""

from __future__ import annotations

import faulthandler
import math
import os
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from flatland import Camera, Material, PointLight, Scene, Shape, load_scene
from flatland.cli import main as cli_main
from flatland.errors import SceneError
from flatland.integrators.bpt import render_bpt
from flatland.scene import scene_from_dict
from flatland.scene import file as scenefile
from flatland.scene.model import (CAMERA_TYPES, EMISSION_SIDES, MATERIAL_TYPES, MAX_COORDINATE,
                                  MAX_EMISSION, MIN_FOV, MIN_SEGMENT)

_COMMON = dict(derandomize=True, database=None, deadline=None, print_blob=False,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                      HealthCheck.filter_too_much])
settings.register_profile("fuzz-ci", max_examples=100, **_COMMON)
settings.register_profile("fuzz-slow", max_examples=1500, **_COMMON)
CI = settings.get_profile(os.environ.get("HYPOTHESIS_PROFILE", "fuzz-ci"))
SLOW = settings.get_profile("fuzz-slow")

#: seconds any one test of this module may run before the watchdog dumps every
#: thread's stack and ends the run (a hang is a failure, not a wait)
WATCHDOG = 600


@pytest.fixture(autouse=True)
def watchdog():
    faulthandler.dump_traceback_later(WATCHDOG, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


def assert_refusal(err: SceneError):
    """A refusal is one line that names a place (the key, shape, material or flag)."""
    msg = str(err)
    assert "\n" not in msg, f"a refusal must be one line: {msg!r}"
    assert err.where, f"a refusal must name the place: {msg!r}"
    assert err.problem.strip(), msg
    assert len(msg) < 600, f"a refusal must be short: {msg!r}"


# ---------------------------------------------------------------- strategies

#: the length scales a scene may come in: 1e-6 … 1e6 must render; beyond, refusal or render
#: (the range the model accepts is drawn three times as often as what lies outside it)
IN_RANGE = [1e-12, 1e-9, 1e-6, 1e-3, 1.0, 1e3, 1e6, 1e9, 1e12]
SCALES = 3 * IN_RANGE + [1e-300, 1e-30, 1e15, 1e30, 1e150, 1e300]


@st.composite
def polylines(draw, scale):
    """2 … 7 points at the given scale: random, collinear, with repeated (coincident)
    points, or closing on themselves; self-intersection comes for free."""
    n = draw(st.integers(2, 7))
    kind = draw(st.sampled_from(["random", "collinear", "repeats", "grid"]))
    unit = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)
    if kind == "collinear":
        a, b = np.array([draw(unit), draw(unit)]), np.array([draw(unit), draw(unit)])
        ts = draw(st.lists(st.floats(-2.0, 2.0), min_size=n, max_size=n))
        pts = [a + t * (b - a) for t in ts]
    elif kind == "grid":            # few distinct values: coincident and axis-aligned points
        v = st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0])
        pts = [np.array([draw(v), draw(v)]) for _ in range(n)]
    else:
        pts = [np.array([draw(unit), draw(unit)]) for _ in range(n)]
        if kind == "repeats":
            for _ in range(draw(st.integers(1, 3))):
                i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
                pts[i] = pts[j].copy()
    if draw(st.integers(0, 3)):   # most keep only coincident points that are not neighbours
        pts = [p for i, p in enumerate(pts) if i == 0 or not np.array_equal(p, pts[i - 1])]
        if len(pts) < 2:
            pts.append(pts[0] + np.array([1.0, 0.0]))
    offset = np.array([draw(unit), draw(unit)]) * draw(st.sampled_from([0.0, 1.0, 1e3]))
    return [tuple(((p + offset) * scale).tolist()) for p in pts]


def materials(name):
    number = st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0, 1e-300, 1 - 1e-16]))
    return st.builds(
        Material, name=st.just(name), type=st.sampled_from(MATERIAL_TYPES),
        albedo=number, reflectance=number,
        ior=st.one_of(st.floats(1e-3, 10.0), st.sampled_from([1.0, 1.0001, 4.0, 1e-300, 1e300])),
        ior_outside=st.one_of(st.just(1.0), st.floats(1e-3, 10.0)),
        exponent=st.one_of(st.floats(0.0, 1e3), st.sampled_from([0.0, 1e6, 1e7, 1e12, 1e300])),
        emission=st.one_of(st.just(0.0), st.floats(0.0, 100.0),
                           st.sampled_from([1e-300, 1e-30, 1e30, MAX_EMISSION, 1e300])),
        emission_side=st.sampled_from(EMISSION_SIDES))


@st.composite
def cameras(draw, scale):
    unit = st.floats(-1.5, 1.5, allow_subnormal=False)
    pos = (draw(unit) * scale, draw(unit) * scale)
    look = (draw(unit) * scale, draw(unit) * scale)
    kind = draw(st.sampled_from(CAMERA_TYPES))
    fov = draw(st.one_of(st.floats(1e-6, 179.999),
                         st.sampled_from([1e-300, MIN_FOV, 1e-7, 179.9999999])))
    pixels = draw(st.integers(1, 8))
    lens = {}
    if kind == "thin_lens":
        lens = dict(aperture=draw(st.floats(1e-9, 1.0)) * scale,
                    focus_distance=draw(st.floats(1e-9, 3.0)) * scale)
    return Camera(position=pos, look_at=look, fov=fov, pixels=pixels, type=kind, **lens)


@st.composite
def scenes(draw):
    """A scene, or the SceneError the model raised while building it."""
    scale = draw(st.sampled_from(SCALES))
    try:
        mats = {f"m{i}": draw(materials(f"m{i}")) for i in range(draw(st.integers(1, 4)))}
        shapes = []
        for _ in range(draw(st.integers(1, 4))):
            pts = draw(polylines(scale))
            closed = draw(st.booleans()) and len(pts) >= 3
            n_seg = len(pts) if closed else len(pts) - 1
            names = draw(st.lists(st.sampled_from(sorted(mats)), min_size=n_seg, max_size=n_seg))
            shapes.append(Shape(pts, names, closed=closed))
        lights = [PointLight((draw(st.floats(-1.5, 1.5)) * scale, draw(st.floats(-1.5, 1.5)) * scale),
                             draw(st.one_of(st.floats(0.0, 10.0),
                                            st.sampled_from([1e-300, MAX_EMISSION, 1e300]))))
                  for _ in range(draw(st.integers(0, 2)))]
        camera = draw(cameras(scale))
        return Scene(camera=camera, materials=mats, shapes=shapes, lights=lights, name="fuzz")
    except SceneError as e:
        return e


def assert_renders_finite(scene, mis="balance", spp=3, kmax=3):
    r = render_bpt(scene, 1, kmax, spp=spp, seed=1, mis=mis)
    for t in r.lengths:
        for name in ("unweighted", "unweighted_stderr", "weighted", "weighted_stderr",
                     "image", "image_stderr"):
            a = getattr(t, name)
            assert np.all(np.isfinite(a)), f"k={t.length}: non-finite {name}: {a}"
            assert np.all(a >= 0), f"k={t.length}: negative {name}: {a}"
    assert np.all(np.isfinite(r.image)) and np.all(np.isfinite(r.image_stderr))
    return r


def build_and_render(scene_or_error, mis):
    if isinstance(scene_or_error, SceneError):
        assert_refusal(scene_or_error)
        return
    try:
        assert_renders_finite(scene_or_error, mis)
    except SceneError as e:       # refused at render time (e.g. by compile_scene): one line
        assert_refusal(e)


HEURISTIC = st.sampled_from(["balance", "power", "max", "uniform", "none"])


@settings(CI, max_examples=2 * CI.max_examples)
@given(scenes(), HEURISTIC)
def test_random_scenes_render_finite_or_are_refused(scene, mis):
    build_and_render(scene, mis)


@pytest.mark.slow
@SLOW
@given(scenes(), HEURISTIC)
def test_random_scenes_render_finite_or_are_refused_many(scene, mis):
    build_and_render(scene, mis)


# --------------------------------------------------- parsed documents (dicts)

def builtin_dict(name):
    with open(scenefile.SCENE_DIR / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


BUILTINS = scenefile.builtin_names()

#: any TOML value (TOML has no null): scalars of every type, arrays and tables
toml_scalars = st.one_of(
    st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True),
    st.text(max_size=8), st.sampled_from(["diffuse", "mirror", "glossy", "dielectric", "point",
                                          "segment", "pinhole", "thin_lens", "front", "wall"]))
toml_values = st.recursive(toml_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)

KEYS = sorted({k for _, (req, opt) in {**scenefile._CAMERA_KEYS, **scenefile._MATERIAL_KEYS,
                                       **scenefile._LIGHT_KEYS}.items() for k in req + opt}
              | {"type", "points", "material", "materials", "closed", "name", "camera", "shapes",
                 "lights"})


def _paths(doc, prefix=()):
    """Every (path, value) of a nested document of tables and arrays."""
    yield prefix, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated_documents(draw):
    """A built-in scene's document with 1 … 4 mutations: a value replaced by any TOML
    value, a key dropped, renamed (to another valid key or a typo) or added."""
    doc = builtin_dict(draw(st.sampled_from(BUILTINS)))
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p, _ in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        last = path[-1]
        op = draw(st.sampled_from(["replace", "drop", "rename", "add", "scale"]))
        if op == "replace":
            parent[last] = draw(toml_values)
        elif op == "drop":
            del parent[last]
        elif op == "scale" and isinstance(parent[last], (int, float)) and not isinstance(parent[last], bool):
            parent[last] = parent[last] * draw(st.sampled_from([-1, 0, 1e-300, 1e-9, 1e9, 1e300, math.inf]))
        elif isinstance(parent, dict):
            if op == "rename":
                new = draw(st.one_of(st.sampled_from(KEYS), st.text(max_size=6)))
                parent[new] = parent.pop(last)
            else:
                parent[draw(st.sampled_from(KEYS))] = draw(toml_values)
    return doc


def load_document(doc):
    try:
        return scene_from_dict(doc, "fuzz.toml")
    except SceneError as e:
        assert_refusal(e)
        assert str(e).startswith("fuzz.toml"), f"a file's refusal names the file: {e}"
        return None


@CI
@given(mutated_documents())
def test_mutated_documents_load_or_are_refused(doc):
    scene = load_document(doc)
    if scene is not None:
        build_and_render(scene.with_camera(pixels=min(scene.camera.pixels, 8)), "balance")


@CI
@given(st.dictionaries(st.sampled_from(["name", "camera", "materials", "shapes", "lights", "x"]),
                       toml_values, max_size=5))
def test_random_documents_are_refused_in_one_line(doc):
    load_document(doc)


@pytest.mark.slow
@SLOW
@given(mutated_documents())
def test_mutated_documents_load_or_are_refused_many(doc):
    test_mutated_documents_load_or_are_refused.hypothesis.inner_test(doc)


# ------------------------------------------------------ TOML-ish text (files)

@st.composite
def mangled_text(draw):
    """A built-in scene file with characters cut, doubled, swapped or replaced."""
    text = (scenefile.SCENE_DIR / f"{draw(st.sampled_from(BUILTINS))}.toml").read_text()
    for _ in range(draw(st.integers(1, 5))):
        i = draw(st.integers(0, len(text) - 1))
        j = min(len(text), i + draw(st.integers(0, 12)))
        op = draw(st.sampled_from(["cut", "double", "replace", "insert"]))
        noise = draw(st.text(alphabet=st.sampled_from(list('[]{}=",.#\n 0123456789-e+aAzé\x00\t\'')),
                             max_size=6))
        if op == "cut":
            text = text[:i] + text[j:]
        elif op == "double":
            text = text[:j] + text[i:j] + text[j:]
        elif op == "replace":
            text = text[:i] + noise + text[j:]
        else:
            text = text[:i] + noise + text[i:]
    return text


def check_file(tmp_path, text, binary=False):
    path = tmp_path / "fuzz.toml"
    path.write_bytes(text) if binary else path.write_text(text, encoding="utf-8",
                                                          errors="surrogatepass")
    try:
        load_scene(path)
    except SceneError as e:
        assert_refusal(e)
        assert str(e).startswith(str(path)), e


@CI
@given(text=mangled_text())
def test_mangled_files_load_or_are_refused(tmp_path_factory, text):
    check_file(tmp_path_factory.mktemp("fuzz"), text)


@CI
@given(data=st.binary(max_size=200))
def test_binary_files_are_refused_in_one_line(tmp_path_factory, data):
    check_file(tmp_path_factory.mktemp("fuzz"), data, binary=True)


@pytest.mark.slow
@SLOW
@given(text=mangled_text())
def test_mangled_files_load_or_are_refused_many(tmp_path_factory, text):
    check_file(tmp_path_factory.mktemp("fuzz"), text)


@settings(CI, max_examples=15)
@given(text=mangled_text())
def test_the_command_line_refuses_a_mangled_file_in_one_line(tmp_path_factory, text):
    """Through ``flatland render``: exit 0 (rendered), or 2 with one line on stderr."""
    import contextlib
    import io
    path = tmp_path_factory.mktemp("fuzz") / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli_main(["render", str(path), "--length", "2", "--spp", "2", "--pixels", "4",
                           "--quiet"])
    lines = err.getvalue().strip().splitlines()
    if status == 0:
        assert not lines, err.getvalue()
    else:
        assert status == 2 and len(lines) == 1, (status, err.getvalue())
        assert lines[0].startswith(f"flatland: error: {path}"), lines[0]


# ------------------------------------- what the fuzzing found, kept as regressions

def _refused(build, where, words):
    with pytest.raises(SceneError) as e:
        build()
    assert_refusal(e.value)
    assert e.value.where.startswith(where) and words in e.value.problem, str(e.value)


def test_found_an_intensity_that_overflows_is_refused():
    """I = 1e300 seen from 1e-9 away made an Inf estimate (and a NaN standard error)."""
    _refused(lambda: PointLight((0.0, 0.0), 1e300), "point light", "must be <=")
    _refused(lambda: Material("lamp", emission=1e300), "material 'lamp'", "must be <=")


def test_found_coordinates_whose_squares_overflow_are_refused():
    """A camera at x = -9e299 made render_chunks divide by zero; points at 1e150 too."""
    _refused(lambda: Camera(position=(-9e299, 0.0), look_at=(1.0, 0.0)), "camera", "too far out")
    _refused(lambda: Shape([(0.0, 0.0), (0.0, 1e150)], "m"), "shape", "too far out")
    doc = builtin_dict("thin_lens")
    doc["camera"]["position"] = [-9e299, 0.0]
    with pytest.raises(SceneError, match=r"^fuzz.toml: camera: 'position' = .* too far out"):
        scene_from_dict(doc, "fuzz.toml")


def test_found_a_field_of_view_whose_importance_overflows_is_refused():
    """fov = 1e-300 degrees makes the camera importance 1/Δu overflow."""
    _refused(lambda: Camera(fov=1e-300), "camera", "'fov' must be >=")


def test_a_tiny_segment_is_refused_as_too_short_not_as_zero_length():
    _refused(lambda: Shape([(0.0, 0.0), (1e-13, 0.0)], "m"), "shape, segment 0", "shorter than")


@pytest.mark.parametrize("scale", [MIN_SEGMENT * 20, 1.0, MAX_COORDINATE / 2])
def test_the_edges_of_the_range_render_finite(scale):
    """The limits themselves render: a room at 2e-11 … 5e14, the brightest emission and
    point light, the narrowest field of view, a segment just above the shortest."""
    room = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    short = max(scale, 1.0) * MIN_SEGMENT * 1.5
    for fov in (MIN_FOV, 90.0, 179.9999):
        scene = Scene(camera=Camera(position=(0.1 * scale, 0.0), look_at=(scale, 0.2 * scale),
                                    fov=fov, pixels=4),
                      materials={"wall": Material("wall", albedo=0.9, emission=MAX_EMISSION),
                                 "glass": Material("glass", type="dielectric", ior=4.0),
                                 "plate": Material("plate", type="glossy", albedo=1.0,
                                                   exponent=1e7)},
                      shapes=[Shape([(x * scale, y * scale) for x, y in room], "wall",
                                    closed=True),
                              Shape([(0.5 * scale, 0.0), (0.5 * scale + short, 0.0)], "glass"),
                              Shape([(-0.5 * scale, 0.5 * scale), (-0.5 * scale, -0.5 * scale)],
                                    "plate")],
                      lights=[PointLight((0.2 * scale, 0.3 * scale), MAX_EMISSION)])
        for mis in ("balance", "none"):
            assert_renders_finite(scene, mis, spp=8, kmax=4)


def test_found_a_camera_on_a_segment_renders_finite():
    """A camera on an emitting segment along its view direction made the kernels divide
    by zero: its first hit lay 1e-242 away, a distance whose square underflows to 0 (the
    walk now ends there, as at an edge of length 0: kernels/subpath.py)."""
    for y in (-1.66124637e-242, -1e-242, 0.0, -1e-20):
        for pixels in (1, 2):
            scene = Scene(camera=Camera(position=(0.0, 0.0), look_at=(0.0, 1e-9), fov=1.0,
                                        pixels=pixels),
                          materials={"m0": Material("m0", albedo=0.0, emission=1.0)},
                          shapes=[Shape([(0.0, 1e-9), (0.0, y)], "m0")])
            assert_renders_finite(scene, spp=3, kmax=3)


def test_found_coincident_segments_render_finite():
    """A polyline that retraces itself (and so a box standing on a floor): a ray leaving
    one of two coincident segments met the other at its own origin, an edge of length 0,
    and the kernels divided by zero (kernels/subpath.py now ends such a walk)."""
    mats = {"m0": Material("m0", albedo=1.0), "m1": Material("m1", albedo=0.0, emission=1.0)}
    pts = [(-1e-9, -1e-9), (-1e-9, -5e-10), (-1e-9, -1e-9), (-5e-10, -1e-9), (-1e-9, 0.0),
           (-5e-10, -1e-9), (-1e-9, -1e-9)]
    retraced = Scene(camera=Camera(position=(-1.5000000000000002e-9, 0.0), look_at=(0.0, 0.0),
                                   fov=1.0, pixels=2),
                     materials=mats, shapes=[Shape(pts, ("m0",) * 5 + ("m1",))])
    box = Scene(camera=Camera(position=(0.0, 1.0), look_at=(0.0, 0.0), pixels=8),
                materials={"floor": Material("floor", albedo=0.5, emission=1.0),
                           "box": Material("box", albedo=0.8)},
                shapes=[Shape([(2.0, 0.0), (-2.0, 0.0)], "floor"),
                        Shape([(-0.3, 0.0), (0.3, 0.0), (0.3, 0.4), (-0.3, 0.4)], "box",
                              closed=True)])
    for scene in (retraced, box):
        for mis in ("balance", "uniform", "none"):
            assert_renders_finite(scene, mis, spp=16, kmax=4)


def test_found_a_refusal_that_quoted_a_whole_array():
    """A [[lights]] array with one entry that is not a table was refused by quoting the
    whole array (600 characters); now the entry is named and long values are cut."""
    doc = builtin_dict("veach_mis")
    doc["lights"].insert(1, [[], False, [False, 1.35e16, -5.17e147]])
    with pytest.raises(SceneError) as e:
        scene_from_dict(doc, "fuzz.toml")
    assert_refusal(e.value)
    assert e.value.where == "fuzz.toml: lights[1]" and "must be a table" in e.value.problem
    assert len(str(e.value)) < 160, str(e.value)
