"""The scene model: plain data, validated on construction.

A scene is a set of polylines (``Shape``) whose segments carry a ``Material``, point
lights, and a 1D ``Camera``.  Everything here is ordinary Python; :func:`flatland.scene.compile_scene`
(``scene/compile.py``) turns a scene into the flat arrays
(:class:`flatland.kernels.scenedata.SceneData`) that the numba kernels read.

Orientation.  A segment runs from ``points[i]`` to ``points[i+1]``.  Its *front* is the
side on your right as you walk along it, i.e. the unit normal is the edge direction
turned clockwise by 90°: ``n = (e_y, -e_x) / |e|``.  A polygon wound counter-clockwise
therefore faces outward, its front normals pointing away from its interior.

* One-sided emission (``emission_side = "front"`` or ``"back"``) emits on that side.
* A dielectric holds its index of refraction ``ior`` on the *back* side and
  ``ior_outside`` (default 1, vacuum/air) on the front side: a counter-clockwise
  polygon of glass is glass inside.  A horizontal water surface drawn from right to
  left has its front (air) up and its back (water) down.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError

MATERIAL_TYPES = ("diffuse", "mirror", "dielectric", "glossy")
EMISSION_SIDES = ("both", "front", "back")
CAMERA_TYPES = ("pinhole", "thin_lens")

# The range the renderer computes in.  With coordinates (and a lens's width and focus
# distance) within ±MAX_COORDINATE, radiance and intensity at most MAX_EMISSION, and a
# field of view of at least MIN_FOV degrees, every product the kernels form — Le or I
# times geometry terms 1/r (r down to 1e-12 of the scene, MIN_SEGMENT), the camera
# importance 1/(Δu cos³θ), and the squares summed for standard errors — stays far inside
# float64 (~1.8e308).  Beyond them an estimate or its square overflows to Inf, which the
# fuzz tests (tests/test_fuzz.py) found: an intensity of 1e300 seen from 1e-9, a camera
# at 1e300 whose distances squared overflow.
MAX_COORDINATE = 1e15
MAX_EMISSION = 1e100
MIN_FOV = 1e-9
#: the shortest segment, relative to the largest coordinate of its shape (or 1)
MIN_SEGMENT = 1e-12


def _shown(value) -> str:
    """repr(value), cut to 60 characters, so that a message stays one readable line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "…"


