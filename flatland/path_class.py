"""Path classes: names in Heckbert's notation, the image split by class, and which
classes each technique cannot sample, and why.

A path's class lists its vertex kinds, light to eye: "L D S E" is light → diffuse →
specular (a mirror or a dielectric) → camera; G is a glossy vertex (the rule, written
once, is ``kernels/path_class.py``).  Every technique samples some classes and
cannot sample others: the technique model's rule (``kernels/technique.path_obstacle``)
needs the two ends of a connection to scatter smoothly, so s = 1 and s = 2 of length 3
cannot sample L S D E (their connections touch the mirror at x₁) while s = 0 and s = 3
can.
Each technique is an unbiased estimate of the classes it can sample, and misses the
others entirely; the combined (MIS) image has every class that some technique can
sample.

>>> names(3, "DS")
('L D D E', 'L D S E', 'L S D E', 'L S S E')
>>> cannot_sample(3, "L S D E", point_light=False, pinhole=False, specular="the mirror")
{1: 'its connection x₀ x₁ touches the mirror at x₁', 2: 'its connection x₁ x₂ touches the mirror at x₁'}

``render_techniques(…, classes=True)`` adds a :class:`PathClasses` to the result
(``result.classes``): every technique's image split by class, the combined image split
by class, each with standard errors, and the obstacle of every technique for every
class.  Sums over the classes give back the technique's images.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import SceneError
from .kernels import path_class as rules
from .kernels.scenedata import MATERIAL_TYPES
from .kernels.technique import CAN_SAMPLE, NOT_ENABLED
from .technique import Technique, techniques_of_length

_vertex_kind = rules.vertex_kind.py_func

#: the largest class arrays a render may make (bytes, with the threads' splat buffers)
MAX_BYTES = 1 << 30


def kind_of(material_type: str) -> str:
    """The letter of an inner vertex on a material of this type: "D", "G" or "S"."""
    if material_type not in MATERIAL_TYPES:
        raise ValueError(f"unknown material type {material_type!r}")
    return rules.KIND_LETTERS[_vertex_kind(MATERIAL_TYPES[material_type])]


def scene_letters(scene) -> str:
    """The letters of the inner vertices that ``scene`` has, in the order D, G, S."""
    kinds = {kind_of(scene.materials[m].type) for sh in scene.shapes for m in sh.materials}
    return "".join(x for x in rules.KIND_LETTERS if x in kinds)


def specular_word(scene) -> str:
    """What the scene's S vertices are, by their materials' names: "the mirror", "the
    water", "the glass or mirror" (the reasons say "touches the water at x₁")."""
    delta = sorted({m for sh in scene.shapes for m in sh.materials
                    if kind_of(scene.materials[m].type) == "S"})
    return "the " + " or ".join(delta) if delta else "a mirror or glass"


def percent(share: float) -> str:
    """A share as a percentage for the printouts: "31 %", "<1 %", "0 %"."""
    if share <= 0:
        return "0 %"
    return "<1 %" if share < 0.005 else f"{100 * share:.0f} %"


def name(length: int, index: int, letters: str) -> str:
    """The class of index ``index`` among the length-``length`` classes of a scene with
    ``letters`` (x_1 the most significant digit, as kernels/path_class.py counts)."""
    inner = []
    for _ in range(length - 1):
        index, d = divmod(index, len(letters))
        inner.append(letters[d])
    return " ".join(["L", *reversed(inner), "E"])


def names(length: int, letters: str) -> tuple[str, ...]:
    """Every class of length ``length`` with these letters, in index order."""
    return tuple(name(length, c, letters) for c in range(len(letters) ** (length - 1)))


def class_of(inner_material_types) -> str:
    """The class of a path whose inner vertices x_1 … x_{k−1} lie on materials of these
    types ("diffuse", "mirror", …), light to eye."""
    return " ".join(["L", *(kind_of(t) for t in inner_material_types), "E"])


def delta_flags(class_name: str) -> np.ndarray:
    """Which vertices x_0 … x_k of a path of this class scatter by a Dirac delta."""
    letters = class_name.split()
    if len(letters) < 2 or letters[0] != "L" or letters[-1] != "E" or \
            any(x not in rules.KIND_LETTERS for x in letters[1:-1]):
        raise ValueError(f"not a path class: {class_name!r} (expected e.g. 'L D S E')")
    return np.array([x == rules.KIND_LETTERS[rules.SPECULAR_KIND] for x in letters])


