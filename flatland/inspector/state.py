"""The inspector's state: the scene, its renders, and the paths through one pixel.

No matplotlib here: this is the model behind :mod:`flatland.inspector.view`, and it
can be driven (and tested) on its own::

    state = InspectorState(load_scene("cornell"), length=3)
    state.step()                       # first pass: a low-spp image, quickly
    while state.step():                # refine: every pass doubles the sample count
        ...
    im = state.images()                # a TechniqueImages, all passes combined
    paths = state.select_pixel(40)     # how did pixel 40 get its value?
    paths.paths[2][0].pdfs             # p_s'(x̄) of technique 2's first path, every s'

Progressive rendering.  After every change that alters the image (length, heuristic,
a light) the accumulated passes are dropped and rendering starts again.  Pass 0 has
``first_spp`` samples per pixel; each later pass has as many samples as all the
passes before it, so the total doubles, up to ``spp``.  No pass has more than
``MAX_PASS_SAMPLES`` pixel samples, so that a timer can run one pass at a time
without freezing a window.  Pass i draws its sub-paths from its own seed
(:func:`pass_seed`; pass 0 uses ``seed`` itself, so that it is exactly
``render_techniques(scene, length, first_spp, seed)``), and the passes are
independent estimates, combined by their sample counts:

    mean = Σ n_i m_i / N,    stderr = √(Σ n_i² e_i²) / N,     N = Σ n_i.

The pass sizes depend on the settings alone, never on the clock, so every image is a
function of the scene, the settings and the seed.

Lights.  The point lights and the *light shapes* (open polylines, or any polyline
that only emits, whose every segment emits) are the movable lights, in that order:
``state.lights[i]``.  ``move_light(i, centre)`` translates light i, and
``set_light_size(i, length)`` scales it about its centre, keeping its power
Φ (the radiance scales as 1/length): a segment light of length 0 becomes a point
light of intensity I = Φ / 2π, and a point light given a length becomes a two-sided
horizontal segment light with Le = Φ / (4 · length).

Pixel paths.  ``select_pixel(j)`` samples sub-path pairs through pixel j with the
same kernels as the renderer (:func:`flatland.kernels.diagnostics.sample_technique_paths`)
and keeps, for every technique s, the first few paths it builds that contribute to
pixel j (for light tracing, t ≤ 1, the ones that land in j).  For each it records
the unweighted estimate f_j(x̄)/p_s(x̄), the pdf p_{s'}(x̄) of every technique s'
computed from scratch (:class:`flatland.reference.mis.PathPdfs`), the MIS weights
from those pdfs (:func:`flatland.reference.mis.reference_weights`) and the weights of
the renderer's fast bookkeeping, for comparison.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..technique import (Technique, all_techniques, can_sample_scene, merge_scene_obstacles,
                         merging_techniques, techniques_of_length)
from ..errors import SceneError
from ..integrators.bpt import TechniqueImages, heuristic_code, render_techniques
from ..integrators.vcm import VCMImages, check_merge_settings, render_vcm
from ..kernels.technique import CAN_SAMPLE
from ..path_class import ClassSums, PathClasses, scene_letters
from ..scene import Material, PointLight, Scene, Shape, compile_scene

#: at most this many pixel samples (pixels × spp) in one progressive pass
MAX_PASS_SAMPLES = 1 << 15
#: the merging radius VCM is switched on with when none was given, × the scene's size
#: (the diagonal of its bounding box)
DEFAULT_MERGE_FRACTION = 0.005
#: the most merges of one pixel kept for choosing the paths shown (beyond: counted only)
MAX_MERGES = 16384


def pass_seed(seed: int, i: int) -> int:
    """The seed of progressive pass i: ``seed`` itself for pass 0, a hash of (seed, i) after."""
    if i == 0:
        return int(seed)
    state = np.random.SeedSequence([int(seed), int(i)]).generate_state(1, dtype=np.uint64)
    return int(state[0] >> np.uint64(1))


def pass_sizes(spp: int, first_spp: int, n_pixels: int, done=()) -> list[int]:
    """Samples per pixel of every pass: first, then doubling the total, capped per pass.

    ``done``: the passes already rendered, which the schedule continues.
    """
    cap = max(1, MAX_PASS_SAMPLES // n_pixels)
    sizes = list(done)
    total = sum(sizes)
    while total < spp:
        n = min(max(first_spp, total), spp - total, cap)
        sizes.append(n)
        total += n
    return sizes


# ---------------------------------------------------------------------------------
# lights


def _polyline_centre(points: np.ndarray, closed: bool) -> np.ndarray:
    """Arc-length centroid of a polyline."""
    q = np.vstack([points, points[:1]]) if closed else points
    ell = np.hypot(*np.diff(q, axis=0).T)
    mid = 0.5 * (q[1:] + q[:-1])
    return (mid * ell[:, None]).sum(axis=0) / ell.sum()


def _sides(m: Material) -> int:
    return 2 if m.emission_side == "both" else 1


@dataclass(frozen=True)
class LightSpec:
    """A movable light: its centre, its size (0: a point light) and its shape.

    ``template`` is the polyline relative to the centre at unit total length, and
    ``materials`` its segments' materials at length ``ref_size``; at length ℓ their
    radiance is scaled by ref_size / ℓ, so that the power stays Φ.  ``origin`` is
    ``("point", i)`` or ``("shape", i)``: where the light came from in the scene.
    """

    name: str
    centre: tuple[float, float]
    size: float
    template: np.ndarray
    closed: bool
    materials: tuple[Material, ...]
    power: float
    origin: tuple[str, int]
    ref_size: float

    @property
    def kind(self) -> str:
        return "point" if self.size == 0 else "segment"

    @property
    def intensity(self) -> float:
        """As a point light: I = Φ / 2π (W·rad⁻¹)."""
        return self.power / (2 * math.pi)

    def points(self) -> np.ndarray:
        """The polyline at the current size (just the centre for a point light)."""
        c = np.asarray(self.centre, float)
        if self.size == 0:
            return c[None, :]
        return c + self.template * self.size

    def segment_materials(self, index: int) -> tuple[tuple[Material, ...], bool]:
        """The materials at the current size, and whether they are the scene's own."""
        if self.origin[0] == "shape" and self.size == self.ref_size:
            return self.materials, True
        scale = self.ref_size / self.size
        out = tuple(replace(m, name=f"{m.name} @light{index}", emission=m.emission * scale)
                    for m in self.materials)
        return out, False


