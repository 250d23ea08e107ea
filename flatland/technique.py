"""The techniques of a path length k: what each is called, what it spends, what it can sample.

A path x̄ = x_0 … x_k of length k can be sampled by k + 2 bidirectional techniques.
Technique s (t = k + 1 − s) takes x_0 … x_{s−1} from a light sub-path and
x_s … x_k from a camera sub-path and joins them by the connection edge x_{s−1} x_s:

    s = 0      the camera sub-path hits the light       ("hits the light")
    t = 0      the light sub-path hits the lens         ("hits the lens")
    t = 1      a light vertex connects to the camera    ("light tracing")
    s = 1      a camera vertex connects to the light    ("next event")
    t = 2      a light vertex lights the camera ray's first hit, as a VPL ("VPL")
    otherwise  a light and a camera sub-path connect    ("connection")

(where two lines fit, the first wins: at k = 1, s = 1 = t is light tracing; at k = 2,
s = 1, t = 2 is next event.)

Beside them, k − 1 **merging** techniques (``kind=MERGE``, docs/vertex_merging.md):
merging at x_i, i = 1 … k−1, takes x_0 … x_i from a light sub-path and x_i … x_k from
a camera sub-path, and accepts the light vertex y_i where it falls within the radius r
of the camera's x_i along the surface.  For them the field ``s`` holds i, the merged
vertex, so that t = k + 1 − i is again the number of camera vertices (z_0 … z_{k−i});
the light sub-path has i + 1.

This module is the one place that names the techniques and says, in words, why one
cannot sample a path; figures, PNG strips, the inspector, the command line and the
lessons take their wording from here.  The rules themselves — where a technique's
estimate lands, its sample count n_s, and whether it can sample a path — are the
kernels' (``kernels/technique.py``): :class:`Technique` calls those very functions,
so a renderer, the slow MIS reference and a lesson check cannot disagree.

>>> Technique(4, 1).name, Technique(4, 1).t, Technique(4, 1).sample_count(256)
('next event', 4, 1)
>>> Technique(4, 4).label
's=4 t=1  light tracing'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import technique as rules

# the rules, run from Python: the very source numba compiles for the kernels (the small
# rules they call in turn run compiled, from the kernel cache)
_splats = rules.splats.py_func
_sample_count = rules.sample_count.py_func
_path_obstacle = rules.path_obstacle.py_func
_merge_obstacle = rules.merge_obstacle.py_func
_merge_sample_count = rules.merge_sample_count.py_func

_SUBSCRIPT = str.maketrans("0123456789+-−", "₀₁₂₃₄₅₆₇₈₉₊₋₋")


def subscript(name: str, i) -> str:
    """``name`` with ``i`` as a subscript: subscript("w", 2) = "w₂"."""
    return name + str(i).translate(_SUBSCRIPT)


def vertex_name(i) -> str:
    """The name of path vertex i: x₀, x₁, …"""
    return subscript("x", i)


#: obstacle code → why a technique cannot sample a path, briefly ({a}, {b}: the
#: connection's ends x_{s−1}, x_s; {m}: a merging technique's vertex x_i), and the
#: reason behind it
PATH_REASONS = {
    rules.POINT_LIGHT_CANNOT_BE_HIT: ("a camera path cannot hit a point light",
                                      "x₀ is a point: no ray hits it"),
    rules.PINHOLE_CANNOT_BE_HIT: ("a light path cannot hit a pinhole",
                                  "the pinhole is a point: no ray hits it"),
    rules.DELTA_AT_LIGHT_END: ("{a} is specular: no connection there",
                               "a mirror or a dielectric scatters into one direction only, "
                               "which the connection to {b} misses"),
    rules.DELTA_AT_CAMERA_END: ("{b} is specular: no connection there",
                                "a mirror or a dielectric scatters into one direction only, "
                                "which the connection from {a} misses"),
    rules.NOT_ENABLED: ("not run in this render", "the render uses a subset of the techniques"),
    rules.DELTA_AT_MERGE_VERTEX: ("{m} is specular: no merging there",
                                  "a mirror or a dielectric scatters into one direction only: a "
                                  "light vertex beside {m} arrives from a direction that {m} "
                                  "never sends toward the camera path, so there is no density "
                                  "to blur over the radius"),
}

#: obstacle code → why a technique cannot sample the paths of a class ("L S D E"; {a}, {b}:
#: the connection's ends, {m}: a merging technique's vertex, {spec}: what the scene's
#: specular vertices are)
CLASS_REASONS = {
    rules.POINT_LIGHT_CANNOT_BE_HIT: "its camera path cannot hit the point light",
    rules.PINHOLE_CANNOT_BE_HIT: "its light path cannot hit the pinhole",
    rules.DELTA_AT_LIGHT_END: "its connection {a} {b} touches {spec} at {a}",
    rules.DELTA_AT_CAMERA_END: "its connection {a} {b} touches {spec} at {b}",
    rules.NOT_ENABLED: "it is not run in this render",
    rules.DELTA_AT_MERGE_VERTEX: "it would merge at {m}, on {spec}",
}

#: obstacle code → why a technique cannot sample any path of a scene (the same two parts)
SCENE_REASONS = {
    rules.POINT_LIGHT_CANNOT_BE_HIT: ("no area light, and a camera path cannot hit a point light",
                                      "the scene's lights are points, which no ray hits"),
    rules.PINHOLE_CANNOT_BE_HIT: ("a light path cannot hit a pinhole camera",
                                  "the pinhole is a point, which no ray hits"),
    rules.DELTA_AT_LIGHT_END: ("no non-delta surface to connect at",
                               "every surface is a mirror or a dielectric"),
    rules.DELTA_AT_CAMERA_END: ("no non-delta surface to connect at",
                                "every surface is a mirror or a dielectric"),
    rules.NOT_ENABLED: ("not run in this render", "the render uses a subset of the techniques"),
    rules.DELTA_AT_MERGE_VERTEX: ("no non-delta surface to merge at",
                                  "every surface is a mirror or a dielectric"),
}


@dataclass(frozen=True)
class Technique:
    """Technique s of the paths of length ``length`` (k); t = k + 1 − s.

    ``kind=MERGE``: merging at x_i with i = ``s`` (1 … k−1); see :meth:`merge`.
    """

    length: int
    s: int
    kind: int = rules.CONNECTION

    def __post_init__(self):
        if not (isinstance(self.length, (int, np.integer)) and self.length >= 1):
            raise ValueError(f"path length must be a whole number ≥ 1, got {self.length!r}")
        if self.kind == rules.MERGE:
            if not (isinstance(self.s, (int, np.integer)) and 1 <= self.s <= self.length - 1):
                raise ValueError(f"merging at x_i of length {self.length} needs i in 1 … "
                                 f"{self.length - 1}, got {self.s!r}")
            return
        if not (isinstance(self.s, (int, np.integer)) and 0 <= self.s <= self.length + 1):
            raise ValueError(f"technique s of length {self.length} must be in 0 … "
                             f"{self.length + 1}, got {self.s!r}")
        if self.kind != rules.CONNECTION:
            raise ValueError(f"unknown technique kind {self.kind!r}")

    @classmethod
    def merge(cls, length: int, i: int) -> "Technique":
        """Merging at x_i (1 ≤ i ≤ k − 1) of the paths of length ``length``."""
        return cls(length, i, rules.MERGE)

    @property
    def is_merge(self) -> bool:
        """Whether it is a merging technique (else a connection, s = 0 … k+1)."""
        return self.kind == rules.MERGE

    @property
    def vertex(self) -> int:
        """The merged vertex i of a merging technique (x_i)."""
        if not self.is_merge:
            raise AttributeError("a connection technique merges no vertex")
        return self.s

    @property
    def t(self) -> int:
        """Camera sub-path vertices: t = k + 1 − s (for merging at x_i: z_0 … z_{k−i})."""
        return self.length + 1 - self.s

    @property
    def light_vertices(self) -> int:
        """Light sub-path vertices it uses: s, or i + 1 for merging at x_i."""
        return self.s + 1 if self.is_merge else self.s

    @property
    def name(self) -> str:
        """The course's short name ("next event", "VPL", …): one wording everywhere."""
        if self.is_merge:
            return "merging"
        s, t = self.s, self.t
        if s == 0:
            return "hits the light"
        if t == 0:
            return "hits the lens"
        if t == 1:
            return "light tracing"
        if s == 1:
            return "next event"
        if t == 2:
            return "VPL"
        return "connection"

    @property
    def title(self) -> str:
        """One line on what the technique does, for figure panels."""
        return {
            "hits the light": "path tracing: the camera path hits the light",
            "hits the lens": "light tracing: the light path hits the lens",
            "light tracing": "light tracing: connect to the camera",
            "next event": "next event: connect to the light",
            "VPL": "VPL: a light vertex lights the camera ray's hit",
            "connection": "connection: join a light and a camera sub-path",
            "merging": f"merging: a light vertex within r of the camera path's "
                       f"{vertex_name(self.s)}",
        }[self.name]

    @property
    def label(self) -> str:
        """"s=1 t=3  next event" (a connection) or "merge at x₂" (merging): the label of
        strips, table rows and printouts."""
        if self.is_merge:
            return f"merge at {vertex_name(self.s)}"
        return f"s={self.s} t={self.t}  {self.name}"

    @property
    def splats(self) -> bool:
        """Whether its estimate lands in a pixel of its own choosing (t ≤ 1), not its own;
        a merging technique lands in its camera sub-path's pixel."""
        return False if self.is_merge else bool(_splats(self.length, self.s))

    def sample_count(self, n_pixels: int, n_light_paths: int | None = None) -> int:
        """n_s, the samples it spends per pixel sample: P (``n_pixels``) if it splats, else 1;
        for merging, N_L (``n_light_paths``, P unless given: one light sub-path per pixel
        sample, as the renderer draws them)."""
        if self.is_merge:
            return int(_merge_sample_count(int(n_pixels if n_light_paths is None else n_light_paths)))
        return int(_sample_count(self.length, self.s, int(n_pixels)))

    def obstacle(self, delta, point_light: bool, pinhole: bool) -> int:
        """Why it cannot sample a path whose vertices x_0 … x_k scatter by a delta where
        ``delta`` is true (a ``kernels.technique`` code; CAN_SAMPLE if it can)."""
        delta = np.asarray(delta, dtype=bool)
        if delta.shape != (self.length + 1,):
            raise ValueError(f"delta flags of a length-{self.length} path have "
                             f"{self.length + 1} entries, got shape {delta.shape}")
        if self.is_merge:
            return int(_merge_obstacle(delta, self.length, self.s))
        return int(_path_obstacle(delta, self.length, self.s, bool(point_light), bool(pinhole)))

    def can_sample(self, delta, point_light: bool, pinhole: bool) -> bool:
        """Whether it can sample that path (see :meth:`obstacle`)."""
        return self.obstacle(delta, point_light, pinhole) == rules.CAN_SAMPLE

    def why_not(self, delta, point_light: bool, pinhole: bool) -> str | None:
        """Why it cannot sample that path, briefly; None if it can."""
        return self.reason(self.obstacle(delta, point_light, pinhole))

    def reason(self, code: int, scene: bool = False, explain: bool = False) -> str | None:
        """Why it cannot sample a path (or, ``scene``, any path of the scene) for an
        obstacle code: briefly, or with the reason behind it (``explain``); None for
        CAN_SAMPLE."""
        if code == rules.CAN_SAMPLE:
            return None
        brief, behind = (SCENE_REASONS if scene else PATH_REASONS)[code]
        text = f"{brief} ({behind})" if explain else brief
        return text.format(a=vertex_name(self.s - 1), b=vertex_name(self.s), m=vertex_name(self.s))

    def class_reason(self, code: int, specular: str = "the mirror or glass") -> str | None:
        """Why it cannot sample the paths of a class, for an obstacle code of the class's
        delta flags (``flatland/path_class.py``): "its connection x₁ x₂ touches the mirror
        at x₁"; None for CAN_SAMPLE."""
        if code == rules.CAN_SAMPLE:
            return None
        return CLASS_REASONS[code].format(a=vertex_name(self.s - 1), b=vertex_name(self.s),
                                          m=vertex_name(self.s), spec=specular)