def obstacle(technique: Technique, class_name: str, point_light: bool, pinhole: bool) -> int:
    """Why ``technique`` cannot sample the paths of this class: the technique model's
    path rule (``Technique.obstacle``) on the class's delta flags (CAN_SAMPLE if it can)."""
    return technique.obstacle(delta_flags(class_name), point_light, pinhole)


def cannot_sample(length: int, class_name: str, point_light: bool, pinhole: bool,
                  specular: str = "the mirror or glass") -> dict:
    """{s: why} for the techniques s of this length that cannot sample this class."""
    out = {}
    for t in techniques_of_length(length):
        code = obstacle(t, class_name, point_light, pinhole)
        if code != CAN_SAMPLE:
            out[t.s] = t.class_reason(code, specular)
    return out


@dataclass
class PathClasses:
    """One path length's images split by path class (C classes, the ones any technique
    found light in; S techniques, P pixels).

    ``names[c]``: the class ("L D S E"); ``unweighted[s, c, j]`` and ``weighted[s, c, j]``:
    technique s's unweighted estimate and MIS-weighted contribution carried by paths of
    class c (W·m⁻¹·rad⁻¹); ``image[c, j]`` = Σ_s weighted[s, c, j], the combined image
    of class c; each with ``*_stderr``.  Summed over c they are the technique's images
    and the combined image (to rounding).  ``obstacle[s, c]``: why technique s cannot
    sample class c (a ``kernels.technique`` code; CAN_SAMPLE if it can).  ``specular``
    names the scene's S vertices in the reasons.

    A class does not say which light x_0 is on.  In a scene with point lights and
    segment lights (``mixed_lights``) s = 0 can sample every class through the segment
    lights but misses the point lights' part of each, which the class split cannot
    show: :meth:`summary` says so, and :meth:`missing_share` leaves that part out.
    """

    length: int
    names: tuple
    unweighted: np.ndarray
    unweighted_stderr: np.ndarray
    weighted: np.ndarray
    weighted_stderr: np.ndarray
    image: np.ndarray
    image_stderr: np.ndarray
    obstacle: np.ndarray
    specular: str = "the mirror or glass"
    mixed_lights: bool = False   # point and segment lights: s = 0 misses the point lights' part

    def index(self, class_name: str) -> int:
        return self.names.index(class_name)

    def missing(self, s: int) -> list[int]:
        """The classes (indices) that technique s cannot sample."""
        return [c for c in range(len(self.names)) if self.obstacle[s, c] != CAN_SAMPLE]

    def shares(self, pixel: int | None = None) -> np.ndarray:
        """Each class's share of the combined image (of one pixel, or of the whole image)."""
        v = self.image.sum(axis=1) if pixel is None else self.image[:, pixel]
        total = v.sum()
        return v / total if total > 0 else np.zeros_like(v)

    def missing_share(self, s: int, pixel: int | None = None) -> float:
        """The share of the combined image that technique s cannot sample."""
        return float(self.shares(pixel)[self.missing(s)].sum())

    def reason(self, s: int, c: int) -> str | None:
        """Why technique s cannot sample class c; None if it can."""
        code = int(self.obstacle[s, c])
        return Technique(self.length, s).class_reason(code, self.specular)

    def cannot_sample(self, s: int, pixel: int | None = None) -> list:
        """[(class, why, share of the combined image)] for the classes technique s cannot
        sample, largest share first."""
        share = self.shares(pixel)
        rows = [(self.names[c], self.reason(s, c), float(share[c])) for c in self.missing(s)]
        return sorted(rows, key=lambda r: -r[2])

    def summary(self, s: int, pixel: int | None = None, limit: int = 2) -> str | None:
        """One line: "cannot sample L S D E (31 %: its connection x₁ x₂ touches the mirror
        at x₁); … — 40 % of the image", the largest missing classes first (at most
        ``limit`` named); None if it misses no class that carries light."""
        rows = [r for r in self.cannot_sample(s, pixel) if r[2] > 0]
        point = (" and the point lights' part of every class (a camera path cannot hit a "
                 "point light)") if s == 0 and self.mixed_lights else ""
        if not rows:
            return f"cannot sample{point[4:]}" if point else None
        parts = [f"{n} ({percent(sh)}: {why})" for n, why, sh in rows[:limit]]
        more = f" and {len(rows) - limit} more" if len(rows) > limit else ""
        where = "the image" if pixel is None else f"pixel {pixel}"
        return (f"cannot sample {'; '.join(parts)}{more} — "
                f"{percent(sum(r[2] for r in rows))} of {where}{point}")

    @staticmethod
    def combine(parts) -> "PathClasses":
        """Independent renders of one length, [(n, PathClasses)] with n samples per pixel
        each, as one: sample-count-weighted means, standard errors √(Σ (n σ)²) / Σ n,
        over the union of their classes (a class one render found no light in is zero
        there)."""
        parts = list(parts)
        first = parts[0][1]
        names_all = sorted({x for _, c in parts for x in c.names},   # in index order
                           key=lambda x: [rules.KIND_LETTERS.index(y) for y in x.split()[1:-1]])
        N = sum(n for n, _ in parts)
        out = {}
        for key, axis in (("unweighted", 1), ("weighted", 1), ("image", 0)):
            shape = list(getattr(first, key).shape)
            shape[axis] = len(names_all)
            m, q = np.zeros(shape), np.zeros(shape)
            for n, c in parts:
                for i, x in enumerate(c.names):
                    j = names_all.index(x)
                    src, err = np.take(getattr(c, key), i, axis), np.take(getattr(c, key + "_stderr"), i, axis)
                    if axis == 0:
                        m[j] += n * src
                        q[j] += (n * err) ** 2
                    else:
                        m[:, j] += n * src
                        q[:, j] += (n * err) ** 2
            out[key], out[key + "_stderr"] = m / N, np.sqrt(q) / N
        obst = np.zeros((first.obstacle.shape[0], len(names_all)), dtype=np.int64)
        for _, c in parts:
            for i, x in enumerate(c.names):
                obst[:, names_all.index(x)] = c.obstacle[:, i]
        return PathClasses(length=first.length, names=tuple(names_all), obstacle=obst,
                           specular=first.specular, mixed_lights=first.mixed_lights, **out)

    def to_npz_dict(self) -> dict:
        """The arrays for ``.npz`` files, keys ``class_*``."""
        return dict(class_names=np.array(self.names), class_unweighted=self.unweighted,
                    class_unweighted_stderr=self.unweighted_stderr,
                    class_weighted=self.weighted, class_weighted_stderr=self.weighted_stderr,
                    class_image=self.image, class_image_stderr=self.image_stderr,
                    class_obstacle=self.obstacle)