def _light_specs(scene: Scene) -> tuple[list[LightSpec], list[int]]:
    """Movable lights of a scene (point lights, then light shapes) and the light shapes' indices."""
    specs = []
    for i, l in enumerate(scene.lights):
        # a two-sided horizontal unit segment of power Φ = 2π I: Le = Φ / 4
        power = 2 * math.pi * l.intensity
        mat = Material(name=f"{l.name} (segment)", type="diffuse", albedo=0.0,
                       emission=power / 4, emission_side="both")
        specs.append(LightSpec(name=l.name, centre=tuple(l.position), size=0.0,
                               template=np.array([[-0.5, 0.0], [0.5, 0.0]]), closed=False,
                               materials=(mat,), power=power, origin=("point", i),
                               ref_size=1.0))
    light_shapes = []
    for i, sh in enumerate(scene.shapes):
        mats = [scene.materials[m] for m in sh.materials]
        if not all(m.emission > 0 for m in mats):
            continue
        if sh.closed and not all(m.albedo == 0 and m.type == "diffuse" for m in mats):
            continue     # an emitting enclosure (the furnace) is not a lamp to carry around
        a, b = sh.segments()
        ell = np.hypot(*(b - a).T)
        power = float(sum(2 * m.emission * e * _sides(m) for m, e in zip(mats, ell)))
        size = float(ell.sum())
        centre = _polyline_centre(sh.points, sh.closed)
        specs.append(LightSpec(name=sh.name or f"light {len(specs)}", centre=tuple(centre),
                               size=size, template=(sh.points - centre) / size, closed=sh.closed,
                               materials=tuple(mats), power=power, origin=("shape", i),
                               ref_size=size))
        light_shapes.append(i)
    return specs, light_shapes


def _build_scene(base: Scene, specs: list[LightSpec], light_shapes: list[int]) -> Scene:
    """The base scene with its movable lights replaced by ``specs``."""
    materials = dict(base.materials)
    shapes = [s for i, s in enumerate(base.shapes) if i not in light_shapes]
    lights = []
    for index, spec in enumerate(specs):
        if spec.size == 0:
            lights.append(PointLight(position=spec.centre, intensity=spec.intensity, name=spec.name))
            continue
        mats, own = spec.segment_materials(index)
        for m in mats:
            materials[m.name] = m
        shapes.append(Shape(points=spec.points(), materials=tuple(m.name for m in mats),
                            closed=spec.closed, name=spec.name))
    return replace(base, materials=materials, shapes=shapes, lights=lights)


# ---------------------------------------------------------------------------------
# paths through a pixel


@dataclass
class SamplePath:
    """One path x̄ = x_0 … x_k built by technique s, with its pdfs and weights.

    ``positions[i]`` is x_i; x_0 … x_{s−1} come from the light sub-path, x_s … x_k from
    the camera sub-path, and x_{s−1} x_s is the connection edge (none for s = 0, where
    the camera sub-path hits an emitter, and t = 0, where the light sub-path hits the
    lens).  ``value`` is f_j(x̄)/p_s(x̄) as the renderer computes it; ``pdfs[s']`` is
    p_{s'}(x̄) and ``can_sample[s']`` says whether technique s' can build x̄ at all;
    ``counts[s']`` is the sample count n_{s'} the heuristics use (P for t ≤ 1, else 1);
    ``weights`` are the weights of the chosen heuristic from those pdfs,
    ``fast_weights`` the renderer's (kernels/mis.py), which should agree.

    Under VCM (``radius`` set) the path has weights for the merges too: ``merge_pdfs[q]``
    is p_{M,i}(x̄) = ℓ_r(x_i) · p→(x_i) · p_i(x̄) of merging at x_i, i = q + 1, with
    ``merge_can_sample``, ``merge_counts`` (N_L = P), ``merge_weights`` and
    ``merge_fast_weights``; Σ weights + Σ merge_weights = 1.  A path *made by merging*
    at x_i (``merged``) has s = i (the technique model's convention): x_0 … x_{i−1} from
    the light sub-path, whose vertex y_i (``light_end``) fell within r of the camera
    vertex x_i on x_i's segment; ``support`` holds the ends of that kernel support (the
    part of the segment within r of x_i); its ``value`` is f_j(x̄)/p_{M,i}(x̄), N_L times
    the renderer's estimate of this one merge (which divides by N_L, as light tracing
    divides by P); its densities p→(x_i), p←(x_{i−2}) are those the light walk recorded
    (docs/vertex_merging.md).
    """

    s: int
    k: int
    index: int
    positions: np.ndarray
    segments: np.ndarray
    light: int
    value: float
    splat_pixel: int
    pdfs: np.ndarray
    can_sample: np.ndarray
    counts: np.ndarray
    weights: np.ndarray
    fast_weights: np.ndarray
    radius: float | None = None
    merged: bool = False
    merge_pdfs: np.ndarray | None = None
    merge_can_sample: np.ndarray | None = None
    merge_counts: np.ndarray | None = None
    merge_weights: np.ndarray | None = None
    merge_fast_weights: np.ndarray | None = None
    light_end: np.ndarray | None = None
    support: np.ndarray | None = None

    @property
    def t(self) -> int:
        return self.k + 1 - self.s

    @property
    def technique(self) -> Technique:
        """The technique that built the path (a connection, or merging at x_s)."""
        return Technique.merge(self.k, self.s) if self.merged else Technique(self.k, self.s)

    @property
    def weight(self) -> float:
        """w_s(x̄), the weight of the technique that built the path."""
        if self.merged:
            return float(self.merge_weights[self.s - 1])
        return float(self.weights[self.s])

    @property
    def fast_weight(self) -> float:
        """The renderer's weight of the technique that built the path."""
        if self.merged:
            return float(self.merge_fast_weights[self.s - 1])
        return float(self.fast_weights[self.s])

    def rows(self) -> list[dict]:
        """One row per technique of the path's length that the render runs (connections,
        then, under VCM, the merges): technique, pdf p(x̄) (0 where it cannot sample the
        path), can_sample, count n, weight w(x̄), fast_weight (the renderer's; NaN where
        not computed).  Σ weight = 1."""
        out = [dict(technique=Technique(self.k, q), pdf=float(self.pdfs[q]),
                    can_sample=bool(self.can_sample[q]), count=int(self.counts[q]),
                    weight=float(self.weights[q]), fast_weight=float(self.fast_weights[q]))
               for q in range(self.k + 2)]
        if self.merge_pdfs is not None:
            out += [dict(technique=Technique.merge(self.k, q + 1), pdf=float(self.merge_pdfs[q]),
                         can_sample=bool(self.merge_can_sample[q]), count=int(self.merge_counts[q]),
                         weight=float(self.merge_weights[q]),
                         fast_weight=float(self.merge_fast_weights[q]))
                    for q in range(self.k - 1)]
        return out

    @property
    def weighted(self) -> float:
        """w_s(x̄) f_j(x̄)/p_s(x̄): what the path adds to the combined estimate."""
        return self.weight * self.value

    @property
    def light_vertices(self) -> np.ndarray:
        """The light sub-path as walked: x_0 … x_{s−1}, and for a merge its own y_i beside x_i."""
        if self.merged:
            return np.vstack([self.positions[:self.s], self.light_end[None, :]])
        return self.positions[:self.s]

    @property
    def camera_vertices(self) -> np.ndarray:
        return self.positions[self.s:]

    @property
    def connection(self) -> np.ndarray | None:
        """The connection edge [x_{s−1}, x_s], or None (s = 0, t = 0, a merge)."""
        if 1 <= self.s <= self.k and not self.merged:
            return self.positions[self.s - 1:self.s + 1]
        return None