def techniques_of_length(length: int) -> tuple[Technique, ...]:
    """The k + 2 connection techniques s = 0 … k+1 of path length k."""
    return tuple(Technique(length, s) for s in range(length + 2))


def merging_techniques(length: int) -> tuple[Technique, ...]:
    """The k − 1 merging techniques of path length k: merging at x_1 … x_{k−1}."""
    return tuple(Technique.merge(length, i) for i in range(1, length))


def all_techniques(length: int) -> tuple[Technique, ...]:
    """Every technique of path length k: the k + 2 connections, then the k − 1 merges."""
    return techniques_of_length(length) + merging_techniques(length)


def _favourable_path(scene, length: int):
    """The most favourable length-k path the scene allows, as (delta, point_light, pinhole):
    x_0 on an area light if there is one, a lens if there is one, and interior vertices
    that scatter smoothly if any surface does."""
    mats = [scene.materials[m] for sh in scene.shapes for m in sh.materials]
    point_light = not any(m.emission > 0 for m in mats)
    pinhole = scene.camera.type != "thin_lens"
    smooth = any(m.type in ("diffuse", "glossy") for m in mats)
    delta = np.zeros(length + 1, dtype=bool)
    delta[1:length] = not smooth
    return delta, point_light, pinhole


def scene_obstacles(scene, length: int) -> np.ndarray:
    """For each technique s = 0 … k+1, why it cannot sample any length-k path of
    ``scene`` (a ``kernels.technique`` code; CAN_SAMPLE where some path may be).

    The path rule applied to the most favourable path the scene allows: x_0 on an
    area light if there is one, a lens if there is one, and interior vertices that
    scatter smoothly if any surface does.  A necessary condition: a technique that
    passes may still find no path (every length-k path of a mirror corridor may
    touch a mirror at its connection).
    """
    path = _favourable_path(scene, length)
    return np.array([t.obstacle(*path) for t in techniques_of_length(length)])


def merge_scene_obstacles(scene, length: int) -> np.ndarray:
    """For each merging technique i = 1 … k−1, why it cannot sample any length-k path of
    ``scene`` (CAN_SAMPLE where some path may be), by the rule of :func:`scene_obstacles`."""
    path = _favourable_path(scene, length)
    return np.array([t.obstacle(*path) for t in merging_techniques(length)], dtype=np.int64)


def can_sample_scene(scene, length: int) -> np.ndarray:
    """Which techniques s = 0 … k+1 can sample some length-k path of ``scene`` at all."""
    return scene_obstacles(scene, length) == rules.CAN_SAMPLE


def why_not_in_scene(scene, length: int, explain: bool = False) -> list[str | None]:
    """For each technique s, why it samples nothing in ``scene`` (None where it may)."""
    return [t.reason(int(c), scene=True, explain=explain)
            for t, c in zip(techniques_of_length(length), scene_obstacles(scene, length))]