@dataclass
class ClassSums:
    """The kernel's per-class sums of one render over lengths kmin … kmax, and their layout.

    Class slot ``offsets[k − kmin] + c`` holds class c of length k (b^(k−1) classes
    for a scene with b letters).  Pixel-major: per-pixel techniques ``tech`` [P, N, S,
    4] (Σ v, Σ v², Σ wv, Σ (wv)²), splatting ones ``splat`` [P, N, 2, 4] (t = 0, 1), the
    combined image's ``own`` [P, N, 2] (Σ A_c, Σ A_c²), ``cross`` [P, N, 2] (Σ A_c B_c,
    Σ B_c) and ``image_splat`` [P, N, 2] (Σ B_c, Σ B_c²); see kernels/render.py.
    """

    letters: str
    kmin: int
    kmax: int
    n_pixels: int
    offsets: np.ndarray = field(init=False)
    digit: np.ndarray = field(init=False)

    def __post_init__(self):
        b = len(self.letters)
        counts = [b ** (k - 1) for k in range(self.kmin, self.kmax + 1)]
        self.offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        self.n_slots = int(sum(counts))
        self.digit = np.zeros(rules.N_KINDS, dtype=np.int64)
        for d, x in enumerate(self.letters):
            self.digit[rules.KIND_LETTERS.index(x)] = d
        P, N, S = self.n_pixels, self.n_slots, self.kmax + 2
        self.tech = np.zeros((P, N, S, 4))
        self.splat = np.zeros((P, N, 2, 4))
        self.own = np.zeros((P, N, 2))
        self.cross = np.zeros((P, N, 2))
        self.image_splat = np.zeros((P, N, 2))

    @staticmethod
    def bytes_needed(letters: str, kmin: int, kmax: int, n_pixels: int, n_buffers: int) -> int:
        """Memory of the sums (the render's and a pass's) and of ``n_buffers`` chunk
        buffers, in bytes."""
        N = sum(len(letters) ** (k - 1) for k in range(kmin, kmax + 1))
        return 8 * N * n_pixels * (2 * ((kmax + 2) * 4 + 8 + 6) + n_buffers * 10)

    def kernel_arrays(self, n_buffers: int) -> tuple:
        """The kernel's ``cls`` argument for one pass: the layout, zeroed sums and chunk
        buffers.  The pass's sums join the render's when it has finished (:meth:`commit`),
        so that an interrupted pass leaves none of its samples behind, as for the images."""
        P, N, S = self.n_pixels, self.n_slots, self.kmax + 2
        self._pass = (np.zeros((P, N, S, 4)), np.zeros((P, N, 2)), np.zeros((P, N, 2)),
                      np.zeros((P, N, 2, 4)), np.zeros((P, N, 2)))
        return (self.digit, np.array([len(self.letters)], dtype=np.int64), self.offsets,
                *self._pass, np.zeros((n_buffers, P, N, 2, 4)), np.zeros((n_buffers, P, N, 2)))

    def commit(self):
        """Add the sums of the pass that has just finished to the render's."""
        for total, part in zip((self.tech, self.own, self.cross, self.splat, self.image_splat),
                               self._pass):
            total += part
        self._pass = None

    def result(self, scene, length: int, spp: int, samples: np.ndarray,
               enabled: np.ndarray) -> PathClasses:
        """The :class:`PathClasses` of one length, from the sums of ``spp`` samples per
        pixel; ``samples[s]`` is technique s's sample count, ``enabled[s]`` whether it ran."""
        from .integrators.bpt import combined_image, mean_and_stderr
        from .kernels.moments import m2_from_squares
        k, P = length, self.n_pixels
        S = k + 2
        lo = int(self.offsets[k - self.kmin])
        C = len(self.letters) ** (k - 1)
        sl = slice(lo, lo + C)
        est = np.zeros((4, S, C, P))   # unweighted, its stderr, weighted, its stderr
        for s in range(S):
            t = k + 1 - s
            src = self.splat[:, sl, t] if Technique(k, s).splats else self.tech[:, sl, s]
            src = np.moveaxis(src, -1, 0)   # [4, P, C]
            for a in (0, 2):
                m2 = m2_from_squares(src[a], src[a + 1], samples[s])
                m, e = mean_and_stderr(src[a], m2, samples[s])
                est[a, s], est[a + 1, s] = m.T, e.T
        own, cross, spl = (np.moveaxis(x[:, sl], -1, 0).transpose(0, 2, 1)
                           for x in (self.own, self.cross, self.image_splat))
        # the class sums are sums of squares and Σ A·B: their moments, as combined_image takes
        comoment = np.stack([cross[0] - own[0] * cross[1] / spp, cross[1]])
        image, image_err = combined_image(own[0], m2_from_squares(own[0], own[1], spp), spl[0],
                                          m2_from_squares(spl[0], spl[1], spp * P), comoment, spp, P)
        lit = (image != 0).any(axis=1) | (est[0] != 0).any(axis=(0, 2))
        keep = np.nonzero(lit)[0]
        class_names = tuple(name(k, int(c), self.letters) for c in keep)
        mats = [scene.materials[m] for sh in scene.shapes for m in sh.materials]
        area = any(m.emission > 0 for m in mats)
        point_light = not area
        pinhole = scene.camera.type != "thin_lens"
        obst = np.array([[obstacle(t, n, point_light, pinhole) if enabled[t.s] else NOT_ENABLED
                          for n in class_names] for t in techniques_of_length(k)],
                        dtype=np.int64).reshape(S, len(class_names))
        return PathClasses(length=k, names=class_names,
                           unweighted=est[0][:, keep], unweighted_stderr=est[1][:, keep],
                           weighted=est[2][:, keep], weighted_stderr=est[3][:, keep],
                           image=image[keep], image_stderr=image_err[keep], obstacle=obst,
                           specular=specular_word(scene),
                           mixed_lights=area and any(l.intensity > 0 for l in scene.lights))


def class_sums(scene, kmin: int, kmax: int, n_pixels: int, n_buffers: int) -> ClassSums:
    """A :class:`ClassSums` for a render, or :class:`SceneError` if its arrays would take
    more than :data:`MAX_BYTES` (classes grow as b^(k−1) with the path length)."""
    letters = scene_letters(scene)
    need = ClassSums.bytes_needed(letters, kmin, kmax, n_pixels, n_buffers)
    if need > MAX_BYTES:
        raise SceneError("classes", f"{len(letters)}^{kmax - 1} = {len(letters) ** (kmax - 1)} "
                         f"path classes of length {kmax} over {n_pixels} pixels would need "
                         f"{need / 2**30:.1f} GB; split by class a shorter length or fewer pixels")
    return ClassSums(letters, kmin, kmax, n_pixels)