@dataclass
class PixelPaths:
    """Sample paths of every technique through one pixel (``paths[s]``: a list).

    ``pairs`` sub-path pairs were drawn; technique s built ``found[s]`` paths that
    contribute to the pixel, of which ``paths[s]`` were kept (see compute_pixel_paths).
    ``complete`` False: a technique that can sample the scene found none yet, and the
    larger batch is still to be drawn.
    Under VCM (``radius`` set), ``iterations`` VCM iterations (each of P light sub-paths)
    gave ``merge_found[i]`` merges at x_i, of which ``merge_paths[i]`` were kept.
    """

    pixel: int
    length: int
    mis: str
    beta: float
    pairs: int
    paths: dict[int, list[SamplePath]]
    found: dict[int, int] = field(default_factory=dict)   # paths each technique found
    choose: str = "contribution"
    complete: bool = True      # False: the first batch only (compute_pixel_paths' escalate)
    radius: float | None = None
    iterations: int = 0
    merge_paths: dict[int, list[SamplePath]] = field(default_factory=dict)
    merge_found: dict[int, int] = field(default_factory=dict)

    def all(self) -> list[SamplePath]:
        return [p for s in sorted(self.paths) for p in self.paths[s]] + \
            [p for i in sorted(self.merge_paths) for p in self.merge_paths[i]]

    def of(self, technique: Technique) -> list[SamplePath]:
        """The kept paths of one technique (a connection or a merge)."""
        if technique.is_merge:
            return list(self.merge_paths.get(technique.vertex, []))
        return list(self.paths.get(technique.s, []))

    def found_by(self, technique: Technique) -> int:
        """How many paths (or merges) of that technique reached the pixel."""
        if technique.is_merge:
            return self.merge_found.get(technique.vertex, 0)
        return self.found.get(technique.s, 0)


def _choose(hits: np.ndarray, value: np.ndarray, per_technique: int, choose: str, seed: int,
            pixel: int, key: int) -> np.ndarray:
    """Which of a technique's ``hits`` (indices, in the order drawn) to keep: resampled ∝
    |value| without replacement (``"contribution"``, from a generator seeded by (seed,
    pixel, key)), or the first ones (``"first"``)."""
    if choose == "contribution" and len(hits) > per_technique:
        rng = np.random.default_rng([int(seed), int(pixel), int(key)])
        share = np.abs(value)
        share = share / share.sum() if share.sum() > 0 else None
        hits = np.sort(rng.choice(hits, size=per_technique, replace=False, p=share))
    elif choose not in ("contribution", "first"):
        raise SceneError("paths", f"unknown path choice {choose!r}: 'contribution' or 'first'")
    return hits[:per_technique]


def compute_pixel_paths(sd, length: int, pixel: int, seed: int, mis: str, beta: float,
                        per_technique: int = 3, pairs: int | None = None,
                        max_pairs: int = 16384, can_sample=None,
                        choose: str = "contribution", escalate: bool = True) -> PixelPaths:
    """Up to ``per_technique`` paths of each technique that contribute to ``pixel``.

    Starts with ``pairs`` sub-path pairs (default 8 per pixel of the image, within
    1024 … 4096: a light-tracing path lands in the pixel about 8 times; a click must
    answer within 0.3 s) and, while a technique that ``can_sample`` (a bool per s; default
    all) has found no path, draws ``max_pairs`` instead.  Pair i always comes from
    stream (seed, pixel, i), so the larger batch extends the smaller one.

    Which of the paths a technique found are kept: ``"contribution"`` (default)
    resamples them in proportion to f_j/p_s, without replacement, so the paths shown
    are distributed like the technique's share of the pixel value (where the value
    comes from, not the many paths that add almost nothing); ``"first"`` keeps the
    first ones drawn.  Both are deterministic: the resampling draws from a generator
    seeded by (seed, pixel, s).

    ``escalate=False`` stops after the first batch; the result's ``complete`` then says
    whether the larger batch would have been drawn (a live inspector shows the first
    batch's paths at once and draws the larger one at its next tick).
    """
    from ..kernels.diagnostics import sample_technique_paths
    from ..reference.mis import PathPdfs, reference_weights

    heuristic = heuristic_code(mis, beta)
    k, P = length, sd.cam_pixels
    S = k + 2
    wanted = np.ones(S, bool) if can_sample is None else np.asarray(can_sample, bool)
    if pairs is None:
        pairs = int(min(max(8 * P, 1024), 4096))
    pairs = min(pairs, max(max_pairs, 1))
    while True:
        pos, seg, value, _, light, splat, weights_all = sample_technique_paths(
            sd, k, pixel, seed, pairs, heuristic, float(beta))
        found = ((value != 0) & (splat == pixel)).any(axis=0)
        complete = bool((found | ~wanted).all()) or pairs >= max_pairs
        if complete or not escalate:
            break
        pairs = max_pairs       # one more, larger batch (it repeats the first: same streams)
    counts = np.array([tq.sample_count(P) for tq in techniques_of_length(k)], dtype=np.int64)
    out = {s: [] for s in range(S)}
    found = {}
    for s in range(S):
        hits = np.flatnonzero((value[:, s] != 0) & (splat[:, s] == pixel))
        found[s] = len(hits)
        for i in _choose(hits, value[hits, s], per_technique, choose, seed, pixel, s):
            pdf = PathPdfs(sd, pos[i, s], seg[i, s], light[i, s])
            able = np.array([pdf.can_sample(q) for q in range(S)])
            pdfs = np.array([pdf.technique_pdf(q) for q in range(S)])
            w = reference_weights(sd, pos[i, s], seg[i, s], light[i, s], heuristic, beta)
            out[s].append(SamplePath(
                s=s, k=k, index=int(i), positions=pos[i, s].copy(), segments=seg[i, s].copy(),
                light=int(light[i, s]), value=float(value[i, s]), splat_pixel=int(splat[i, s]),
                pdfs=pdfs, can_sample=able, counts=counts, weights=np.asarray(w, float),
                fast_weights=weights_all[i, s].copy()))
    return PixelPaths(pixel=pixel, length=k, mis=mis, beta=float(beta), pairs=pairs, paths=out,
                      found=found, choose=choose, complete=complete)


