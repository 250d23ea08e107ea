"""Scene files: TOML in, a validated :class:`~flatland.scene.Scene` out.

The format is documented in ``docs/scene_format.md``; the built-in scenes in
``flatland/scene/builtin/*.toml`` are examples of every part of it.

This module checks what only the file format knows: the layout of the tables, which
keys exist, which keys apply to which type (``ior`` on a dielectric, not on a diffuse
material), which are required, and that strings and booleans are strings and
booleans.  The values themselves (finite numbers, ranges, point pairs, segment
lengths, material references) are checked by the dataclasses of :mod:`flatland.scene.model`;
their :class:`SceneError` is re-raised here with the file and the TOML place in front,
e.g. ``cornell.toml: shapes[2] (name 'floor'), segment 0: zero-length segment ...``.
Defaults for optional keys are the dataclasses' defaults.
"""

from __future__ import annotations

import difflib
import json
import os
import re
import tomllib
from pathlib import Path

from ..errors import SceneError
from .model import CAMERA_TYPES, MATERIAL_TYPES, Camera, Material, PointLight, Scene, Shape

SCENE_DIR = Path(__file__).resolve().parent / "builtin"

LIGHT_TYPES = ("point", "segment")

_TOP_KEYS = ("name", "camera", "materials", "shapes", "lights")
_SHAPE_REQUIRED = ("points",)
_SHAPE_OPTIONAL = ("material", "materials", "closed", "name")
_EMISSION = ("emission", "emission_side")

# For each typed table: type -> (required keys, optional keys).  "type" is apart.
_CAMERA_KEYS = {
    "pinhole": (("position", "look_at", "pixels"), ("fov",)),
    "thin_lens": (("position", "look_at", "pixels", "aperture", "focus_distance"), ("fov",)),
}
_MATERIAL_KEYS = {
    "diffuse": (("albedo",), _EMISSION),
    "mirror": ((), ("reflectance",) + _EMISSION),
    "dielectric": (("ior",), ("ior_outside",) + _EMISSION),
    "glossy": (("albedo", "exponent"), _EMISSION),
}
# a segment light's keys -> the fields of its Material
_SEGMENT_LIGHT_FIELDS = {"radiance": "emission", "side": "emission_side"}
_LIGHT_KEYS = {
    "point": (("position", "intensity"), ("name",)),
    "segment": (("points", "radiance"), ("side", "closed", "name")),
}