def _finite(where: str, name: str, value, low=None, high=None, low_open=False):
    if isinstance(value, (bool, str, bytes)):
        raise SceneError(where, f"'{name}' must be a number, got {_shown(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SceneError(where, f"'{name}' must be a number, got {_shown(value)}") from None
    if not math.isfinite(x):
        raise SceneError(where, f"'{name}' must be finite, got {_shown(value)}")
    if low is not None and (x < low or (low_open and x == low)):
        bound = f"> {low}" if low_open else f">= {low}"
        raise SceneError(where, f"'{name}' must be {bound}, got {x}")
    if high is not None and x > high:
        raise SceneError(where, f"'{name}' must be <= {high}, got {x}")
    return x


def _point(where: str, name: str, value) -> tuple[float, float]:
    try:
        seq = list(value)
    except TypeError:
        raise SceneError(where, f"'{name}' must be a pair [x, y], got {_shown(value)}") from None
    if len(seq) != 2:
        raise SceneError(where, f"'{name}' must be a pair [x, y], got {_shown(value)}")
    xy = (_finite(where, f"{name}[0]", seq[0]), _finite(where, f"{name}[1]", seq[1]))
    if max(abs(xy[0]), abs(xy[1])) > MAX_COORDINATE:
        raise SceneError(where, f"'{name}' = {list(xy)} is too far out: coordinates must lie "
                         f"within ±{MAX_COORDINATE:g} (scale the scene down)")
    return xy


@dataclass(frozen=True)
class Material:
    """A surface's scattering and emission.

    type        ``diffuse``: Lambertian, f = albedo / 2 (two-sided).
                ``mirror``: perfect specular reflection with ``reflectance``.
                ``dielectric``: Snell + exact unpolarized Fresnel; ``ior`` on the back
                side, ``ior_outside`` on the front.
                ``glossy``: normalized Phong lobe around the mirror direction with
                ``exponent`` and ``albedo`` (the albedo at normal incidence).
    emission    emitted radiance Le (W·m⁻¹·rad⁻¹), uniform in angle; 0 = not a light.
    emission_side  ``both`` | ``front`` | ``back``.
    """

    name: str
    type: str = "diffuse"
    albedo: float = 0.5
    reflectance: float = 1.0
    ior: float = 1.5
    ior_outside: float = 1.0
    exponent: float = 100.0
    emission: float = 0.0
    emission_side: str = "both"

    def __post_init__(self):
        where = f"material '{self.name}'"
        if self.type not in MATERIAL_TYPES:
            raise SceneError(where, f"unknown material type {self.type!r}; "
                             f"expected one of {', '.join(MATERIAL_TYPES)}")
        object.__setattr__(self, "albedo", _finite(where, "albedo", self.albedo, 0.0, 1.0))
        object.__setattr__(self, "reflectance",
                           _finite(where, "reflectance", self.reflectance, 0.0, 1.0))
        object.__setattr__(self, "ior", _finite(where, "ior", self.ior, 0.0, low_open=True))
        object.__setattr__(self, "ior_outside",
                           _finite(where, "ior_outside", self.ior_outside, 0.0, low_open=True))
        object.__setattr__(self, "exponent", _finite(where, "exponent", self.exponent, 0.0))
        object.__setattr__(self, "emission",
                           _finite(where, "emission", self.emission, 0.0, MAX_EMISSION))
        if self.emission_side not in EMISSION_SIDES:
            raise SceneError(where, f"'emission_side' must be one of {', '.join(EMISSION_SIDES)}, "
                             f"got {self.emission_side!r}")


@dataclass(frozen=True)
class Shape:
    """A polyline.  ``materials`` has one name per segment (a single name is repeated)."""

    points: np.ndarray
    materials: tuple[str, ...]
    closed: bool = False
    name: str = ""

    def __post_init__(self):
        where = self.name or "shape"
        pts = [_point(where, f"points[{i}]", p) for i, p in enumerate(_as_list(where, "points", self.points))]
        if len(pts) < 2:
            raise SceneError(where, "'points' needs at least two points")
        if self.closed and len(pts) < 3:
            raise SceneError(where, "a closed shape needs at least three points")
        pts = np.array(pts, dtype=np.float64)
        object.__setattr__(self, "points", pts)
        n_seg = len(pts) if self.closed else len(pts) - 1
        mats = (self.materials,) if isinstance(self.materials, str) else tuple(self.materials)
        if len(mats) == 1:
            mats = mats * n_seg
        if len(mats) != n_seg:
            raise SceneError(where, f"'materials' lists {len(mats)} names for {n_seg} segments")
        for m in mats:
            if not isinstance(m, str):
                raise SceneError(where, f"material names must be strings, got {_shown(m)}")
        object.__setattr__(self, "materials", mats)
        a, b = self.segments()
        length = np.hypot(*(b - a).T)
        scale = max(1.0, float(np.abs(pts).max()))
        for i, ell in enumerate(length):
            if not ell > MIN_SEGMENT * scale:
                hint = (" (a closed shape joins its last point to its first: do not repeat "
                        "the first point)" if self.closed and i == len(length) - 1 else "")
                what = ("zero-length segment" if ell == 0 else
                        f"segment of length {ell:.3g}, shorter than {MIN_SEGMENT:g} × "
                        f"max(1, largest |coordinate|) = {MIN_SEGMENT * scale:.3g},")
                raise SceneError(f"{where}, segment {i}",
                                 f"{what} from {tuple(a[i].tolist())} to "
                                 f"{tuple(b[i].tolist())}{hint}")

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Endpoints (a, b) of every segment, arrays of shape [n, 2]."""
        a = self.points
        b = np.roll(self.points, -1, axis=0)
        if not self.closed:
            a, b = a[:-1], b[:-1]
        return a, b


def _as_list(where, name, value):
    if isinstance(value, np.ndarray):
        return list(value)
    if isinstance(value, (list, tuple)):
        return list(value)
    raise SceneError(where, f"'{name}' must be a list, got {_shown(value)}")


@dataclass(frozen=True)
class PointLight:
    """Isotropic point light of intensity I (W·rad⁻¹): irradiance E = I |cos θ| / r."""

    position: tuple[float, float]
    intensity: float = 1.0
    name: str = "point light"

    def __post_init__(self):
        object.__setattr__(self, "position", _point(self.name, "position", self.position))
        object.__setattr__(self, "intensity",
                           _finite(self.name, "intensity", self.intensity, 0.0, MAX_EMISSION))


@dataclass(frozen=True)
class Camera:
    """A 1D camera (see docs/conventions.md, "Camera and pixels").

    The image line lies at unit distance along the view direction d and spans
    u ∈ [-tan(fov/2), tan(fov/2)], cut into ``pixels`` equal pixels, pixel 0 leftmost
    (toward -r, r = d turned clockwise).  A thin lens is a segment of width
    ``aperture`` centred on ``position``, perpendicular to d, focused at
    ``focus_distance`` along d.
    """

    position: tuple[float, float] = (0.0, 0.0)
    look_at: tuple[float, float] = (0.0, 1.0)
    fov: float = 90.0
    pixels: int = 64
    type: str = "pinhole"
    aperture: float = 0.0
    focus_distance: float = 1.0

    def __post_init__(self):
        where = "camera"
        if self.type not in CAMERA_TYPES:
            raise SceneError(where, f"unknown camera type {self.type!r}; expected one of "
                             f"{', '.join(CAMERA_TYPES)}")
        object.__setattr__(self, "position", _point(where, "position", self.position))
        object.__setattr__(self, "look_at", _point(where, "look_at", self.look_at))
        if self.position == self.look_at:
            raise SceneError(where, "'look_at' equals 'position': the view direction is undefined")
        fov = _finite(where, "fov", self.fov, MIN_FOV)
        if not fov < 180.0:
            raise SceneError(where, f"'fov' must be below 180 degrees, got {fov}")
        object.__setattr__(self, "fov", fov)
        if isinstance(self.pixels, bool) or not isinstance(self.pixels, (int, np.integer)):
            raise SceneError(where, f"'pixels' must be a whole number, got {_shown(self.pixels)}")
        if self.pixels < 1:
            raise SceneError(where, f"'pixels' must be at least 1, got {self.pixels}")
        object.__setattr__(self, "pixels", int(self.pixels))
        if self.type == "thin_lens":
            object.__setattr__(self, "aperture",
                               _finite(where, "aperture", self.aperture, 0.0, MAX_COORDINATE,
                                       low_open=True))
            object.__setattr__(self, "focus_distance",
                               _finite(where, "focus_distance", self.focus_distance, 0.0,
                                       MAX_COORDINATE, low_open=True))

    @property
    def direction(self) -> np.ndarray:
        d = np.subtract(self.look_at, self.position)
        return d / np.hypot(*d)

    @property
    def right(self) -> np.ndarray:
        d = self.direction
        return np.array([d[1], -d[0]])

    @property
    def tan_half(self) -> float:
        return math.tan(math.radians(self.fov) / 2)

    @property
    def pixel_width(self) -> float:
        """Δu, the width of one pixel on the image line at unit distance."""
        return 2 * self.tan_half / self.pixels


@dataclass(frozen=True)
class Scene:
    """Materials by name, shapes, point lights and a camera."""

    camera: Camera
    materials: dict[str, Material]
    shapes: list[Shape]
    lights: list[PointLight] = field(default_factory=list)
    name: str = "scene"

    def __post_init__(self):
        if not self.shapes:
            raise SceneError("shapes", "the scene has no shapes")
        for i, s in enumerate(self.shapes):
            for j, m in enumerate(s.materials):
                if m not in self.materials:
                    known = ", ".join(sorted(self.materials)) or "none"
                    close = difflib.get_close_matches(m, list(self.materials), n=1)
                    guess = f"; did you mean {close[0]!r}?" if close else ""
                    label = f"shapes[{i}]" + (f" (name {s.name!r})" if s.name else "")
                    raise SceneError(f"{label}, segment {j}",
                                     f"unknown material {m!r}{guess} (defined: {known})")
        has_light = any(l.intensity > 0 for l in self.lights) or any(
            self.materials[m].emission > 0 for s in self.shapes for m in s.materials)
        if not has_light:
            raise SceneError("lights", "the scene has no light: add a [[lights]] entry or a "
                             "material with emission > 0")

    def with_camera(self, **changes) -> "Scene":
        """A copy with some camera fields changed (e.g. ``pixels=128``)."""
        from dataclasses import asdict, replace
        return replace(self, camera=Camera(**{**asdict(self.camera), **changes}))

    def scaled(self, factor: float) -> "Scene":
        """The scene scaled uniformly about the origin (camera, shapes, lights)."""
        from dataclasses import replace
        cam = self.camera
        camera = replace(cam, position=tuple(np.multiply(cam.position, factor)),
                         look_at=tuple(np.multiply(cam.look_at, factor)),
                         aperture=cam.aperture * factor,
                         focus_distance=cam.focus_distance * factor)
        shapes = [replace(s, points=s.points * factor) for s in self.shapes]
        lights = [replace(l, position=tuple(np.multiply(l.position, factor))) for l in self.lights]
        return replace(self, camera=camera, shapes=shapes, lights=lights)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = [s.points for s in self.shapes] + [np.array([l.position]) for l in self.lights]
        pts.append(np.array([self.camera.position]))
        allp = np.concatenate(pts)
        return allp.min(axis=0), allp.max(axis=0)