def merge_support(sd, seg: int, point, radius: float) -> np.ndarray:
    """The ends [2, 2] of the merging kernel's support around ``point`` on segment ``seg``:
    the part of the segment within ``radius`` of it, clipped at the segment's ends (its
    length is ℓ_r of kernels/merging.py, ``merge_length``)."""
    a, b = np.asarray(sd.seg_a[seg], float), np.asarray(sd.seg_b[seg], float)
    p = np.asarray(point, float)
    e = (b - a) / np.hypot(*(b - a))
    return np.array([p - min(radius, float(np.hypot(*(p - a)))) * e,
                     p + min(radius, float(np.hypot(*(p - b)))) * e])


def _vcm_path_weights(sd, path, heuristic, beta, radius):
    """(pdfs [k+2], can_sample, merge_pdfs [k−1], merge_can_sample, weights, merge_weights)
    of a path from its densities (a PathPdfs), by the slow reference's definitions."""
    from ..reference.mis import reference_vcm_weights
    k = path.k
    pdfs = np.array([path.technique_pdf(q) for q in range(k + 2)])
    able = np.array([path.can_sample(q) for q in range(k + 2)])
    mpdfs = np.array([path.merge_pdf(i, radius) for i in range(1, k)])
    mable = np.array([path.can_merge(i) for i in range(1, k)], dtype=bool)
    w, mw = reference_vcm_weights(sd, path.pos, path.seg, path.light, heuristic, beta,
                                  radius=radius, path=path)
    return pdfs, able, mpdfs, mable, np.asarray(w, float), np.asarray(mw, float)