def builtin_names() -> list[str]:
    """The names of the built-in scenes (``flatland/scene/builtin/<name>.toml``), sorted."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.toml"))


def load_scene(source) -> Scene:
    """Load a scene from a ``.toml`` file or by the name of a built-in scene.

    ``source`` is a path (``str`` or ``os.PathLike``) or a built-in name such as
    ``"cornell"`` (see :func:`builtin_names`).  A bare name is looked up among the
    built-ins first.  Every problem raises :class:`SceneError` naming the file.
    """
    path, label = _resolve(source)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(label, f"TOML syntax error: {e}") from None
    except UnicodeDecodeError as e:
        raise SceneError(label, f"the file is not UTF-8 text ({e})") from None
    except OSError as e:
        raise SceneError(label, f"cannot read the file: {e.strerror or e}") from None
    return scene_from_dict(data, label)


def scene_from_dict(data: dict, source: str) -> Scene:
    """Build a scene from the parsed TOML document ``data``.

    ``source`` names the document in error messages (a file name).  The scene's name
    defaults to the stem of ``source``.
    """
    if not isinstance(data, dict):
        raise SceneError(source, f"a scene must be a table, got {_kind(data)}")
    _check_keys(source, "", data, (), _TOP_KEYS)
    name = data.get("name", Path(source).stem or "scene")
    _expect(source, "", name, str, "name")

    camera = _camera(source, _table(source, "camera", data.get("camera"), required=True))

    materials = {}
    for mname, table in _table(source, "materials", data.get("materials", {})).items():
        materials[mname] = _material(source, mname, table)

    shapes = [_shape(source, i, table)
              for i, table in enumerate(_array_of_tables(source, "shapes", data.get("shapes", [])))]

    point_lights = []
    for i, table in enumerate(_array_of_tables(source, "lights", data.get("lights", []))):
        light = _light(source, i, table, materials)
        if isinstance(light, PointLight):
            point_lights.append(light)
        else:
            material, shape = light
            materials[material.name] = material
            shapes.append(shape)

    try:
        return Scene(camera=camera, materials=materials, shapes=shapes,
                     lights=point_lights, name=name)
    except SceneError as e:
        raise SceneError(_at(source, e.where), e.problem) from None


# ---------------------------------------------------------------------------------
# the tables


def _camera(src: str, table: dict) -> Camera:
    kind = _type(src, "camera", table, "camera", CAMERA_TYPES, default="pinhole")
    _check_type_keys(src, "camera", table, "camera", kind, _CAMERA_KEYS)
    try:
        return Camera(**table)
    except SceneError as e:
        raise _relocated(e, src, "camera", "camera") from None


def _material(src: str, mname: str, table) -> Material:
    place = "materials." + _key(mname)
    table = _table(src, place, table)
    kind = _type(src, place, table, "material", MATERIAL_TYPES)
    _check_type_keys(src, place, table, "material", kind, _MATERIAL_KEYS)
    if "emission_side" in table and "emission" not in table:
        raise SceneError(_at(src, place), "'emission_side' is set but 'emission' is not: "
                         "add 'emission' (the emitted radiance) or remove 'emission_side'")
    try:
        return Material(name=mname, **table)
    except SceneError as e:
        raise _relocated(e, src, place, f"material '{mname}'") from None


def _shape(src: str, i: int, table: dict) -> Shape:
    place = _place("shapes", i, table)
    _check_keys(src, place, table, _SHAPE_REQUIRED, _SHAPE_REQUIRED + _SHAPE_OPTIONAL)
    name = table.get("name", "")
    closed = table.get("closed", False)
    _expect(src, place, name, str, "name")
    _expect(src, place, closed, bool, "closed")
    has_one, has_many = "material" in table, "materials" in table
    if has_one == has_many:
        raise SceneError(_at(src, place), "give either 'material' (one name for every segment) "
                         "or 'materials' (a list, one name per segment)"
                         + (", not both" if has_one else ""))
    if has_one:
        mats = _expect(src, place, table["material"], str, "material")
    else:
        mats = _expect(src, place, table["materials"], list, "materials")
    try:
        return Shape(points=table["points"], materials=mats, closed=closed, name=name)
    except SceneError as e:
        raise _relocated(e, src, place, name or "shape") from None


def _light(src: str, i: int, table: dict, materials: dict):
    """A PointLight, or (Material, Shape) for a segment light."""
    place = _place("lights", i, table)
    kind = _type(src, place, table, "light", LIGHT_TYPES)
    _check_type_keys(src, place, table, "light", kind, _LIGHT_KEYS)
    name = _expect(src, place, table.get("name", f"lights[{i}]"), str, "name")
    if kind == "point":
        try:
            return PointLight(position=table["position"], intensity=table["intensity"], name=name)
        except SceneError as e:
            raise _relocated(e, src, place, name) from None

    # a segment light: a polyline with an emitting, non-reflecting diffuse material
    mname = f"lights[{i}]"
    while mname in materials:          # a user material may be called "lights[0]"
        mname += "'"
    emission = {_SEGMENT_LIGHT_FIELDS[k]: table[k] for k in ("radiance", "side") if k in table}
    try:
        material = Material(name=mname, type="diffuse", albedo=0.0, **emission)
    except SceneError as e:
        problem = e.problem
        for key, field in _SEGMENT_LIGHT_FIELDS.items():
            problem = problem.replace(f"'{field}'", f"'{key}'")
        raise SceneError(_at(src, place), problem) from None
    closed = _expect(src, place, table.get("closed", False), bool, "closed")
    try:
        shape = Shape(points=table["points"], materials=(mname,), closed=closed, name=name)
    except SceneError as e:
        raise _relocated(e, src, place, name) from None
    return material, shape


# ---------------------------------------------------------------------------------
# checks and messages


def _resolve(source) -> tuple[Path, str]:
    """The file to read and the label used in messages."""
    if not isinstance(source, (str, os.PathLike)):
        raise SceneError("load_scene", f"expected a path or a built-in scene name, got {source!r}")
    text = os.fspath(source)
    names = builtin_names()
    listing = f"built-in scenes: {', '.join(names)}"
    if isinstance(source, str) and source in names:
        return SCENE_DIR / f"{source}.toml", f"{source}.toml"
    path = Path(text)
    if path.is_file():
        return path, text
    if path.exists():
        raise SceneError(text, "not a file")
    if path.suffix == ".toml" or "/" in text or os.sep in text:
        raise SceneError(text, f"no such file ({listing})")
    close = difflib.get_close_matches(text, names, n=1)
    guess = f"; did you mean {close[0]!r}?" if close else ""
    raise SceneError(text, f"neither a file nor a built-in scene{guess} ({listing})")


def _at(src: str, place: str) -> str:
    return f"{src}: {place}" if place else src


def _key(name: str) -> str:
    """A table key as written in TOML: bare if it can be, quoted otherwise."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def _place(array: str, i: int, table: dict) -> str:
    name = table.get("name")
    return f"{array}[{i}]" + (f" (name {name!r})" if isinstance(name, str) and name else "")