def compute_vcm_pixel_paths(sd, length: int, pixel: int, seed: int, mis: str, beta: float,
                            radius: float, per_technique: int = 3, pairs: int | None = None,
                            max_pairs: int = 16384, can_sample=None, can_merge=None,
                            choose: str = "contribution", escalate: bool = True) -> PixelPaths:
    """:func:`compute_pixel_paths` under VCM with merging radius ``radius``: the same
    connection paths (the same streams), weighed over connections and merges, and the
    merges that land in ``pixel``.

    Merges come from VCM iterations 0, 1, … (kernels/diagnostics.py,
    ``sample_merge_paths``: the pixel's camera sub-path against all P light sub-paths of
    the iteration, as the renderer merges them), as many iterations as make about
    ``pairs`` light sub-paths (at least 4), and, while a merge that ``can_merge`` (a bool
    per i = 1 … k−1) found none, about ``max_pairs``.  Which are kept: as for the
    connections (``choose``), resampled ∝ f/p_M.  Every weight is the slow reference's
    (reference/mis.py, ``reference_vcm_weights``) beside the renderer's, with N_L = P.
    ``escalate=False``: the first batches only (``complete`` says whether that was all).
    """
    from ..kernels.diagnostics import sample_merge_paths, sample_vcm_paths
    from ..reference.mis import PathPdfs

    heuristic = heuristic_code(mis, beta)
    k, P = length, int(sd.cam_pixels)
    S = k + 2
    wanted = np.ones(S, bool) if can_sample is None else np.asarray(can_sample, bool)
    mwanted = np.ones(k - 1, bool) if can_merge is None else np.asarray(can_merge, bool)
    if pairs is None:
        pairs = int(min(max(8 * P, 1024), 4096))
    pairs = min(pairs, max(max_pairs, 1))
    enabled = np.ones(S, dtype=np.bool_)
    while True:
        pos, seg, value, light, _, _, all_conn, all_merge, splat = sample_vcm_paths(
            sd, k, pixel, seed, pairs, heuristic, float(beta), float(radius), True, enabled)
        hit = (value != 0) & (splat == pixel)
        complete = bool((hit.any(axis=0) | ~wanted).all()) or pairs >= max_pairs
        if complete or not escalate:
            break
        pairs = max_pairs
    iterations = max(4, -(-pairs // P))
    while True:
        (mpos, mseg, mlight, mvert, ypos, mvalue, mweight, mconn, mmerge, mfwd, mrev, _, _, _,
         n_found) = sample_merge_paths(sd, k, pixel, seed, iterations, heuristic, float(beta),
                                       float(radius), enabled, MAX_MERGES)
        m = min(int(n_found), MAX_MERGES)
        have = np.array([(mvert[:m] == i).any() for i in range(1, k)], dtype=bool)
        merged_all = bool((have | ~mwanted).all()) or iterations * P >= max_pairs
        if merged_all or not escalate:
            complete = complete and merged_all
            break
        iterations = max(iterations + 1, -(-max_pairs // P))
    counts = np.array([tq.sample_count(P) for tq in techniques_of_length(k)], dtype=np.int64)
    mcounts = np.array([tq.sample_count(P) for tq in merging_techniques(k)], dtype=np.int64)
    out, found = {s: [] for s in range(S)}, {}
    for s in range(S):
        hits = np.flatnonzero(hit[:, s])
        found[s] = len(hits)
        for i in _choose(hits, value[hits, s], per_technique, choose, seed, pixel, s):
            path = PathPdfs(sd, pos[i, s], seg[i, s], light[i, s])
            pdfs, able, mpdfs, mable, w, mw = _vcm_path_weights(sd, path, heuristic, beta, radius)
            out[s].append(SamplePath(
                s=s, k=k, index=int(i), positions=pos[i, s].copy(), segments=seg[i, s].copy(),
                light=int(light[i, s]), value=float(value[i, s]), splat_pixel=int(splat[i, s]),
                pdfs=pdfs, can_sample=able, counts=counts, weights=w,
                fast_weights=all_conn[i, s].copy(), radius=float(radius), merge_pdfs=mpdfs,
                merge_can_sample=mable, merge_counts=mcounts, merge_weights=mw,
                merge_fast_weights=all_merge[i, s, 1:k].copy()))
    merges, merge_found = {i: [] for i in range(1, k)}, {}
    for i in range(1, k):
        hits = np.flatnonzero(mvert[:m] == i)
        merge_found[i] = len(hits)
        # f/p_M of one merge: N_L × the renderer's estimate, which divides by N_L
        for q in _choose(hits, mvalue[hits], per_technique, choose, seed, pixel, S + i):
            path = PathPdfs(sd, mpos[q], mseg[q], mlight[q]).merged_at(i, mfwd[q], mrev[q])
            pdfs, able, mpdfs, mable, w, mw = _vcm_path_weights(sd, path, heuristic, beta, radius)
            merges[i].append(SamplePath(
                s=i, k=k, index=int(q), positions=mpos[q].copy(), segments=mseg[q].copy(),
                light=int(mlight[q]), value=float(mvalue[q]) * P, splat_pixel=int(pixel),
                pdfs=pdfs, can_sample=able, counts=counts, weights=w,
                fast_weights=mconn[q].copy(), radius=float(radius), merged=True,
                merge_pdfs=mpdfs, merge_can_sample=mable, merge_counts=mcounts,
                merge_weights=mw, merge_fast_weights=mmerge[q, 1:k].copy(),
                light_end=ypos[q].copy(),
                support=merge_support(sd, int(mseg[q, i]), mpos[q, i], radius)))
    return PixelPaths(pixel=pixel, length=k, mis=mis, beta=float(beta), pairs=pairs, paths=out,
                      found=found, choose=choose, complete=complete, radius=float(radius),
                      iterations=iterations, merge_paths=merges, merge_found=merge_found)


# ---------------------------------------------------------------------------------
# the state


@dataclass
class PassRecord:
    spp: int
    seed: int
    seconds: float


@dataclass
class _Accumulator:
    """Sample-count-weighted sums of the passes' means and squared standard errors."""

    n: int = 0
    sums: dict = field(default_factory=dict)
    samples: np.ndarray | None = None
    seconds: float = 0.0
    first: TechniqueImages | None = None
    classes: list = field(default_factory=list)   # (spp, PathClasses) of each pass

    KEYS = ("unweighted", "weighted", "image")
    MERGE_KEYS = ("merge_unweighted", "merge_weighted")

    def add(self, r: TechniqueImages):
        n = r.spp
        keys = self.KEYS + (self.MERGE_KEYS if isinstance(r, VCMImages) else ())
        for key in keys:
            m, e = getattr(r, key), getattr(r, key + "_stderr")
            if key not in self.sums:
                self.sums[key] = [n * m, (n * e) ** 2]
            else:
                self.sums[key][0] = self.sums[key][0] + n * m
                self.sums[key][1] = self.sums[key][1] + (n * e) ** 2
        self.samples = r.samples.copy() if self.samples is None else self.samples + r.samples
        if r.classes is not None:
            self.classes.append((n, r.classes))
        self.n += n
        self.seconds += r.seconds
        if self.first is None:
            self.first = r

    def result(self, seed: int, passes: int) -> TechniqueImages:
        f, N = self.first, self.n
        est = {key: (s / N, np.sqrt(q) / N) for key, (s, q) in self.sums.items()}
        common = dict(
            scene=f.scene, length=f.length, spp=N, seed=seed, s=f.s, t=f.t,
            unweighted=est["unweighted"][0], unweighted_stderr=est["unweighted"][1],
            weighted=est["weighted"][0], weighted_stderr=est["weighted"][1],
            image=est["image"][0], image_stderr=est["image"][1], can_sample=f.can_sample,
            obstacle=f.obstacle,
            samples=self.samples, mis=f.mis, beta=f.beta, seconds=self.seconds,
            extra=dict(passes=passes), classes=self._combined_classes())
        if not isinstance(f, VCMImages):
            return TechniqueImages(**common)
        return VCMImages(
            **common, merge_vertex=f.merge_vertex,
            merge_unweighted=est["merge_unweighted"][0],
            merge_unweighted_stderr=est["merge_unweighted"][1],
            merge_weighted=est["merge_weighted"][0], merge_weighted_stderr=est["merge_weighted"][1],
            merge_can_sample=f.merge_can_sample, merge_obstacle=f.merge_obstacle, radius=f.radius,
            radius_final=f.radius_final, alpha=f.alpha, estimator=f.estimator)

    def _combined_classes(self):
        """The passes' path classes as one (made again only when a pass was added)."""
        if not self.classes:
            return None
        if getattr(self, "_classes_of", None) != len(self.classes):
            self._classes, self._classes_of = PathClasses.combine(self.classes), len(self.classes)
        return self._classes


#: the largest class sums the inspector's passes make (bytes): beyond, no class split
CLASS_BYTES = 32 << 20


class InspectorState:
    """Everything the inspector shows, and every change the user can make.

    ``technique`` is None (every technique) or the s of one technique; ``spp`` the
    sample count the progressive render refines to; ``first_spp`` that of its first
    pass (default: 256 pixel samples in all, at least 1 per pixel).  ``lights`` are
    the movable lights (:class:`LightSpec`), ``light_shapes`` the indices of the base
    scene's shapes that they replace (the view draws the others as the static scene).

    VCM.  ``merge``: a merging radius (scene units) turns vertex connection and merging
    on (:func:`flatland.integrators.vcm.render_vcm`, a fixed radius): the passes are VCM
    iterations, :meth:`images` a :class:`~flatland.integrators.vcm.VCMImages`, the
    techniques (:attr:`techniques`) the k + 2 connections and the k − 1 merges, and a
    pixel's paths include its merges (:func:`compute_vcm_pixel_paths`).  :meth:`set_vcm`
    turns it off and on again (:attr:`merge_radius` is kept; without ``merge`` it is
    ``DEFAULT_MERGE_FRACTION`` × the scene's size).  With VCM off everything is BPT's, as
    if it had never been on.  ``technique`` may then also be a merging technique
    (``Technique.merge(k, i)``); the path classes are not split under VCM.
    """

    def __init__(self, scene: Scene, length: int = 3, technique: int | None = None,
                 mis: str = "balance", spp: int = 1024, seed: int = 0, beta: float = 2.0,
                 first_spp: int | None = None, pixel: int | None = None,
                 paths_per_technique: int = 3, max_pairs: int = 16384,
                 merge: float | None = None):
        heuristic_code(mis, beta)
        self.base_scene = scene
        self.lights, self.light_shapes = _light_specs(scene)
        self.seed = int(seed)
        self.beta = float(beta)
        self.mis = mis
        self.paths_per_technique = int(paths_per_technique)
        self.max_pairs = int(max_pairs)
        self.quick_paths = False        # see pixel_paths
        self._first_spp = first_spp
        self.scene = scene
        self.sd = None
        self.revision = 0          # bumped whenever the images are reset
        self.scene_revision = 0    # bumped whenever the scene (a light) changes
        self._rebuild_scene(initial=True)
        P = self.sd.cam_pixels
        self.vcm = merge is not None
        self.merge_radius = self._check_radius(
            DEFAULT_MERGE_FRACTION * float(self.sd.scene_size) if merge is None else merge)
        self.length = self._check_length(length)
        self.spp = self._check_spp(spp)
        self.technique = self._check_technique(technique)
        self.pixel = P // 2 if pixel is None else self._check_pixel(pixel)
        self._path_index: int | None = None      # None: the default path (see path_index)
        self._pixel_paths: PixelPaths | None = None
        self.first_render_seconds: float | None = None   # pass 0 of the latest reset
        self.passes: list[PassRecord] = []
        self._reset()

    # --- checks -----------------------------------------------------------------------

    @property
    def n_pixels(self) -> int:
        return int(self.sd.cam_pixels)

    @property
    def first_spp(self) -> int:
        if self._first_spp is not None:
            return int(self._first_spp)
        return max(1, 256 // self.n_pixels)

    def _check_length(self, k):
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= 64:
            raise SceneError("length", f"path length must be a whole number in 1 … 64, got {k!r}")
        return int(k)

    def _check_spp(self, n):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise SceneError("spp", f"samples per pixel must be a whole number ≥ 1, got {n!r}")
        return int(n)

    def _check_radius(self, r):
        check_merge_settings(r, 1.0, float(self.sd.scene_size))
        return float(r)

    def _check_technique(self, s):
        if s is None:
            return None
        if isinstance(s, Technique):
            if s.length != self.length:
                raise SceneError("technique", f"{s.label} is of length {s.length}, the inspector "
                                 f"shows length {self.length}")
            if not s.is_merge:
                return int(s.s)
            if not self.vcm:
                raise SceneError("technique", f"{s.label}: merging runs only under VCM "
                                 "(set_vcm(True), the key m, or --merge R)")
            return s
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s <= self.length + 1:
            raise SceneError("technique", f"must be a whole number in 0 … {self.length + 1} "
                             f"(length {self.length}), or None for every technique, got {s!r}")
        return int(s)

    def _check_pixel(self, j):
        P = self.n_pixels
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 0 <= j < P:
            raise SceneError("pixel", f"must be a whole number in 0 … {P - 1}, got {j!r}")
        return int(j)

    def _check_light(self, i):
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < len(self.lights):
            n = len(self.lights)
            known = f"0 … {n - 1}" if n else "none: this scene has no movable light"
            raise SceneError("light", f"no light {i!r} (lights: {known})")
        return int(i)

    # --- changes ------------------------------------------------------------------------

    def _rebuild_scene(self, initial: bool = False):
        self.scene = self.base_scene if initial else _build_scene(
            self.base_scene, self.lights, self.light_shapes)
        self.sd = compile_scene(self.scene)
        self.scene_revision += 1

    def _reset(self):
        """Drop the accumulated passes and the pixel paths: the image changed."""
        self._acc = _Accumulator()
        self.passes = []
        self._schedule = self._continue_schedule(self.spp)
        self._pixel_paths = None
        self.revision += 1

    @property
    def techniques(self) -> tuple[Technique, ...]:
        """The techniques the render runs, in the order the strips and tables show them:
        the k + 2 connections, then under VCM the k − 1 merges."""
        return all_techniques(self.length) if self.vcm else techniques_of_length(self.length)

    def set_length(self, k: int):
        k = self._check_length(k)
        if k != self.length:
            self.length = k
            tq = self.technique
            if isinstance(tq, Technique):        # merging at x_i: kept while i < k
                self.technique = Technique.merge(k, tq.vertex) if tq.vertex < k else None
            elif tq is not None and tq > k + 1:
                self.technique = None
            self._path_index = None
            self._reset()

    def set_vcm(self, on: bool, radius: float | None = None):
        """VCM on (with ``radius``, or the current :attr:`merge_radius`) or off (BPT)."""
        if radius is not None:
            radius = self._check_radius(radius)
        on = bool(on)
        changed = on != self.vcm or (on and radius is not None and radius != self.merge_radius)
        if radius is not None:
            self.merge_radius = radius
        if not changed:
            return
        self.vcm = on
        if not on and isinstance(self.technique, Technique):
            self.technique = None
        self._path_index = None
        self._reset()

    def toggle_vcm(self):
        """Key m: VCM on / off."""
        self.set_vcm(not self.vcm)

    def set_technique(self, s: int | None):
        self.technique = self._check_technique(s)
        self._path_index = None

    def set_mis(self, name: str):
        heuristic_code(name, self.beta)
        if name != self.mis:
            self.mis = name
            self._reset()

    def set_spp(self, n: int):
        """Refine to n samples per pixel: more continues the render, fewer starts it again."""
        n = self._check_spp(n)
        if n == self.spp:
            return
        self.spp = n
        if n < self.rendered_spp:
            self._reset()
        else:
            self._schedule = self._continue_schedule(n)

    def _continue_schedule(self, n):
        return pass_sizes(n, self.first_spp, self.n_pixels, [p.spp for p in self.passes])

    def select_pixel(self, j: int) -> PixelPaths:
        j = self._check_pixel(j)
        if j != self.pixel:
            self.pixel = j
            self._pixel_paths = None
            self._path_index = None
        return self.pixel_paths

    def drop_pixel_paths(self):
        """Sample the pixel's paths again at the next look (e.g. with a new ``max_pairs``)."""
        self._pixel_paths = None

    def select_path(self, i: int):
        """Make the i-th of :meth:`visible_paths` the selected one (wraps around)."""
        n = len(self.visible_paths())
        self._path_index = int(i) % n if n else 0

    @property
    def path_index(self) -> int:
        """Index of the selected path in :meth:`visible_paths`.

        Until one is chosen: the first path of the chosen technique, or, showing every
        technique, the path whose weighted estimate w_s(x̄) f_j(x̄)/p_s(x̄) is largest,
        the one a student asks about.  It depends on the pixel's paths alone (a fixed
        seed), never on the progressive passes, so refining does not change it.
        """
        if self._path_index is not None:
            return self._path_index
        paths = self.visible_paths()
        if self.technique is not None or not paths:
            return 0
        return int(np.argmax([p.weighted for p in paths]))

    def move_light(self, index: int, position) -> None:
        """Put light ``index``'s centre at ``position`` and start the render again."""
        index = self._check_light(index)
        x, y = (float(v) for v in position)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise SceneError("light", f"a light position must be finite, got {position!r}")
        self.lights[index] = replace(self.lights[index], centre=(x, y))
        self._rebuild_scene()
        self._reset()

    def set_light_size(self, index: int, length: float) -> None:
        """Scale light ``index`` about its centre to total length ``length``, keeping its power.

        0 makes it a point light; a point light given a length becomes a horizontal,
        two-sided segment light.
        """
        index = self._check_light(index)
        length = float(length)
        if not (math.isfinite(length) and length >= 0):
            raise SceneError("light", f"a light's size must be a finite length ≥ 0, got {length!r}")
        if length < 1e-6 * self.sd.scene_size:
            length = 0.0
        self.lights[index] = replace(self.lights[index], size=length)
        self._rebuild_scene()
        self._reset()

    # --- rendering --------------------------------------------------------------------

    @property
    def rendered_spp(self) -> int:
        return sum(p.spp for p in self.passes)

    @property
    def done(self) -> bool:
        return self.rendered_spp >= self.spp

    def step(self) -> bool:
        """Render the next pass (if any is left).  Returns whether more passes remain."""
        i = len(self.passes)
        if i >= len(self._schedule):
            return False
        n, seed = self._schedule[i], pass_seed(self.seed, i)
        start = time.perf_counter()
        if self.vcm:
            r = render_vcm(self.scene, self.length, n, seed, radius=self.merge_radius,
                           mis=self.mis, beta=self.beta, compiled=self.sd)
        else:
            r = render_techniques(self.scene, self.length, n, seed, self.mis, self.beta,
                                  compiled=self.sd, classes=self.split_by_class)
        seconds = time.perf_counter() - start
        self._acc.add(r)
        self.passes.append(PassRecord(spp=n, seed=seed, seconds=seconds))
        if i == 0:
            self.first_render_seconds = seconds
        return len(self.passes) < len(self._schedule)

    def remaining_seconds(self) -> float:
        """About how long the passes left would take: their samples at the latest pass's
        seconds per sample (0 when done; inf before the first pass)."""
        left = sum(self._schedule[len(self.passes):])
        if not left:
            return 0.0
        if not self.passes:
            return math.inf
        last = self.passes[-1]
        return left * last.seconds / last.spp

    def refine(self, max_seconds: float | None = None) -> TechniqueImages:
        """Render passes until done (or for about ``max_seconds``); the combined images."""
        start = time.perf_counter()
        while self.step():
            if max_seconds is not None and time.perf_counter() - start > max_seconds:
                break
        return self.images()

    def images(self) -> TechniqueImages:
        """The current images, all passes combined (renders the first pass if none yet)."""
        if not self.passes:
            self.step()
        return self._acc.result(self.seed, len(self.passes))

    def technique_rows(self, images=None) -> list[dict]:
        """One row per technique of :attr:`techniques`, what the strips and the pixel table
        show: technique, unweighted [P] and its stderr, weighted [P], share [P] (weighted ÷
        the combined image; the shares of a pixel sum to 1 over the rows), can_sample,
        why_not (None where it can sample the scene)."""
        im = images or self.images()
        shares = im.shares
        rows = [dict(technique=tq, unweighted=im.unweighted[q], unweighted_stderr=im.unweighted_stderr[q],
                     weighted=im.weighted[q], share=shares[q], can_sample=bool(im.can_sample[q]),
                     why_not=why)
                for q, (tq, why) in enumerate(zip(techniques_of_length(self.length), im.why_not))]
        if isinstance(im, VCMImages):
            mshares = im.merge_shares
            rows += [dict(technique=tq, unweighted=im.merge_unweighted[q],
                          unweighted_stderr=im.merge_unweighted_stderr[q], weighted=im.merge_weighted[q],
                          share=mshares[q], can_sample=bool(im.merge_can_sample[q]), why_not=why)
                     for q, (tq, why) in enumerate(zip(merging_techniques(self.length), im.merge_why_not))]
        return rows

    @property
    def split_by_class(self) -> bool:
        """Whether the passes split the images by path class (flatland/path_class.py):
        when the scene has more than one kind of surface (else every path of a length is
        of one class) and the class sums are small (b^(k−1) classes of length k), so that
        a pass stays quick."""
        letters = scene_letters(self.scene)
        return len(letters) > 1 and ClassSums.bytes_needed(
            letters, self.length, self.length, self.n_pixels, 4) <= CLASS_BYTES

    def pixel_classes(self, j: int | None = None, images=None) -> list[tuple[str, float, list[int]]]:
        """The path classes of pixel j (default: the selected one), largest share of the
        combined pixel first: [(class, share, the techniques s that cannot sample it)];
        empty without the class split.  ``images``: the current images, if at hand."""
        c = (images or self.images()).classes
        if c is None:
            return []
        j = self.pixel if j is None else self._check_pixel(j)
        share = c.shares(j)
        able = can_sample_scene(self.scene, self.length)
        return [(c.names[i], float(share[i]),
                 [s for s in range(self.length + 2) if able[s] and c.obstacle[s, i] != CAN_SAMPLE])
                for i in np.argsort(-share) if share[i] > 0]

    def pixel_missing_share(self, s: int, j: int | None = None, images=None) -> float:
        """The share of pixel j's combined value in classes technique s cannot sample."""
        c = (images or self.images()).classes
        j = self.pixel if j is None else self._check_pixel(j)
        return 0.0 if c is None else c.missing_share(s, j)

    # --- paths --------------------------------------------------------------------------

    @property
    def pixel_paths(self) -> PixelPaths:
        """The selected pixel's paths (sampled at the first look after a change).

        With ``quick_paths`` set (a live inspector), a search that needs the larger batch
        of sub-path pairs stops after the first one and the result says ``complete=False``
        until :meth:`complete_pixel_paths`; otherwise the search is whole at once.  Both
        end with the same paths.  Under VCM the merges too (:func:`compute_vcm_pixel_paths`).
        """
        pp = self._pixel_paths
        if pp is None or not (pp.complete or self.quick_paths):
            if self.vcm:
                self._pixel_paths = compute_vcm_pixel_paths(
                    self.sd, self.length, self.pixel, self.seed, self.mis, self.beta,
                    self.merge_radius, self.paths_per_technique, max_pairs=self.max_pairs,
                    can_sample=can_sample_scene(self.scene, self.length),
                    can_merge=merge_scene_obstacles(self.scene, self.length) == CAN_SAMPLE,
                    escalate=not self.quick_paths)
            else:
                self._pixel_paths = compute_pixel_paths(
                    self.sd, self.length, self.pixel, self.seed, self.mis, self.beta,
                    self.paths_per_technique, max_pairs=self.max_pairs,
                    can_sample=can_sample_scene(self.scene, self.length),
                    escalate=not self.quick_paths)
        return self._pixel_paths

    @property
    def has_pixel_paths(self) -> bool:
        """Whether the selected pixel's paths are sampled (else the next look samples them)."""
        return self._pixel_paths is not None

    @property
    def pixel_paths_complete(self) -> bool:
        return self._pixel_paths is not None and self._pixel_paths.complete

    def complete_pixel_paths(self) -> PixelPaths:
        """The whole search for the selected pixel's paths, the larger batch included."""
        quick, self.quick_paths = self.quick_paths, False
        try:
            return self.pixel_paths       # a partial search is drawn again, whole
        finally:
            self.quick_paths = quick

    def visible_paths(self) -> list[SamplePath]:
        """The paths to draw: those of the chosen technique, or the first of each."""
        pp = self.pixel_paths
        if isinstance(self.technique, Technique):
            return pp.of(self.technique)
        if self.technique is not None:
            return list(pp.paths[self.technique])
        return [ps[0] for s, ps in sorted(pp.paths.items()) if ps] + \
            [ps[0] for i, ps in sorted(pp.merge_paths.items()) if ps]

    @property
    def selected_path(self) -> SamplePath | None:
        paths = self.visible_paths()
        if not paths:
            return None
        return paths[self.path_index % len(paths)]

    def suggest_pixel(self, candidates: int = 5) -> int:
        """A pixel worth inspecting: among a few evenly spread, lit pixels, the one where the
        most techniques that can sample the scene found a path (ties: the brightest).
        Under VCM the merges count too, and a selected merging technique first."""
        im = self.images()
        P, able = self.n_pixels, can_sample_scene(self.scene, self.length)
        order = np.argsort(-im.image, kind="stable")
        lit = order[:max(1, P // 2)]
        picks = sorted({int(lit[int(q)]) for q in np.linspace(0, len(lit) - 1, candidates)})
        best, best_key = self.pixel, None
        for j in picks:
            if self.vcm:
                pp = compute_vcm_pixel_paths(
                    self.sd, self.length, j, self.seed, self.mis, self.beta, self.merge_radius, 1,
                    max_pairs=min(self.max_pairs, 4096), can_sample=able, choose="first",
                    can_merge=merge_scene_obstacles(self.scene, self.length) == CAN_SAMPLE)
            else:
                pp = compute_pixel_paths(self.sd, self.length, j, self.seed, self.mis, self.beta,
                                         1, max_pairs=min(self.max_pairs, 4096), can_sample=able,
                                         choose="first")
            found = sum(1 for s in range(self.length + 2) if able[s] and pp.paths[s])
            if self.vcm:
                chosen = isinstance(self.technique, Technique) and bool(pp.of(self.technique))
                found += sum(1 for ps in pp.merge_paths.values() if ps) + 100 * chosen
            key = (found, im.image[j])
            if best_key is None or key > best_key:
                best, best_key = j, key
        return best

    def pixel_cone(self, j: int, rays: int = 24) -> np.ndarray:
        """The part of the plane pixel j sees: the camera, then where ``rays`` rays across
        the pixel first hit the scene (a polygon; rays that miss end at twice the scene's size).

        From the centre of the lens; for a thin lens the pixel sees a little more.
        """
        from ..kernels.geometry import intersect_few
        j = self._check_pixel(j)
        cam = self.scene.camera
        c, d, r = np.asarray(cam.position, float), np.asarray(cam.direction), np.asarray(cam.right)
        u = -cam.tan_half + (j + np.linspace(0.0, 1.0, rays)) * cam.pixel_width
        dirs = d[None, :] + u[:, None] * r[None, :]
        dirs /= np.hypot(dirs[:, 0], dirs[:, 1])[:, None]
        far = 2.0 * float(self.sd.scene_size)
        t = np.empty(rays)
        seg = np.empty(rays, dtype=np.int64)
        intersect_few(self.sd, np.repeat(c[None, :], rays, axis=0), dirs, 1e-9, far, t, seg)
        t = np.where(np.isfinite(t) & (seg >= 0), t, far)
        return np.vstack([c[None, :], c + t[:, None] * dirs])

    def light_at(self, xy, tolerance: float) -> int | None:
        """The light nearest to ``xy`` within ``tolerance`` (world units), or None."""
        best, which = tolerance, None
        p = np.asarray(xy, float)
        for i, spec in enumerate(self.lights):
            pts = spec.points()
            if len(pts) == 1:
                d = float(np.hypot(*(pts[0] - p)))
            else:
                q = np.vstack([pts, pts[:1]]) if spec.closed else pts
                d = min(_seg_dist(p, a, b) for a, b in zip(q[:-1], q[1:]))
            if d <= best:
                best, which = d, i
        return which


def _seg_dist(p, a, b) -> float:
    ab = b - a
    u = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.hypot(*(a + u * ab - p)))