def _relocated(err: SceneError, src: str, place: str, inner: str) -> SceneError:
    """``err`` raised by the model (scene/model.py) at ``inner[, detail]``, moved to ``src: place[, detail]``."""
    if err.where.startswith(inner):
        rest = err.where[len(inner):]
    else:
        rest = f" ({err.where})" if err.where else ""
    return SceneError(_at(src, place) + rest, err.problem)


def _kind(value) -> str:
    """The value as written (cut to 60 characters: a message stays one readable line)
    and its TOML type."""
    names = {str: "a string", bool: "a boolean", int: "an integer", float: "a number",
             list: "an array", dict: "a table"}
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "…"
    return f"{text} ({names.get(type(value), type(value).__name__)})"


def _expect(src: str, place: str, value, kind: type, key: str):
    """``value`` (of ``key`` in the table at ``place``) if it is a ``kind``."""
    if not isinstance(value, kind):
        what = {str: "a string", bool: "true or false", list: "an array"}[kind]
        raise SceneError(_at(src, place), f"'{key}' must be {what}, got {_kind(value)}")
    return value


def _table(src: str, place: str, value, required: bool = False) -> dict:
    if value is None and required:
        raise SceneError(src, f"missing required table [{place}]")
    if not isinstance(value, dict):
        raise SceneError(_at(src, place), f"must be a table ([{place}]), got {_kind(value)}")
    return value


def _array_of_tables(src: str, place: str, value) -> list:
    if not isinstance(value, list):
        raise SceneError(_at(src, place), f"must be an array of tables ([[{place}]] entries), "
                         f"got {_kind(value)}")
    for i, t in enumerate(value):
        if not isinstance(t, dict):
            raise SceneError(_at(src, f"{place}[{i}]"), f"must be a table (a [[{place}]] "
                             f"entry), got {_kind(t)}")
    return value


def _type(src, place, table, what, types, default=None) -> str:
    kind = table.get("type", default)
    where = _at(src, place)
    if kind is None:
        raise SceneError(where, f"missing required key 'type' (one of {', '.join(types)})")
    if not isinstance(kind, str) or kind not in types:
        close = difflib.get_close_matches(kind, types, n=1) if isinstance(kind, str) else []
        guess = f"; did you mean {close[0]!r}?" if close else ""
        raise SceneError(where, f"unknown {what} type {kind!r}{guess} "
                         f"(expected one of {', '.join(types)})")
    return kind


def _check_type_keys(src, place, table, what, kind, schema):
    """Keys of a typed table: those of ``kind``; keys of the other types are named as such."""
    required, optional = schema[kind]
    others = {}
    for other, (req, opt) in schema.items():
        for k in req + opt:
            others.setdefault(k, []).append(other)
    _check_keys(src, place, table, required, ("type",) + required + optional,
                others=others, what=f"{kind} {what}")


def _check_keys(src, place, table, required, allowed, others=None, what=None):
    """Unknown keys first (a typo is the likelier mistake), then missing ones."""
    where = _at(src, place)
    others = others or {}
    for key in table:
        if key in allowed:
            continue
        if key in others:
            raise SceneError(where, f"'{key}' does not apply to a {what} (it is a key of "
                             f"{' and '.join(others[key])}); a {what} takes: "
                             f"{', '.join(allowed)}")
        close = difflib.get_close_matches(key, list(allowed) + list(others), n=1)
        guess = f"; did you mean {close[0]!r}?" if close else ""
        label = f"{what} key" if what else ("top-level key" if not place else "key")
        raise SceneError(where, f"unknown {label} {key!r}{guess} (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in table:
            raise SceneError(where, f"missing required key {key!r}")
