"""Lecture figures for "Bidirectional path sampling techniques" (Křivánek's course).

:func:`write_technique_figures` writes three figures into a directory:

``technique_table.png``
    Veach's table of techniques: one row per path length k = 1 … K, one column per
    technique s = 0 … K+1 (t = k + 1 − s).  Each cell is that technique's own
    (unweighted) image of the length-k light and, under it, its MIS weight per
    pixel; the right-hand column is the combined (MIS-weighted) image of the row.
``all_techniques.png``
    "All possible bidirectional techniques": one path x_0 … x_k drawn once per
    technique s = 0 … k+1, light sub-path vertices warm, camera sub-path vertices
    cool, the connection edge dashed, with the technique's MIS weight for that path.
``mis_weights.png``
    "High MIS weight, low MIS weight: singularity cancelled": two paths of length 3,
    one whose connection edge x_1 x_2 is long, one whose edge is very short (in a
    corner of the scene), with the weight of every technique for each, and the
    weight, the unweighted and the weighted estimate of the connection technique as
    the edge shrinks.

The numbers behind the second and third figures come from :func:`example_path`
and :func:`mis_weights_data`, computed from the definitions
(:func:`flatland.reference.contribution.path_numbers`: the pdfs of
:mod:`flatland.reference.mis`, f_j of
:func:`~flatland.reference.contribution.measurement_contribution`), so tests can
check the data rather than pixels.

With a merging radius (``merge=`` r, ``flatland techniques --merge R``) it writes their
vertex connection and merging versions instead, ``technique_table_vcm.png`` (a merging
row under each length, from :func:`~flatland.integrators.vcm.render_vcm_lengths`),
``all_techniques_vcm.png`` (the same path, its k − 1 merges drawn as the light sub-path
ending at y_i within r of x_i, the kernel's support of length 2r along the surface
magnified; weights from the kernels, :func:`vcm_path_numbers`) and ``mis_weights_vcm.png``
(the same paths and family under one MIS over connections and merges, and the short path
as the radius grows: :func:`mis_weights_vcm_data`; the constructed paths are weighed by
:func:`~flatland.reference.mis.reference_vcm_weights`, the sampled one by the kernels too).
Which merges can sample a path, and why not, is the technique model's
(:meth:`flatland.technique.Technique.merge`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..technique import Technique, merging_techniques
from ..errors import SceneError
from ..path_class import percent
from ..reference.contribution import measurement_contribution, path_numbers
from ..reference.mis import direction_and_distance
from ..scene import Scene, compile_scene
from . import draw as dr
from .draw import vertex_name
from .page import BACKGROUND, INK, MUTED, font, mpl_figure, mpl_image, paragraph, wrap_text
from .strips import NO_CONTRIBUTION, auto_white, colorbar, hatch_box, strip_image, weight_strip

#: the path length of the MIS-weight figure (x_0 light, x_1, x_2, x_3 camera)
MIS_LENGTH = 3
#: the connection technique whose weight that figure follows (edge x_1 x_2)
MIS_TECHNIQUE = 2

#: the note under a cell naming the path classes its technique cannot sample
MISSED = (150, 70, 40)
#: the background of the technique table's merging rows
MERGE_TINT = (241, 238, 230)

HEURISTIC_NAMES = {"balance": "balance heuristic", "power": "power heuristic",
                   "max": "maximum heuristic", "uniform": "uniform weights",
                   "none": "no MIS (every weight 1)"}


# =====================================================================================
# the numbers
# =====================================================================================

def _crossings(pos) -> int:
    """How many pairs of non-adjacent edges of the polyline cross (for nicer examples)."""
    def ccw(a, b, c):
        return (c[1] - a[1]) * (b[0] - a[0]) - (b[1] - a[1]) * (c[0] - a[0])
    n = 0
    for i in range(len(pos) - 1):
        for j in range(i + 2, len(pos) - 1):
            a, b, c, d = pos[i], pos[i + 1], pos[j], pos[j + 1]
            if ccw(a, b, c) * ccw(a, b, d) < 0 and ccw(c, d, a) * ccw(c, d, b) < 0:
                n += 1
    return n


def _point_segment_distance(p, a, b) -> float:
    e = b - a
    t = min(1.0, max(0.0, float((p - a) @ e) / float(e @ e)))
    return float(np.hypot(*(a + t * e - p)))


def readability(pos, corners=None) -> float:
    """How well a path reads in a diagram (larger is better; world units).

    The smallest of: the distance between any two vertices, the distance of any
    vertex from an edge it does not belong to and (if given) the distance of an
    inner vertex from the scene's ``corners`` (segment end points), scaled down
    for a hairpin turn (sharper than 30°), and divided by 1 + 4 × the number of
    pairs of crossing edges.
    """
    pos = np.asarray(pos, float)
    k = len(pos) - 1
    clear = np.inf
    if corners is not None and k > 1:
        inner = pos[1:k]
        clear = float(np.hypot(*(inner[:, None, :] - corners[None, :, :]).transpose(2, 0, 1)).min())
    for i in range(k + 1):
        for j in range(i + 1, k + 1):
            clear = min(clear, float(np.hypot(*(pos[i] - pos[j]))))
        for j in range(k):
            if i not in (j, j + 1):
                clear = min(clear, _point_segment_distance(pos[i], pos[j], pos[j + 1]))
    turn = 1.0
    for i in range(1, k):
        u, _ = direction_and_distance(pos[i], pos[i - 1])
        v, _ = direction_and_distance(pos[i], pos[i + 1])
        angle = math.acos(max(-1.0, min(1.0, float(u @ v))))
        turn = min(turn, angle / (math.pi / 6))
    return clear * min(turn, 1.0) / (1 + 4 * _crossings(pos))


def example_path(scene: Scene, length: int, seed: int = 1, mis: str = "balance",
                 beta: float = 2.0, compiled=None, pairs: int = 48,
                 shortlist: int = 160) -> dict | None:
    """A path of ``length`` edges that every connection technique can sample.

    Samples sub-path pairs through every 4th pixel (``sample_technique_paths``),
    keeps the paths whose inner vertices all lie on non-delta surfaces, shortlists
    the ``shortlist`` that read best in a diagram (:func:`readability`: vertices
    apart and away from corners, no hairpin turns, no crossing edges), drops those that some able technique samples with zero
    pdf and those whose contribution f_j is below the shortlist's median, and
    returns the one that reads best with the most even MIS weights:
    :func:`path_numbers` plus ``sampled_by`` (the technique that built it) and
    ``sampled_at`` (its pixel and sample index, with ``pairs`` sub-path pairs of stream
    ``seed``), or None if no such path exists.
    """
    from ..kernels.bsdf import is_delta
    from ..kernels.diagnostics import sample_technique_paths
    from ..integrators.bpt import heuristic_code

    heuristic = heuristic_code(mis, beta)
    sd = compiled if compiled is not None else compile_scene(scene)
    k = length
    lo, hi = scene.bounds()
    diag = float(np.hypot(*(hi - lo)))
    corners = np.vstack([sd.seg_a, sd.seg_b])
    P = sd.cam_pixels
    pixels = range(min(2, P - 1), P, 4) if P > 4 else range(P)
    seen = set()
    found = []
    for px in pixels:
        pos, seg, val, _, light, _, _ = sample_technique_paths(sd, k, px, seed, pairs, heuristic,
                                                               float(beta))
        for i, s in zip(*np.nonzero(val)):
            if any(seg[i, s, q] < 0 or is_delta(sd, sd.seg_mat[seg[i, s, q]]) for q in range(1, k)):
                continue
            key = tuple(np.round(pos[i, s].ravel(), 12))
            if key in seen:
                continue
            seen.add(key)
            found.append((readability(pos[i, s], corners), pos[i, s].copy(), seg[i, s].copy(),
                          int(light[i, s]), int(s), (int(px), int(i))))
    found.sort(key=lambda c: -c[0])
    candidates = []
    for clear, pos, seg, light, s, where in found[:shortlist]:
        nums = path_numbers(sd, pos, seg, light, heuristic, beta)
        if nums["f"] <= 0 or not np.all(nums["pdf"][nums["can_sample"]] > 0):
            continue
        if not nums["can_sample"][1:k + 1].all():
            continue
        candidates.append(dict(nums, sampled_by=s, readability=clear, sampled_at=where))
    if not candidates:
        return None
    median = float(np.median([c["f"] for c in candidates]))
    best, best_score = None, -np.inf
    for c in candidates:
        if c["f"] < median:
            continue
        w = c["weights"][c["can_sample"]]
        w = w[w > 0]
        evenness = float(-(w * np.log(w)).sum() / math.log(max(len(w), 2))) if len(w) > 1 else 0.0
        score = min(c["readability"] / (0.12 * diag), 1.0) * (0.5 + evenness)
        if score > best_score:
            best, best_score = c, score
    return best


def vcm_path_numbers(sd, ex: dict, radius: float, seed: int, heuristic: int, beta: float,
                     pairs: int = 48) -> dict:
    """The example path ``ex`` of :func:`example_path` under VCM with radius ``radius``.

    Its weights come from the kernels (``kernels/diagnostics.py``, ``sample_vcm_paths``: the
    very sub-path pair that built it, ``ex["sampled_at"]`` with stream ``seed``), over the
    k + 2 connections and the k − 1 merges at x_1 … x_{k−1}, N_L = P:
    ``weights`` [k+2] and ``merge_weights`` [k−1] (they sum to 1); ``reference_weights``,
    ``reference_merge_weights`` the same from the definitions
    (:func:`flatland.reference.mis.reference_vcm_weights`); ``merge_can_sample`` and
    ``merge_why_not`` from the technique model for the path's delta flags;
    ``merge_length`` ℓ_r(x_i), the clipped kernel's support (m) and ``eta`` = ℓ_r · N_L.
    """
    from ..kernels.diagnostics import sample_vcm_paths
    from ..reference.mis import PathPdfs, merge_support_length, reference_vcm_weights
    from ..technique import merging_techniques

    k = ex["k"]
    px, i = ex["sampled_at"]
    s = ex["sampled_by"]
    pos, seg, value, light, _, _, all_conn, all_merge, _ = sample_vcm_paths(
        sd, k, px, seed, pairs, heuristic, float(beta), float(radius), True,
        np.ones(k + 2, dtype=np.bool_))
    if value[i, s] == 0 or not np.allclose(pos[i, s], ex["pos"], rtol=0, atol=1e-12):
        raise RuntimeError("internal error: the example path was not sampled again")
    path = PathPdfs(sd, ex["pos"], ex["seg"], ex["light"])
    ref_conn, ref_merge = reference_vcm_weights(sd, ex["pos"], ex["seg"], ex["light"], heuristic,
                                                float(beta), radius=float(radius))
    merges = merging_techniques(k)
    ell = np.array([merge_support_length(sd, int(ex["seg"][t.vertex]), ex["pos"][t.vertex], radius)
                    for t in merges])
    return dict(radius=float(radius), n_light=int(sd.cam_pixels), weights=all_conn[i, s].copy(),
                merge_weights=all_merge[i, s, 1:k].copy(), reference_weights=ref_conn,
                reference_merge_weights=ref_merge,
                merge_can_sample=np.array([t.can_sample(path.delta, path.point_light, path.pinhole)
                                           for t in merges], dtype=bool),
                merge_why_not=[t.why_not(path.delta, path.point_light, path.pinhole) for t in merges],
                merge_length=ell, eta=ell * sd.cam_pixels)


def specular_example(scene: Scene, length: int, radius: float, seed: int = 1, mis: str = "balance",
                     beta: float = 2.0, compiled=None, pairs: int = 48) -> tuple | None:
    """A path of ``length`` edges with specular and smooth inner vertices, under VCM: the
    example that shows the non-specular rule (no merging at a mirror or a dielectric).

    Samples sub-path pairs through every other pixel (``sample_vcm_paths``, stream
    ``seed``), keeps the paths with at least one specular and one smooth inner vertex
    and returns the one that reads best in a diagram (:func:`readability`) as
    (ex, vcm): ``ex`` as :func:`example_path` gives it (``can_sample``, ``why_not``
    from the technique model, ``weights`` the kernels' VCM weights of the connections),
    ``vcm`` as :func:`vcm_path_numbers`; None if the scene has no such path.
    """
    from ..integrators.bpt import heuristic_code
    from ..kernels.diagnostics import sample_vcm_paths
    from ..reference.mis import PathPdfs, merge_support_length
    from ..technique import techniques_of_length

    from ..kernels.bsdf import is_delta

    heuristic = heuristic_code(mis, beta)
    sd = compiled if compiled is not None else compile_scene(scene)
    k = length
    specular = np.array([is_delta(sd, m) for m in sd.seg_mat], dtype=bool)
    if not specular.any() or specular.all():
        return None
    best, best_clear = None, -np.inf
    for px in range(0, sd.cam_pixels, 2):
        pos, seg, value, light, _, _, all_conn, all_merge, _ = sample_vcm_paths(
            sd, k, px, seed, pairs, heuristic, float(beta), float(radius), True,
            np.ones(k + 2, dtype=np.bool_))
        for i, s in zip(*np.nonzero(value)):
            if np.any(seg[i, s, 1:k] < 0):
                continue
            inner = specular[seg[i, s, 1:k]]
            if inner.all() or not inner.any():
                continue
            clear = readability(pos[i, s])
            if clear > best_clear:
                best_clear = clear
                best = (pos[i, s].copy(), seg[i, s].copy(), int(light[i, s]), int(px), int(i),
                        int(s), all_conn[i, s].copy(), all_merge[i, s, 1:k].copy())
    if best is None:
        return None
    pos, seg, light, px, i, s, w_conn, w_merge = best
    path = PathPdfs(sd, pos, seg, light)
    conn, merges = techniques_of_length(k), merging_techniques(k)
    flags = (path.delta, path.point_light, path.pinhole)
    ex = dict(k=k, pos=path.pos, seg=path.seg, light=path.light, weights=w_conn,
              can_sample=np.array([t.can_sample(*flags) for t in conn], dtype=bool),
              why_not=[t.why_not(*flags) for t in conn], delta=path.delta, sampled_by=s,
              sampled_at=(px, i), readability=best_clear)
    ell = np.array([merge_support_length(sd, int(path.seg[t.vertex]), path.pos[t.vertex], radius)
                    for t in merges])
    vcm = dict(radius=float(radius), n_light=int(sd.cam_pixels), weights=w_conn,
               merge_weights=w_merge,
               merge_can_sample=np.array([t.can_sample(*flags) for t in merges], dtype=bool),
               merge_why_not=[t.why_not(*flags) for t in merges], merge_length=ell,
               eta=ell * sd.cam_pixels)
    return ex, vcm


# --- the MIS figure's two paths and the shrinking edge --------------------------------

def _point_on_segment(sd, p, tol):
    """Indices of the segments that pass within ``tol`` of p."""
    a, b = sd.seg_a, sd.seg_b
    e = b - a
    t = np.clip(((p - a) * e).sum(axis=1) / (e * e).sum(axis=1), 0.0, 1.0)
    d = np.hypot(*(a + t[:, None] * e - p).T)
    return np.nonzero(d < tol)[0]


def _corners(sd):
    """Corners between two non-delta surfaces.

    Yields (P, i, u_i, j, u_j): the corner point, and for each of the two segments
    its index and the unit direction along it away from P.  Covers joints of a
    polyline and T-junctions (a box standing on a floor).
    """
    from ..kernels.bsdf import is_delta

    ok = [not is_delta(sd, sd.seg_mat[i]) for i in range(len(sd.seg_a))]
    tol = 1e-9 * max(sd.scene_size, 1e-300)
    found = set()
    for j in range(len(sd.seg_a)):
        if not ok[j]:
            continue
        for P, Q in ((sd.seg_a[j], sd.seg_b[j]), (sd.seg_b[j], sd.seg_a[j])):
            uj, _ = direction_and_distance(P, Q)
            for i in _point_on_segment(sd, P, tol):
                if i == j or not ok[i]:
                    continue
                for end in (sd.seg_a[i], sd.seg_b[i]):
                    if math.hypot(*(end - P)) <= 1e3 * tol:
                        continue
                    ui, _ = direction_and_distance(P, end)
                    if abs(ui[0] * uj[1] - ui[1] * uj[0]) < 0.3:      # (nearly) straight on
                        continue
                    key = (tuple(np.round(P, 9)), tuple(sorted([(int(i), tuple(np.round(ui, 6))),
                                                               (int(j), tuple(np.round(uj, 6)))])))
                    if key in found:
                        continue
                    found.add(key)
                    yield np.array(P, float), int(i), ui, int(j), uj


def _corner_path(sd, P, i1, u1, i2, u2, d, light, x0):
    pos = np.array([x0, P + d * u1, P + d * u2, sd.cam_pos], float)
    seg = np.array([-1, i1, i2, -1])
    return pos, seg


def _light_points(sd):
    """(light, point) pairs to start the constructed paths from: each point light, and
    five points on each segment light, its centre first."""
    from ..kernels.scenedata import POINT_LIGHT
    out = []
    for l in range(len(sd.light_type)):
        if sd.light_type[l] == POINT_LIGHT:
            out.append((l, np.array(sd.light_pos[l], float)))
        else:
            s = sd.light_seg[l]
            for u in (0.5, 0.3, 0.7, 0.1, 0.9):
                out.append((l, (1 - u) * sd.seg_a[s] + u * sd.seg_b[s]))
    return out


def mis_weights_data(scene: Scene, seed: int = 3, mis: str = "balance", beta: float = 2.0,
                     compiled=None, sweep_points: int = 48) -> dict:
    """The numbers of ``mis_weights.png``: a long and a short connection edge.

    Paths have length 3 (x_0 on a light, x_1, x_2, x_3 at the camera); the
    connection technique is s = 2, t = 2, whose edge is x_1 x_2.

    * ``long``: among sampled paths of technique s = 2 whose connection is longer
      than a fifth of the scene's size (or in the longest quarter), the one with
      the largest weight w_2 (discounted for paths that would read badly in a
      diagram, see :func:`readability`);
    * ``short``: a path constructed in a corner of the scene, x_1 and x_2 a short
      distance d from the corner point on its two faces (x_0 a point on a light,
      its centre if it can, x_3 the camera), with ‖x_1 − x_2‖ about 1 % of the
      scene's size; of all corners, the one whose path stays valid (lit, seen,
      unblocked) for the longest run of d;
      Without such a corner, the sampled path with the shortest connection;
    * ``sweep``: the corner path for d from the largest valid value down to
      10⁻⁴ of the scene size (None without a corner): arrays ``r`` (connection length), ``weight``
      (w_2), ``unweighted`` (f/p_2) and ``weighted`` (w_2 f/p_2).

    Each path entry is :func:`path_numbers` plus ``r``, the connection length.
    Either may be None if the scene has no such path.
    """
    from ..integrators.bpt import heuristic_code

    heuristic = heuristic_code(mis, beta)
    sd = compiled if compiled is not None else compile_scene(scene)
    lo, hi = scene.bounds()
    diag = float(np.hypot(*(hi - lo)))
    sampled = _sampled_connections(sd, seed, heuristic, beta)
    long = _long_connection(sd, sampled, diag, heuristic, beta)
    target = 0.01 * diag
    corner = _best_corner(sd, diag, target)
    short, sweep = None, None
    if corner is not None:
        short, sweep = _corner_sweep(sd, *corner, diag, target, sweep_points, heuristic, beta)
    elif sampled:
        short = _shortest_connection(sd, sampled, long, heuristic, beta)
    return dict(long=long, short=short, sweep=sweep, s=MIS_TECHNIQUE, k=MIS_LENGTH, mis=mis,
                beta=float(beta))


def mis_weights_vcm_data(scene: Scene, radius: float, seed: int = 3, mis: str = "balance",
                         beta: float = 2.0, compiled=None, sweep_points: int = 48) -> dict:
    """The numbers of ``mis_weights_vcm.png``: the paths of :func:`mis_weights_data` (the long
    and the short connection edge, and the family of corner paths as the edge shrinks), each
    weighed under VCM with radius ``radius`` (N_L = P): every connection s and every merge
    at x_i in one MIS.

    ``long``, ``short``: the BPT entry plus ``vcm_weights`` [k+2] and ``vcm_merge_weights``
    [k−1] from the definitions (:func:`~flatland.reference.mis.reference_vcm_weights`); the
    long path, which was sampled, also ``kernel_weights``, ``kernel_merge_weights`` from the
    kernels (``sample_vcm_paths`` on the sub-path pair that built it).  ``sweep`` adds
    ``vcm_weights`` [n, k+2] and ``vcm_merge_weights`` [n, k−1] along the family, and
    ``vcm_weighted`` = w_2 f / p_2 under VCM.  ``bpt``: :func:`mis_weights_data`'s dict.
    """
    from ..integrators.bpt import heuristic_code
    from ..kernels.diagnostics import sample_vcm_paths
    from ..reference.mis import reference_vcm_weights

    heuristic = heuristic_code(mis, beta)
    sd = compiled if compiled is not None else compile_scene(scene)
    base = mis_weights_data(scene, seed=seed, mis=mis, beta=beta, compiled=sd,
                            sweep_points=sweep_points)
    k, s2 = base["k"], base["s"]

    def vcm(pos, seg, light):
        return reference_vcm_weights(sd, pos, seg, light, heuristic, float(beta), radius=radius)

    out = dict(bpt=base, radius=float(radius), n_light=int(sd.cam_pixels), s=s2, k=k, mis=mis,
               beta=float(beta))
    for key in ("long", "short"):
        nums = base[key]
        if nums is None:
            out[key] = None
            continue
        c, m = vcm(nums["pos"], nums["seg"], nums["light"])
        out[key] = dict(nums, vcm_weights=c, vcm_merge_weights=m)
    if out["long"] is not None and "sampled_at" in out["long"]:
        px, i = out["long"]["sampled_at"]
        pos, _, value, _, _, _, all_conn, all_merge, _ = sample_vcm_paths(
            sd, k, px, seed, 48, heuristic, float(beta), float(radius), True,
            np.ones(k + 2, dtype=np.bool_))
        if value[i, s2] == 0 or not np.allclose(pos[i, s2], out["long"]["pos"], rtol=0, atol=1e-12):
            raise RuntimeError("internal error: the long connection was not sampled again")
        out["long"]["kernel_weights"] = all_conn[i, s2].copy()
        out["long"]["kernel_merge_weights"] = all_merge[i, s2, 1:k].copy()
    sw = base["sweep"]
    if sw is not None:
        rows = [vcm(pos, seg, sw["light"]) for pos, seg in zip(sw["pos"], sw["seg"])]
        c = np.array([r[0] for r in rows])
        m = np.array([r[1] for r in rows])
        out["sweep"] = dict(sw, vcm_weights=c, vcm_merge_weights=m,
                            vcm_weighted=c[:, s2] * sw["unweighted"])
    else:
        out["sweep"] = None
    # the short path as the radius grows: where merging takes over
    if out["short"] is not None:
        nums = out["short"]
        radii = np.geomspace(1e-4, 0.3, 40) * float(sd.scene_size)
        rows = [reference_vcm_weights(sd, nums["pos"], nums["seg"], nums["light"], heuristic,
                                      float(beta), radius=float(r)) for r in radii]
        out["radius_sweep"] = dict(radius=radii, vcm_weights=np.array([c for c, _ in rows]),
                                   vcm_merge_weights=np.array([m for _, m in rows]))
    else:
        out["radius_sweep"] = None
    return out


def _sampled_connections(sd, seed: int, heuristic: int, beta: float) -> list:
    """[(r, pos, seg, light)]: paths of length MIS_LENGTH that the connection technique
    MIS_TECHNIQUE sampled through every other pixel, r the length of their connection."""
    from ..kernels.diagnostics import sample_technique_paths

    k, s2 = MIS_LENGTH, MIS_TECHNIQUE
    sampled = []
    P = sd.cam_pixels
    for px in (range(1, P, 2) if P > 2 else range(P)):
        pos, seg, val, _, light, _, _ = sample_technique_paths(sd, k, px, seed, 48, heuristic,
                                                               float(beta))
        for i in np.nonzero(val[:, s2])[0]:
            r = float(np.hypot(*(pos[i, s2, s2] - pos[i, s2, s2 - 1])))
            sampled.append((r, pos[i, s2], seg[i, s2], light[i, s2], (int(px), int(i))))
    return sampled


def _long_connection(sd, sampled, diag: float, heuristic: int, beta: float) -> dict | None:
    """The high-weight example: a long sampled connection (see :func:`mis_weights_data`)."""
    s2 = MIS_TECHNIQUE
    long = None
    corners = np.vstack([sd.seg_a, sd.seg_b])
    if sampled:
        rs = np.array([r for r, *_ in sampled])
        cut = min(0.2 * diag, float(np.quantile(rs, 0.75)))
        pool = [dict(path_numbers(sd, pos, seg, light, heuristic, beta), r=r, sampled_at=where)
                for r, pos, seg, light, where in sampled if r >= cut]
        # a connection along one flat segment has G = 0 up to rounding: not an example
        floor = 1e-6 * float(np.median([c["f"] for c in pool])) if pool else 0.0
        best = -1.0
        for c in pool:
            score = c["weights"][s2] * min(1.0, readability(c["pos"], corners) / (0.05 * diag))
            if c["f"] > floor and score > best:
                best, long = score, c
    return long


def _best_corner(sd, diag: float, target: float):
    """(args, extent): the corner path whose run of valid distances d from the corner is
    longest, args = (corner point, a, u_a, b, u_b, light, x_0) for :func:`_corner_path`;
    None if no corner gives a path that carries light both at 10⁻⁴ diag and at ``target``."""
    d_grid = np.geomspace(1e-4 * diag, 0.5 * diag, 160)       # small to large

    def valid(Pc, a, ua, b, ub, light, x0, d):
        pos, seg = _corner_path(sd, Pc, a, ua, b, ub, d, light, x0)
        if not (_on(sd, a, pos[1]) and _on(sd, b, pos[2])):
            return False
        return measurement_contribution(sd, pos, seg, light)[0] > 0

    best_corner, best_extent = None, 0.0
    for Pc, i, ui, j, uj in _corners(sd):
        for (a, ua, b, ub) in ((i, ui, j, uj), (j, uj, i, ui)):
            for light, x0 in _light_points(sd):
                args = (Pc, a, ua, b, ub, light, x0)
                if not (valid(*args, d_grid[0]) and valid(*args, target)):
                    continue
                # the run of valid d from the smallest up
                n = 1
                while n < len(d_grid) and valid(*args, d_grid[n]):
                    n += 1
                extent = float(d_grid[n - 1])
                if extent > best_extent * 1.0001:
                    best_extent, best_corner = extent, args
    return None if best_corner is None else (best_corner, best_extent)


def _corner_sweep(sd, corner, extent: float, diag: float, target: float, sweep_points: int,
                  heuristic: int, beta: float):
    """(short, sweep): the corner path with ‖x_1 − x_2‖ ≈ ``target``, and the corner path's
    numbers as d shrinks from ``extent`` to 10⁻⁴ diag (see :func:`mis_weights_data`)."""
    s2 = MIS_TECHNIQUE
    Pc, a, ua, b, ub, light, x0 = corner
    cos_ab = float(ua @ ub)
    chord = math.sqrt(max(2 - 2 * cos_ab, 1e-12))          # ‖x_1 − x_2‖ = d · chord
    ds = np.geomspace(extent, 1e-4 * diag, sweep_points)
    rows, paths = [], []
    for d in ds:
        pos, seg = _corner_path(sd, Pc, a, ua, b, ub, d, light, x0)
        nums = path_numbers(sd, pos, seg, light, heuristic, beta)
        rows.append((d * chord, nums["weights"][s2], nums["unweighted"][s2],
                     nums["weighted"][s2]))
        paths.append((pos, seg))
    rows = np.array(rows)
    sweep = dict(r=rows[:, 0], weight=rows[:, 1], unweighted=rows[:, 2], weighted=rows[:, 3],
                 corner=Pc, pos=np.array([q for q, _ in paths]), seg=np.array([q for _, q in paths]),
                 light=int(light))
    d = min(target / chord, extent)
    pos, seg = _corner_path(sd, Pc, a, ua, b, ub, d, light, x0)
    short = dict(path_numbers(sd, pos, seg, light, heuristic, beta), r=d * chord, corner=Pc)
    return short, sweep


def _shortest_connection(sd, sampled, long, heuristic: int, beta: float) -> dict | None:
    """No lit corner in view: the shortest connection that was sampled (and carries light)."""
    floor = 1e-6 * long["f"] if long is not None else 0.0
    for r, pos, seg, light, _ in sorted(sampled, key=lambda row: row[0]):
        nums = path_numbers(sd, pos, seg, light, heuristic, beta)
        if nums["f"] > floor:
            return dict(nums, r=r, corner=None)
    return None


def _on(sd, i, p):
    a, b = sd.seg_a[i], sd.seg_b[i]
    e = b - a
    t = float(((p - a) * e).sum() / (e * e).sum())
    return 0.0 < t < 1.0


# =====================================================================================
# words
# =====================================================================================

def not_importance_sampled(s: int, k: int) -> str:
    """The factors of f_j that technique s leaves to chance (the connection's, or Le / W_e)."""
    t = k + 1 - s
    if s == 0:
        return f"Le({vertex_name(0)}→{vertex_name(1)}), the light is found by chance"
    if t == 0:
        return f"Wₑ({vertex_name(k - 1)}→{vertex_name(k)}), the lens is found by chance"
    left = f"Le({vertex_name(0)})" if s == 1 else f"fₛ({vertex_name(s - 1)})"
    right = "Wₑ" if t == 1 else f"fₛ({vertex_name(s)})"
    return f"{left} · G({vertex_name(s - 1)}↔{vertex_name(s)}) · {right}"


def heuristic_name(mis: str, beta: float) -> str:
    name = HEURISTIC_NAMES.get(mis, mis)
    return f"{name} (β = {beta:g})" if mis == "power" else name


# =====================================================================================
# drawing helpers
# =====================================================================================

def _paragraph(draw, xy, text, f, width, fill=INK, spacing=1.3) -> int:
    """Wrapped text; returns the y below it (this module's line spacing)."""
    return paragraph(draw, xy, text, f, width, fill, spacing)


def _title(draw, W, title, subtitle_lines, y=18, width=None):
    f_title, f_sub = font(30, bold=True), font(17)
    draw.text((32, y), title, font=f_title, fill=INK)
    y += 46
    for line in subtitle_lines:
        y = _paragraph(draw, (32, y), line, f_sub, (width or W) - 64, fill=(70, 70, 70))
    return y


# =====================================================================================
# (a) the table of techniques
# =====================================================================================

@dataclass(frozen=True)
class _TableLayout:
    """Where the technique table's parts go (figure pixels)."""

    S: int              # columns: techniques s = 0 … K+1
    cell_w: int
    gap: int
    sep: int            # the gap before the combined column
    x_cells: int        # left edge of column s = 0
    x_comb: int         # left edge of the combined column
    strip_h: int
    weight_h: int
    head_h: int
    row_h: int
    y_head: int         # the column heads
    y_rows: int         # the first row

    def x(self, s: int) -> int:
        return self.x_cells + s * (self.cell_w + self.gap)


def _is_vcm(rows) -> bool:
    """Whether the rows come from a VCM render (they carry merging techniques)."""
    return getattr(rows[0], "merge_unweighted", None) is not None


def technique_table(bpt, scene: Scene, white: float | None = None,
                    width: int = 1900) -> Image.Image:
    """Veach's layout: rows k, columns s; unweighted strip over weight strip per cell.

    From a VCM render (:func:`~flatland.integrators.vcm.render_vcm_lengths`) every row k
    has a merging row under it: merging at x_i (i = 1 … k−1), its cell between the
    columns s = i and s = i + 1 (its path pdf is η p→(x_i) p_i = η p←(x_i) p_{i+1}).
    """
    rows = bpt.lengths
    K = max(r.length for r in rows)
    kmin = min(r.length for r in rows)
    vcm = _is_vcm(rows)
    S = K + 2
    P = len(rows[0].image)
    label_w, gap, sep = 130, 16, 34
    cell_w = max(96, int((width - 64 - label_w - S * gap - sep) / (S + 1)))
    if 2 * P <= cell_w < 2 * P + 24:
        cell_w = 2 * P                       # whole pixels where it costs little
    strip_h, weight_h, head_h, foot_h = 54, 22, 24, 40
    row_h = head_h + strip_h + 4 + weight_h + foot_h
    images = [r.unweighted[i] for r in rows for i in range(len(r.s)) if r.can_sample[i]]
    images += [r.image for r in rows]
    if vcm:
        images += [r.merge_unweighted[q] for r in rows for q in range(len(r.merge_vertex))
                   if r.merge_can_sample[q]]
    white = white or auto_white(images)
    white = white if white > 0 else 1.0
    x_cells = 32 + label_w
    x_comb = x_cells + S * (cell_w + gap) + sep - gap
    W = x_comb + cell_w + 32
    f_sub = font(17)
    r0 = rows[0]
    sub = (f"Each cell is one technique (s light-sub-path vertices, t = k + 1 − s camera-sub-path "
           f"vertices) rendering the length-k light on its own: its unweighted image (upper strip) "
           f"and its MIS weight per pixel ({heuristic_name(r0.mis, r0.beta)}, lower strip). Each "
           f"technique is an unbiased estimate of the paths it can sample: every path of the row "
           f"when all surfaces are diffuse or glossy, but a connection cannot touch a mirror or "
           f"glass, so there it misses whole path classes (named under its cell, with their share "
           f"of the row) and its row is darker. Each is good at different paths, and MIS keeps "
           f"from each what it samples best. The weighted techniques add up to the bidirectional "
           f"estimate on the right. A length-k path has k + 2 techniques.")
    if vcm:
        eta = 2 * r0.radius * P
        sub = (f"Vertex connection and merging: each length k has its k + 2 connection techniques "
               f"(upper row: s light-sub-path vertices, t = k + 1 − s camera-sub-path vertices, "
               f"joined by an edge) and, under them, its k − 1 merging techniques: merging at xᵢ "
               f"takes x₀ … xᵢ from a light sub-path and xᵢ … xₖ from a camera sub-path and accepts "
               f"the light's yᵢ where it lands within r = {r0.radius:g} of the camera's xᵢ along "
               f"the surface, dividing by the kernel's length 2r and by the N_L = {P} light "
               f"sub-paths of an iteration (a merge sits between the connections s = i and "
               f"s = i + 1: its path pdf is η p→(xᵢ) pᵢ with η = 2r N_L = {eta:.3g}). Each cell: "
               f"the technique's own image (upper strip; a merge's is biased by its blur over 2r) "
               f"and its MIS weight per pixel ({heuristic_name(r0.mis, r0.beta)}, one MIS over "
               f"all 2k + 1 techniques, lower strip). The weighted techniques of both rows add "
               f"up to the VCM estimate on the right. No merging at a specular vertex.")
    y_head = 18 + 46 + len(wrap_text(sub, f_sub, W - 64)) * round(17 * 1.3) + 22
    y_rows = y_head + 36
    n_merge_rows = sum(1 for r in rows if r.length >= 2) if vcm else 0
    H = y_rows + (len(rows) + n_merge_rows) * row_h + (head_h + strip_h + 30) + 96 + (34 if vcm else 0)
    lay = _TableLayout(S=S, cell_w=cell_w, gap=gap, sep=sep, x_cells=x_cells, x_comb=x_comb,
                       strip_h=strip_h, weight_h=weight_h, head_h=head_h, row_h=row_h,
                       y_head=y_head, y_rows=y_rows)
    img = Image.new("RGB", (W, H), BACKGROUND)
    draw = ImageDraw.Draw(img)
    title = (f"Vertex connection and merging, path lengths k = {kmin} … {K}: {scene.name}, "
             f"r = {r0.radius:g}" if vcm else
             f"Bidirectional techniques, path lengths k = {kmin} … {K}: {scene.name}")
    _title(draw, W, title, [sub])
    _table_heads(draw, lay, len(rows) + n_merge_rows)
    y = lay.y_rows
    for r in rows:
        _table_row(img, draw, lay, y, r, scene, white)
        y += row_h
        if vcm and r.length >= 2:
            _table_merge_row(img, draw, lay, y, r, white)
            y += row_h
    ys = _table_total(img, draw, lay, y, bpt, white, kmin, K)
    _table_legend(img, draw, ys + strip_h + 34, white, P, r0)
    return img


def _table_heads(draw, lay: _TableLayout, n_rows: int):
    """The column heads s = 0 … K+1 and "combined", and the line before the combined column."""
    f_head = font(20, bold=True)
    for s in range(lay.S):
        draw.text((lay.x(s) + lay.cell_w / 2, lay.y_head), f"s = {s}", font=f_head, fill=INK,
                  anchor="mt")
    draw.text((lay.x_comb + lay.cell_w / 2, lay.y_head), "combined (MIS)", font=f_head, fill=INK,
              anchor="mt")
    xsep = lay.x_comb - lay.sep / 2
    draw.line([(xsep, lay.y_head), (xsep, lay.y_rows + n_rows * lay.row_h + lay.head_h + lay.strip_h)],
              fill=(205, 205, 200), width=1)


def _table_row(img, draw, lay: _TableLayout, y: int, r, scene: Scene, white: float):
    """Row k: every technique's unweighted strip over its weight strip, then the combined one."""
    f_small, f_label, f_tiny = font(15), font(22, bold=True), font(14)
    k = r.length
    ys = y + lay.head_h
    yw = ys + lay.strip_h + 4
    cell_w, strip_h, weight_h = lay.cell_w, lay.strip_h, lay.weight_h
    draw.text((32, ys + strip_h / 2 - 2), f"k = {k}", font=f_label, fill=INK, anchor="lm")
    draw.text((32, ys + strip_h / 2 + 24), f"{k + 2} techniques", font=f_tiny, fill=MUTED,
              anchor="lm")
    total = float(r.image.sum())
    weights = r.weights
    for i, s in enumerate(r.s):
        x = lay.x(int(s))
        draw.text((x, y + 2), _fit(f"t = {int(r.t[i])} · {Technique(k, int(s)).name}", f_small,
                                   cell_w), font=f_small, fill=INK)
        if not r.can_sample[i]:
            hatch_box(img, (x, ys, x + cell_w, yw + weight_h), "cannot sample", f_tiny)
            draw.rectangle((x, ys, x + cell_w, yw + weight_h), outline=(180, 180, 176))
            _paragraph(draw, (x, yw + weight_h + 3), r.why_not[i],
                       f_tiny, cell_w, fill=MUTED, spacing=1.15)
            continue
        img.paste(strip_image(r.unweighted[i], cell_w, strip_h, white), (x, ys))
        img.paste(weight_strip(weights[i], r.unweighted[i] != 0, cell_w, weight_h), (x, yw))
        draw.rectangle((x, ys, x + cell_w, ys + strip_h), outline=(180, 180, 176))
        draw.rectangle((x, yw, x + cell_w, yw + weight_h), outline=(180, 180, 176))
        if total > 0:
            note = f"carries {100 * float(r.weighted[i].sum()) / total:.0f} % of the row"
        else:
            note = "no light of this length"
        draw.text((x, yw + weight_h + 3), _fit(note, f_tiny, cell_w), font=f_tiny, fill=MUTED)
        missed = [] if r.classes is None else [m for m in r.classes.cannot_sample(int(s)) if m[2] > 0]
        if missed:
            names = ", ".join(m[0] for m in missed[:2]) + (" …" if len(missed) > 2 else "")
            note = f"misses {percent(sum(m[2] for m in missed))}: {names}"
            draw.text((x, yw + weight_h + 20), _fit(note, f_tiny, cell_w), font=f_tiny,
                      fill=MISSED)
    x_comb = lay.x_comb
    draw.text((x_comb, y + 2), "Σ w · (every technique)" if _is_vcm([r]) else "Σₛ wₛ · (technique s)",
              font=f_small, fill=INK)
    img.paste(strip_image(r.image, cell_w, strip_h, white), (x_comb, ys))
    draw.rectangle((x_comb, ys, x_comb + cell_w, ys + strip_h), outline=(110, 110, 106))
    note = (f"black: no light reaches the camera along {k} edge{'s' if k > 1 else ''}"
            if total == 0 else f"mean {r.image.mean():.3g} W·m⁻¹·rad⁻¹")
    _paragraph(draw, (x_comb, ys + strip_h + 5), note, f_tiny, cell_w, fill=MUTED, spacing=1.15)


def _table_merge_row(img, draw, lay: _TableLayout, y: int, r, white: float):
    """Row k's merging techniques: merging at x_i between the columns s = i and s = i + 1,
    its unweighted strip over its weight strip; the sum of the weighted merges on the right."""
    f_small, f_label, f_tiny = font(15), font(19, bold=True), font(14)
    k = r.length
    ys = y + lay.head_h
    yw = ys + lay.strip_h + 4
    cell_w, strip_h, weight_h = lay.cell_w, lay.strip_h, lay.weight_h
    draw.rectangle((24, y - 4, lay.x_comb - lay.sep // 2 - 8, y + lay.row_h - 12), fill=MERGE_TINT)
    draw.text((32, ys + strip_h / 2 - 2), "merging", font=f_label, fill=INK, anchor="lm")
    draw.text((32, ys + strip_h / 2 + 22), f"k = {k}: {k - 1} technique{'s' if k > 2 else ''}",
              font=f_tiny, fill=MUTED, anchor="lm")
    total = float(r.image.sum())
    weights = r.merge_weights
    for q, i in enumerate(r.merge_vertex):
        tq = Technique.merge(k, int(i))
        x = lay.x(int(i)) + (cell_w + lay.gap) // 2
        draw.text((x, y + 2), _fit(f"{tq.label} · t = {tq.t}", f_small, cell_w), font=f_small,
                  fill=INK)
        if not r.merge_can_sample[q]:
            hatch_box(img, (x, ys, x + cell_w, yw + weight_h), "cannot sample", f_tiny)
            draw.rectangle((x, ys, x + cell_w, yw + weight_h), outline=(180, 180, 176))
            _paragraph(draw, (x, yw + weight_h + 3), r.merge_why_not[q], f_tiny, cell_w,
                       fill=MUTED, spacing=1.15)
            continue
        img.paste(strip_image(r.merge_unweighted[q], cell_w, strip_h, white), (x, ys))
        img.paste(weight_strip(weights[q], r.merge_unweighted[q] != 0, cell_w, weight_h), (x, yw))
        draw.rectangle((x, ys, x + cell_w, ys + strip_h), outline=(180, 180, 176))
        draw.rectangle((x, yw, x + cell_w, yw + weight_h), outline=(180, 180, 176))
        note = (f"carries {100 * float(r.merge_weighted[q].sum()) / total:.0f} % of the row"
                if total > 0 else "no light of this length")
        draw.text((x, yw + weight_h + 3), _fit(note, f_tiny, cell_w), font=f_tiny, fill=MUTED)
    x_comb = lay.x_comb
    merged = r.merge_weighted.sum(axis=0)
    draw.text((x_comb, y + 2), _fit("Σᵢ w · (merge at xᵢ)", f_small, cell_w), font=f_small, fill=INK)
    img.paste(strip_image(merged, cell_w, strip_h, white), (x_comb, ys))
    draw.rectangle((x_comb, ys, x_comb + cell_w, ys + strip_h), outline=(180, 180, 176))
    note = (f"merging's part of the row: {100 * float(merged.sum()) / total:.0f} %"
            if total > 0 else "no light of this length")
    _paragraph(draw, (x_comb, ys + strip_h + 5), note, f_tiny, cell_w, fill=MUTED, spacing=1.15)


def _table_total(img, draw, lay: _TableLayout, y: int, bpt, white: float, kmin: int, K: int) -> int:
    """The sum over lengths, the image BPT renders, under the combined column; returns its top."""
    ys = y + lay.head_h
    x_comb, cell_w, strip_h = lay.x_comb, lay.cell_w, lay.strip_h
    xsep = x_comb - lay.sep / 2
    what = "VCM" if _is_vcm(bpt.lengths) else "BPT"
    draw.text((xsep - lay.sep / 2, ys + strip_h / 2), f"the {what} image, all lengths k = {kmin} … {K}:",
              font=font(22, bold=True), fill=INK, anchor="rm")
    draw.text((x_comb, y + 2), "Σₖ (combined of each row)", font=font(15), fill=INK)
    img.paste(strip_image(bpt.image, cell_w, strip_h, white), (x_comb, ys))
    draw.rectangle((x_comb, ys, x_comb + cell_w, ys + strip_h), outline=(110, 110, 106))
    return ys


def _table_legend(img, draw, yl: int, white: float, P: int, r0):
    """The exposure, the weight scale and the two kinds of empty cell."""
    f_leg = font(16)
    grey = (70, 70, 70)
    draw.text((32, yl), f"Upper strips: radiance, one exposure for the whole table (white = "
              f"{white:.3g} W·m⁻¹·rad⁻¹, sRGB); one column per camera pixel ({P} pixels).  "
              + ("" if _is_vcm([r0]) else f"{r0.spp} samples per pixel, seed {r0.seed}."),
              font=f_leg, fill=grey)
    yl += 34
    if _is_vcm([r0]):
        draw.text((32, yl), f"{r0.spp} iterations, seed {r0.seed}: in each, every pixel traces one "
                  f"camera and one light sub-path, and every camera vertex is merged with the "
                  f"vertices of all {P} light sub-paths within r = {r0.radius:g}.", font=f_leg,
                  fill=grey)
        yl += 34
    label = "Lower strips: MIS weight"
    draw.text((32, yl + 10), label, font=f_leg, fill=grey, anchor="lm")
    xb = 32 + f_leg.getlength(label) + 14
    draw.text((xb, yl + 10), "0", font=f_leg, fill=INK, anchor="lm")
    xb += 16
    img.paste(colorbar(300, 20), (int(xb), yl))
    draw.rectangle((xb, yl, xb + 300, yl + 20), outline=(180, 180, 176))
    draw.text((xb + 308, yl + 10), "1", font=f_leg, fill=INK, anchor="lm")
    xb += 350
    for swatch, text in ((NO_CONTRIBUTION, "the technique found no path through this pixel"),
                         (None, "the technique cannot sample any path of this scene")):
        if swatch is None:
            hatch_box(img, (int(xb), yl, int(xb) + 40, yl + 20))
        else:
            draw.rectangle((xb, yl, xb + 40, yl + 20), fill=swatch)
        draw.rectangle((xb, yl, xb + 40, yl + 20), outline=(180, 180, 176))
        draw.text((xb + 50, yl + 10), text, font=f_leg, fill=grey, anchor="lm")
        xb += 50 + f_leg.getlength(text) + 36


def _fit(text, f, width):
    if f.getlength(text) <= width:
        return text
    while text and f.getlength(text + "…") > width:
        text = text[:-1]
    return text + "…"


# =====================================================================================
# (b) all the techniques of one path
# =====================================================================================

def all_techniques_figure(scene: Scene, ex: dict, mis: str, beta: float, vcm: dict | None = None,
                          compiled=None, title: str | None = None,
                          note: str | None = None) -> Image.Image:
    """One path drawn once per technique, with its MIS weight.

    ``vcm`` (from :func:`vcm_path_numbers` or :func:`specular_example`): the VCM version,
    the k − 1 merging techniques in panels of their own under the connections, every
    weight a VCM weight (one MIS over all 2k + 1); ``compiled`` is then the scene's
    SceneData.  ``title`` replaces the title, ``note`` is added to the subtitle."""
    k = ex["k"]
    S = k + 2
    cols = 3 if S <= 6 else 4
    nrows = math.ceil(S / cols)
    pw, ph = 520, 410
    gx, head, foot = 26, 64, 92
    W = 32 * 2 + cols * pw + (cols - 1) * gx
    sub = [f"One path x₀ … x{dr.subscript('', k)} of length {k}, drawn once for each technique s = 0 … {k + 1}: "
           f"s vertices come from a light sub-path (orange), t = {k + 1} − s from a camera sub-path "
           f"(blue), and the dashed connection edge joins them. Every technique importance samples "
           f"some factors of f(x̄) and leaves others to chance; no single technique importance samples "
           f"all the terms. MIS weighs each by how likely it was to build this path "
           f"({heuristic_name(mis, beta)}); the weights sum to 1."]
    weights = ex["weights"]
    m_rows, m_head = 0, 0
    if vcm is not None:
        r, P = vcm["radius"], vcm["n_light"]
        sub = [f"One path x₀ … x{dr.subscript('', k)} of length {k}, drawn once for each of its "
               f"{2 * k + 1} techniques. The k + 2 = {k + 2} connections (s = 0 … {k + 1}): s vertices from a light "
               f"sub-path (orange), t = {k + 1} − s from a camera sub-path (blue), joined by the dashed "
               f"connection edge. The k − 1 = {k - 1} merges (merging at xᵢ, i = 1 … {k - 1}): the light "
               f"sub-path x₀ … xᵢ₋₁ → yᵢ and the camera sub-path x{dr.subscript('', k)} … xᵢ make no "
               f"edge; the light's vertex yᵢ counts where it lands within r = {r:g} of xᵢ along the "
               f"surface (the pink stroke, of length 2r: the 1D kernel, magnified in the inset), "
               f"one chance in about 1 / (2r · p→(xᵢ)), tried with all N_L = {P} light sub-paths. "
               f"One MIS over all {2 * k + 1} ({heuristic_name(mis, beta)}, the merges with "
               f"η = 2r · N_L = {2 * r * P:.3g}); the weights sum to 1."]
        weights = vcm["weights"]
        m_rows = math.ceil((k - 1) / cols)
        m_head = 48
    if note:
        sub = [sub[0] + " " + note]
    y0 = 18 + 46 + len(wrap_text(sub[0], font(17), W - 64)) * round(17 * 1.3) + 46
    row_step = head + ph + foot + 18
    H = y0 + nrows * row_step + 10 + (m_head + m_rows * row_step if m_rows else 0)
    img = Image.new("RGB", (W, H), BACKGROUND)
    draw = ImageDraw.Draw(img)
    _title(draw, W, title or ("All possible bidirectional techniques" if vcm is None else
                              "All possible techniques: connections and merging"), sub)
    items = [("dot", dr.LIGHT_PATH, "vertex on a light sub-path"),
             ("dot", dr.CAMERA_PATH, "vertex on a camera sub-path"),
             ("line", (90, 90, 90), "sampled edge (arrow: direction of sampling)"),
             ("dash", dr.CONNECTION, "connection edge")]
    if vcm is not None:
        items.append(("line", KERNEL, "merging: the kernel's support, 2r"))
    dr.legend(draw, (32, y0 - 24), items, size=16)
    for s in range(S):
        col, row = s % cols, s // cols
        x = 32 + col * (pw + gx)
        y = y0 + row * row_step
        _connection_panel(img, draw, scene, ex, s, weights[s], x, y, (pw, ph), head)
    if vcm is None:
        return img
    ym = y0 + nrows * row_step + 10
    draw.line([(32, ym + 4), (W - 32, ym + 4)], fill=(205, 205, 200), width=1)
    draw.text((32, ym + 14), f"Merging: {k - 1} more techniques for the same path", font=font(22, bold=True),
              fill=INK)
    for q, tq in enumerate(merging_techniques(k)):
        col, row = q % cols, q // cols
        x = 32 + col * (pw + gx)
        y = ym + m_head + row * row_step
        _merge_panel_cell(img, draw, scene, compiled, ex, vcm, q, tq, x, y, (pw, ph), head)
    return img


def _connection_panel(img, draw, scene, ex, s, w, x, y, size, head):
    """Technique s's panel of the all-techniques diagram: title, the path, its weight w."""
    f_t, f_n, f_w, f_s = font(20, bold=True), font(16), font(22, bold=True), font(15)
    pw, ph = size
    k = ex["k"]
    t = k + 1 - s
    able = bool(ex["can_sample"][s])
    draw.text((x, y), f"s = {s}, t = {t}", font=f_t, fill=INK if able else MUTED)
    draw.text((x, y + 30), Technique(k, s).title, font=f_n, fill=(70, 70, 70) if able else MUTED)
    canvas, tf = dr.draw_scene(scene, size=(pw, ph), margin=14)
    d = ImageDraw.Draw(canvas)
    if able:
        dr.draw_path(d, tf, ex["pos"], s, note=False, label_size=17)
    else:
        dr.draw_path(d, tf, ex["pos"], s, light_color=dr.GREYED, camera_color=dr.GREYED,
                     connection_color=dr.GREYED, note=False, label_size=17)
    panel = dr.finish(canvas, tf)
    if not able:
        veil = Image.new("RGB", panel.size, BACKGROUND)
        panel = Image.blend(panel, veil, 0.35)
    img.paste(panel, (x, y + head))
    draw.rectangle((x, y + head, x + pw - 1, y + head + ph - 1), outline=(205, 205, 200))
    note = dr.path_note(s, k)
    yf = y + head + ph + 8
    if able:
        draw.text((x, yf), f"w{dr.subscript('', s)} = {w:.3f}", font=f_w, fill=INK)
        bar_x = x + 150
        draw.rectangle((bar_x, yf + 6, bar_x + 240, yf + 22), outline=(180, 180, 176))
        draw.rectangle((bar_x, yf + 6, bar_x + 240 * float(w), yf + 22), fill=(45, 45, 45))
        draw.text((x, yf + 36), "not importance sampled: " + not_importance_sampled(s, k), font=f_s,
                  fill=(70, 70, 70))
        if note:
            draw.text((x, yf + 58), note.split(": ", 1)[1].capitalize(), font=f_s, fill=MUTED)
    else:
        draw.text((x, yf), f"w{dr.subscript('', s)} = 0", font=f_w, fill=MUTED)
        draw.text((x, yf + 36), "cannot sample this path: " + ex["why_not"][s],
                  font=f_s, fill=MUTED)
        if note:
            draw.text((x, yf + 58), note.split(": ", 1)[1].capitalize(), font=f_s, fill=MUTED)
        cx, cy = x + pw / 2, y + head + ph / 2
        draw.text((cx, cy), "cannot sample", font=font(30, bold=True), fill=(105, 105, 105),
                  anchor="mm", stroke_width=6, stroke_fill=BACKGROUND)


def _merge_panel_cell(img, draw, scene, sd, ex, vcm, q, tq, x, y, size, head):
    """Merging at x_i's panel of the all-techniques diagram (VCM): title, the path with its
    kernel, its weight; hatched with the technique model's reason where it cannot merge."""
    f_t, f_n, f_w, f_s = font(20, bold=True), font(16), font(22, bold=True), font(15)
    pw, ph = size
    i = tq.vertex
    able = bool(vcm["merge_can_sample"][q])
    draw.text((x, y), f"{tq.label}  (t = {tq.t}, {tq.light_vertices} light vertices)", font=f_t,
              fill=INK if able else MUTED)
    draw.text((x, y + 30), _fit(tq.title, f_n, pw), font=f_n, fill=(70, 70, 70) if able else MUTED)
    panel = _merge_panel(scene, sd, ex["pos"], ex["seg"], i, vcm["radius"], (pw, ph), able)
    if not able:
        panel = Image.blend(panel, Image.new("RGB", panel.size, BACKGROUND), 0.35)
    img.paste(panel, (x, y + head))
    if not able:
        hatch_box(img, (x + pw - 150, y + head + 6, x + pw - 6, y + head + 40), "no merging", font(15))
    draw.rectangle((x, y + head, x + pw - 1, y + head + ph - 1), outline=(205, 205, 200))
    yf = y + head + ph + 8
    name = f"w(merge at {vertex_name(i)})"
    if able:
        w = float(vcm["merge_weights"][q])
        draw.text((x, yf), f"{name} = {w:.3f}", font=f_w, fill=INK)
        bar_x = x + 300
        draw.rectangle((bar_x, yf + 6, bar_x + 200, yf + 22), outline=(180, 180, 176))
        draw.rectangle((bar_x, yf + 6, bar_x + 200 * w, yf + 22), fill=(45, 45, 45))
        draw.text((x, yf + 36), _fit(f"left to chance: that {dr.subscript('y', i)} lands within r "
                                     f"of {vertex_name(i)} (no edge to connect)", f_s, pw),
                  font=f_s, fill=(70, 70, 70))
        draw.text((x, yf + 58), _fit(f"the price: a blur over 2r = {vcm['merge_length'][q]:.3g} of "
                                     f"surface, a bias ∝ r²", f_s, pw), font=f_s, fill=MUTED)
    else:
        draw.text((x, yf), f"{name} = 0", font=f_w, fill=MUTED)
        _paragraph(draw, (x, yf + 36), "cannot sample this path: " + vcm["merge_why_not"][q], f_s, pw,
                   fill=MUTED, spacing=1.2)


# --- merging drawn: the light sub-path ending at y_i near the camera's x_i ------------

#: the kernel's support along the surface (the interval of length 2r, clipped at the ends)
KERNEL = (214, 60, 120)


def merge_geometry(sd, pos, seg, i: int, radius: float) -> dict:
    """Where a diagram puts the pieces of merging at x_i (world units).

    ``y``: the light vertex y_i, drawn 0.55 r from x_i along x_i's segment (toward the
    side with room); ``support``: the ends of the clipped kernel's support on the segment,
    x_i − min(r, d_a) u and x_i + min(r, d_b) u (length ℓ_r; docs/vertex_merging.md).
    """
    a, b = np.asarray(sd.seg_a[seg[i]], float), np.asarray(sd.seg_b[seg[i]], float)
    x = np.asarray(pos[i], float)
    u = (b - a) / float(np.hypot(*(b - a)))
    da, db = float(np.hypot(*(x - a))), float(np.hypot(*(x - b)))
    side = 1.0 if db >= da else -1.0
    y = x + side * 0.55 * min(radius, max(da, db)) * u
    return dict(y=y, support=(x - min(radius, da) * u, x + min(radius, db) * u), radius=radius)


def draw_merge_path(draw, tf, pos, i: int, geo: dict, light_color=dr.LIGHT_PATH,
                    camera_color=dr.CAMERA_PATH, kernel_color=KERNEL, width: float = 3.0,
                    radius: float = 5.5, labels: bool = True, label_size: int = 17,
                    arrows: bool = True, y_label: bool = False):
    """Merging at x_i as a diagram: the light sub-path x_0 … x_{i−1} → y_i (``light_color``),
    the camera sub-path x_k … x_i (``camera_color``), the kernel's support along x_i's
    surface (a thick stroke of length ℓ_r) and the circle of radius r around x_i.
    Sizes are figure pixels; ``geo`` comes from :func:`merge_geometry`."""
    P = tf.canvas(np.asarray(pos, float))
    k = len(P) - 1
    Y = tf.canvas(geo["y"])
    w = max(1, round(tf.px(width)))
    light = [P[j] for j in range(i)] + [Y]
    for j in range(i):
        draw.line([tuple(light[j]), tuple(light[j + 1])], fill=light_color, width=w)
        if arrows:
            dr._arrow(draw, light[j], light[j + 1], light_color, tf.px(6.5))
    for j in range(i, k):
        draw.line([tuple(P[j]), tuple(P[j + 1])], fill=camera_color, width=w)
        if arrows:
            dr._arrow(draw, P[j + 1], P[j], camera_color, tf.px(6.5))
    s0, s1 = tf.canvas(geo["support"][0]), tf.canvas(geo["support"][1])
    band = max(tf.px(4.0), 1.0)
    draw.line([tuple(s0), tuple(s1)], fill=kernel_color, width=round(band))
    for c in (s0, s1):
        draw.ellipse([c[0] - band / 2, c[1] - band / 2, c[0] + band / 2, c[1] + band / 2],
                     fill=kernel_color)
    rr = geo["radius"] * tf.scale * tf.supersample
    if rr > tf.px(3):
        c = P[i]
        draw.ellipse([c[0] - rr, c[1] - rr, c[0] + rr, c[1] + rr], outline=kernel_color,
                     width=max(1, round(tf.px(1.4))))
    rad, ring = tf.px(radius), tf.px(1.6)
    dots = [(P[j], light_color if j < i else camera_color, rad) for j in range(k + 1)]
    # y_i beside x_i when the radius shows, else under it (x_i is the path's vertex)
    dots.insert(i if rr <= 4 * rad else len(dots), (Y, light_color, rad))
    for c, color, r in dots:
        dr.vertex_dot(draw, c, r, ring, color)
    if labels:
        f = font(round(tf.px(label_size)))
        placed = list(tf.canvas(np.asarray(tf.keep_clear, float))) if tf.keep_clear else []
        for j in range(k + 1):
            c = dr._label_spot(P, j, tf.px(radius + label_size * 0.85), placed, tf.px(label_size))
            placed.append(c)
            dr._text_halo(draw, tuple(c), vertex_name(j), f, light_color if j < i else camera_color,
                          tf.px(2))
    if y_label:
        # the magnified view: x_i, y_i and 2r labelled clear of the edges; "2r" behind the
        # surface (the side no edge of the path is on), outside the circle
        f = font(round(tf.px(label_size)))
        n = np.array([-(s1 - s0)[1], (s1 - s0)[0]])
        n = n / max(float(np.hypot(*n)), 1e-9)
        if float((P[i - 1] - P[i]) @ n) < 0:
            n = -n
        line = np.array(light + [P[i]] + [P[j] for j in range(i, k + 1)])
        at_y, at_x = len(light) - 1, len(light)
        avoid = [0.5 * (s0 + s1) - n * (rr + tf.px(label_size))]
        for idx, text, color in ((at_y, dr.subscript("y", i), light_color),
                                 (at_x, vertex_name(i), camera_color)):
            spot = dr._label_spot(line, idx, tf.px(radius + label_size * 0.9), avoid,
                                  tf.px(label_size))
            avoid.append(spot)
            dr._text_halo(draw, tuple(spot), text, f, color, tf.px(2))
        dr._text_halo(draw, tuple(avoid[0]), "2r", f, kernel_color, tf.px(2))


def _merge_panel(scene, sd, pos, seg, i: int, radius: float, size, able: bool) -> Image.Image:
    """One panel of the all-techniques diagram for merging at x_i: the path (left), and a
    magnified view of x_i (right) with y_i, the circle of radius r and the kernel's support
    along the surface."""
    pw, ph = size
    isize = min(150, pw // 3)
    sw = pw - isize - 12
    geo = merge_geometry(sd, pos, seg, i, radius)
    colors = {} if able else dict(light_color=dr.GREYED, camera_color=dr.GREYED,
                                  kernel_color=dr.GREYED)
    canvas, tf = dr.draw_scene(scene, size=(sw, ph), margin=14)
    draw_merge_path(ImageDraw.Draw(canvas), tf, pos, i, geo, **colors)
    half = 2.4 * radius
    c = np.asarray(pos[i], float)
    view = (c[0] - half, c[1] - half, c[0] + half, c[1] + half)
    icanvas, itf = dr.draw_scene(scene, size=(isize, isize), view=view, margin=0)
    draw_merge_path(ImageDraw.Draw(icanvas), itf, pos, i, geo, labels=False, arrows=False,
                    y_label=True, label_size=14, **colors)
    inset = dr.finish(icanvas, itf)
    q0, q1 = tf(np.array([view[0], view[3]])), tf(np.array([view[2], view[1]]))
    box = (min(q0[0], q1[0]) - 4, min(q0[1], q1[1]) - 4, max(q0[0], q1[0]) + 4, max(q0[1], q1[1]) + 4)
    out = Image.new("RGB", (pw, ph), BACKGROUND)
    out.paste(dr.finish(canvas, tf), (0, 0))
    ox, oy = pw - isize - 6, (ph - isize) // 2
    d = ImageDraw.Draw(out)
    spot = [(box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])]
    frame = [(ox, oy), (ox + isize, oy), (ox + isize, oy + isize), (ox, oy + isize)]
    for q in _outer_corners(spot, frame):
        d.line([spot[q], frame[q]], fill=(150, 150, 150), width=1)
    d.rectangle(box, outline=(50, 50, 50), width=2)
    out.paste(inset, (ox, oy))
    d.rectangle((ox - 1, oy - 1, ox + isize, oy + isize), outline=(50, 50, 50), width=2)
    mag = isize / (2 * half) / tf.scale
    d.text((ox + 6, oy + isize - 6), f"×{mag:.0f}", font=font(14, bold=True), fill=INK, anchor="ld",
           stroke_width=3, stroke_fill=BACKGROUND)
    d.text((ox + isize / 2, oy + isize + 8), f"r = {radius:g} around {vertex_name(i)}", font=font(14),
           fill=INK, anchor="mt")
    return out


# =====================================================================================
# (c) high and low MIS weight
# =====================================================================================

def _bars(nums, s_conn, mis, beta, size, highlight):
    fig = mpl_figure(size)
    ax = fig.add_axes([0.13, 0.2, 0.84, 0.68])
    k = nums["k"]
    S = k + 2
    xs = np.arange(S)
    w = nums["weights"]
    colors = []
    for s in range(S):
        if s == s_conn:
            colors.append(np.array(highlight) / 255)
        else:
            colors.append(np.array((150, 150, 150)) / 255)
    ax.bar(xs, w, color=colors, width=0.66, zorder=3)
    for s in range(S):
        if not nums["can_sample"][s]:
            ax.text(s, 0.03, "cannot\nsample", ha="center", va="bottom", fontsize=10, color="0.45")
        else:
            v = w[s]
            txt = f"{v:.3f}" if v >= 1e-3 else f"{v:.1e}"
            ax.text(s, v + 0.025, txt, ha="center", va="bottom", fontsize=12,
                    color="black", fontweight="bold" if s == s_conn else "normal")
    ax.set_xticks(xs, [f"s={s}\nt={k + 1 - s}" for s in range(S)], fontsize=12)
    ax.set_ylim(0, 1.12)
    ax.set_yticks([0, 0.5, 1])
    ax.tick_params(axis="y", labelsize=11)
    ax.set_ylabel("MIS weight", fontsize=12)
    ax.set_title(f"weights of every technique for this path ({HEURISTIC_NAMES.get(mis, mis).split(' (')[0]})",
                 fontsize=12, color="0.25")
    ax.set_facecolor(np.array(BACKGROUND) / 255)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.grid(axis="y", color="0.88", zorder=0)
    return mpl_image(fig)


def _sweep_plot(data, size):
    sw = data["sweep"]
    s = data["s"]
    fig = mpl_figure(size)
    ax = fig.add_axes([0.16, 0.25, 0.80, 0.72])
    r = sw["r"]
    ax.loglog(r, sw["unweighted"], color="0.55", lw=2.4, ls="--",
              label=f"f / p{dr.subscript('', s)}: technique s = {s} alone")
    ax.loglog(r, sw["weight"], color=np.array(dr.CAMERA_PATH) / 255, lw=2.6,
              label=f"w{dr.subscript('', s)}: its MIS weight")
    ax.loglog(r, sw["weighted"], color="black", lw=2.8,
              label=f"w{dr.subscript('', s)} · f / p{dr.subscript('', s)}: what MIS adds")
    if data["short"] is not None:
        ax.axvline(data["short"]["r"], color="0.35", lw=1.2, ls=":")
        ax.text(data["short"]["r"] * 0.88, ax.get_ylim()[1] * 0.6, "the middle\npanel's edge",
                color="0.35", fontsize=11, va="top", ha="left")
    ax.set_xlabel(f"connection length ‖{vertex_name(s - 1)} − {vertex_name(s)}‖", fontsize=13)
    ax.tick_params(labelsize=11)
    ax.grid(True, which="major", color="0.88")
    ax.set_facecolor(np.array(BACKGROUND) / 255)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.invert_xaxis()
    ax.legend(loc="upper center", bbox_to_anchor=(0.42, -0.09), fontsize=12, frameon=False)
    return mpl_image(fig)


def _inset_place(panel: Image.Image, path_mask: np.ndarray, size: int, near, margin: int = 6,
                 step: int = 6):
    """Where (figure px) an inset of ``size`` hides least: the path counts 50 × the scene.

    Ties go to the place nearest ``near`` (the magnified spot).
    """
    a = np.asarray(panel.convert("RGB"), dtype=np.int32)
    ink = (np.abs(a - np.array(BACKGROUND)).sum(axis=2) > 40).astype(np.int64)
    ink += 50 * path_mask.astype(np.int64)
    pad = 6                                  # keep a little air around the inset
    S = np.zeros((ink.shape[0] + 1, ink.shape[1] + 1), dtype=np.int64)
    S[1:, 1:] = ink.cumsum(0).cumsum(1)
    H, W = ink.shape
    best, best_key = (margin, margin), None
    for y in range(margin, H - size - margin + 1, step):
        for x in range(margin, W - size - margin + 1, step):
            x0, y0 = max(0, x - pad), max(0, y - pad)
            x1, y1 = min(W, x + size + pad), min(H, y + size + pad)
            covered = S[y1, x1] - S[y0, x1] - S[y1, x0] + S[y0, x0]
            dist = math.hypot(x + size / 2 - near[0], y + size / 2 - near[1])
            key = (int(covered), dist)
            if best_key is None or key < best_key:
                best, best_key = (x, y), key
    return best


#: slide 16's page (and its VCM version): two path panels of this size in px, their weight
#: bars under them (this tall), the gap between columns; the sweeps' column beside them
SLIDE16_PANEL, SLIDE16_BARS, SLIDE16_GAP = (560, 470), 300, 30


def _slide16_page(title, sub, legend, sweep_w):
    """The page of slide 16: (image, its draw, y of the panels' titles), sized for two path
    columns and a sweeps' column ``sweep_w`` wide, with its title, subtitle ``sub`` and a
    legend of the sub-paths followed by ``legend``."""
    (pw, ph), bar_h, gx = SLIDE16_PANEL, SLIDE16_BARS, SLIDE16_GAP
    W = 32 * 2 + 2 * pw + sweep_w + 2 * gx
    y0 = 18 + 46 + len(wrap_text(sub[0], font(17), W - 64)) * round(17 * 1.3) + 50
    text_h = 104
    H = y0 + 64 + ph + 10 + bar_h + text_h + 20
    img = Image.new("RGB", (W, H), BACKGROUND)
    draw = ImageDraw.Draw(img)
    _title(draw, W, title, sub)
    dr.legend(draw, (32, y0 - 26), [("dot", dr.LIGHT_PATH, "light sub-path"),
                                   ("dot", dr.CAMERA_PATH, "camera sub-path"), *legend], size=16)
    return img, draw, y0


def _slide16_path(img, draw, scene, nums, s, at, short: bool) -> bool:
    """One path of slide 16 in its panel at ``at``: the scene, the path of technique s and,
    for the short path whose connection edge is too short to see, a close-up of it; a
    hatched box if the scene has no such path.  Whether there was one."""
    (pw, ph), (x, y) = SLIDE16_PANEL, at
    if nums is None:
        hatch_box(img, (x, y, x + pw, y + ph), "no such path in this scene", font(18))
        return False
    canvas, tf = dr.draw_scene(scene, size=(pw, ph), margin=14)
    dr.draw_path(ImageDraw.Draw(canvas), tf, nums["pos"], s, note=False, label_size=16,
                 labels=not short or nums["r"] * tf.scale >= 40)
    zoom = short and nums["r"] * tf.scale < 40
    panel = _with_inset(scene, canvas, tf, nums, s) if zoom else dr.finish(canvas, tf)
    img.paste(panel, (x, y))
    draw.rectangle((x, y, x + pw - 1, y + ph - 1), outline=(205, 205, 200))
    return True


def mis_weights_figure(scene: Scene, data: dict) -> Image.Image:
    s = data["s"]
    mis, beta = data["mis"], data["beta"]
    (pw, ph), bar_h, gx = SLIDE16_PANEL, SLIDE16_BARS, SLIDE16_GAP
    sweep_w = 540
    conn = f"{vertex_name(s - 1)}{vertex_name(s)}"
    sub = [f"Technique s = {s}, t = {data['k'] + 1 - s} builds {vertex_name(0)}{vertex_name(1)} from the light and "
           f"{vertex_name(3)}{vertex_name(2)} from the camera and connects them by the edge {conn}. Nothing samples "
           f"that edge, so its estimate f / p{dr.subscript('', s)} keeps the geometry term "
           f"G({vertex_name(s - 1)}↔{vertex_name(s)}) ∝ 1 / ‖{vertex_name(s - 1)} − {vertex_name(s)}‖, which diverges as the edge "
           f"shrinks: the splotches of VPL rendering. The techniques that do sample the edge (by "
           f"shooting a ray from {vertex_name(s - 1)} or from {vertex_name(s)}) have a pdf ∝ 1 / ‖{vertex_name(s - 1)} − {vertex_name(s)}‖ "
           f"for the same path, so MIS ({heuristic_name(mis, beta)}) gives the connection a weight "
           f"∝ ‖{vertex_name(s - 1)} − {vertex_name(s)}‖, and the weighted estimate stays finite."]
    img, draw, y0 = _slide16_page("High MIS weight, low MIS weight: the singularity is cancelled",
                                  sub, [("dash", dr.CONNECTION, f"connection edge {conn}")], sweep_w)
    f_t, f_n, f_txt, f_big = font(22, bold=True), font(16), font(17), font(19, bold=True)
    cases = [("long", "High MIS weight", "a long connection edge", (34, 102, 196)),
             ("short", "Low MIS weight: singularity cancelled", "a very short connection edge",
              (34, 102, 196))]
    for ci, (key, title, what, color) in enumerate(cases):
        x = 32 + ci * (pw + gx)
        y = y0
        nums = data[key]
        draw.text((x, y), title, font=f_t, fill=INK)
        draw.text((x, y + 32), what + f" ({vertex_name(1)}: light sub-path, {vertex_name(2)}: camera sub-path)",
                  font=f_n, fill=(70, 70, 70))
        if not _slide16_path(img, draw, scene, nums, s, (x, y + 64), short=key == "short"):
            continue
        yb = y + 64 + ph + 10
        img.paste(_bars(nums, s, mis, beta, (pw, bar_h), dr.CONNECTION), (x, yb))
        yt = yb + bar_h + 4
        u, w = nums["unweighted"][s], nums["weights"][s]
        draw.text((x + 10, yt), f"‖{vertex_name(1)} − {vertex_name(2)}‖ = {nums['r']:.3g}", font=f_big, fill=INK)
        draw.text((x + 10, yt + 30), f"technique s = {s} alone:  f / p{dr.subscript('', s)} = {u:.3g}",
                  font=f_txt, fill=INK)
        draw.text((x + 10, yt + 56), f"with MIS:  w{dr.subscript('', s)} · f / p{dr.subscript('', s)} = "
                  f"{w:.3g} × {u:.3g} = {w * u:.3g}", font=f_txt, fill=INK)
        draw.text((x + 10, yt + 82), "(f / p: the estimate of the path's pixel, W·m⁻¹·rad⁻¹)",
                  font=font(14), fill=MUTED)

    # the shrinking edge
    x = 32 + 2 * (pw + gx)
    y = y0
    draw.text((x, y), "As the edge shrinks", font=f_t, fill=INK)
    draw.text((x, y + 32), f"the short path, {vertex_name(1)} and {vertex_name(2)} slid into the corner"
              if data["sweep"] is not None else "", font=f_n, fill=(70, 70, 70))
    if data["sweep"] is None:
        hatch_box(img, (x, y + 64, x + sweep_w, y + 64 + ph),
                  "no lit corner in view of the camera", font(18))
    else:
        plot = _sweep_plot(data, (sweep_w, ph + 10 + bar_h))
        img.paste(plot, (x, y + 64))
        yt = y + 64 + ph + 10 + bar_h + 4
        sw = data["sweep"]
        lo, hi = float(sw["weighted"].min()), float(sw["weighted"].max())
        _paragraph(draw, (x + 10, yt), f"f / p{dr.subscript('', s)} grows like 1 / ‖{vertex_name(1)} − {vertex_name(2)}‖, "
                   f"w{dr.subscript('', s)} falls like ‖{vertex_name(1)} − {vertex_name(2)}‖; their product stays between "
                   f"{lo:.2g} and {hi:.2g}.", f_txt, sweep_w - 20)
    return img


def _vcm_bars(nums, s_conn, mis, beta, size):
    """Every technique's VCM weight for one path: the k + 2 connections, then the k − 1 merges."""
    fig = mpl_figure(size)
    ax = fig.add_axes([0.13, 0.2, 0.84, 0.68])
    k = nums["k"]
    S = k + 2
    w = np.concatenate([nums["vcm_weights"], nums["vcm_merge_weights"]])
    xs = np.arange(S + k - 1, dtype=float)
    xs[S:] += 0.5                                   # a little room between the two kinds
    colors = [np.array(dr.CONNECTION if s == s_conn else (150, 150, 150)) / 255 for s in range(S)]
    colors += [np.array(KERNEL) / 255] * (k - 1)
    ax.bar(xs, w, color=colors, width=0.66, zorder=3)
    for q, x in enumerate(xs):
        if q < S and not nums["can_sample"][q]:
            ax.text(x, 0.03, "cannot\nsample", ha="center", va="bottom", fontsize=10, color="0.45")
            continue
        v = w[q]
        txt = f"{v:.3f}" if v >= 1e-3 else f"{v:.1e}"
        ax.text(x, v + 0.025, txt, ha="center", va="bottom", fontsize=11, color="black",
                fontweight="bold" if q == s_conn else "normal")
    labels = [f"s={s}\nt={k + 1 - s}" for s in range(S)]
    labels += [f"merge\nat {vertex_name(i)}" for i in range(1, k)]
    ax.set_xticks(xs, labels, fontsize=11)
    ax.set_ylim(0, 1.12)
    ax.set_yticks([0, 0.5, 1])
    ax.tick_params(axis="y", labelsize=11)
    ax.set_ylabel("VCM weight", fontsize=12)
    ax.set_title(f"weights of all {2 * k + 1} techniques for this path "
                 f"({HEURISTIC_NAMES.get(mis, mis).split(' (')[0]})", fontsize=12, color="0.25")
    ax.set_facecolor(np.array(BACKGROUND) / 255)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.grid(axis="y", color="0.88", zorder=0)
    return mpl_image(fig)


def _technique_colors(k, s_conn):
    """Colours of the stacked weights: connections grey (the followed one dark), merges pink."""
    greys = [(0.80, 0.80, 0.80), (0.62, 0.68, 0.80), (0.15, 0.15, 0.15), (0.86, 0.70, 0.55),
             (0.55, 0.55, 0.55), (0.70, 0.70, 0.70), (0.45, 0.45, 0.45)]
    conn = [greys[s % len(greys)] for s in range(k + 2)]
    conn[s_conn] = (0.15, 0.15, 0.15)
    pinks = [tuple(np.array(KERNEL) / 255 * (1 - f) + f) for f in np.linspace(0.0, 0.55, max(k - 1, 1))]
    return conn, pinks[:k - 1]


def _stacked(ax, x, conn, merge, k, s_conn, can_sample):
    """Stack the weights of every technique (they sum to 1) against x."""
    c_col, m_col = _technique_colors(k, s_conn)
    layers, colors, names = [], [], []
    for s in range(k + 2):
        if can_sample[s]:
            layers.append(conn[:, s])
            colors.append(c_col[s])
            names.append(f"s = {s}" + (" (the connection)" if s == s_conn else ""))
    for q in range(k - 1):
        layers.append(merge[:, q])
        colors.append(m_col[q])
        names.append(f"merge at {vertex_name(q + 1)}")
    ax.stackplot(x, *layers, colors=colors, labels=names, linewidth=0.0)
    ax.set_xscale("log")
    ax.set_ylim(0, 1)
    ax.set_xlim(x[0], x[-1])                        # in the order of the data (a shrinking edge)
    ax.set_yticks([0, 0.5, 1])
    ax.tick_params(labelsize=11)
    ax.set_facecolor(np.array(BACKGROUND) / 255)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def _vcm_sweep_plots(data, size):
    """Upper: the weights of all techniques along the family as the edge shrinks (stacked);
    lower: the same for the short path as the merging radius grows."""
    sw, k, s = data["sweep"], data["k"], data["s"]
    fig = mpl_figure(size)
    ax = fig.add_axes([0.14, 0.62, 0.83, 0.34])
    _stacked(ax, sw["r"], sw["vcm_weights"], sw["vcm_merge_weights"], k, s,
             data["short"]["can_sample"])
    ax.axvline(data["radius"], color="0.3", lw=1.0, ls=":")
    ax.text(data["radius"] * 0.9, 0.97, f"‖{vertex_name(s - 1)} − {vertex_name(s)}‖ = r", fontsize=10,
            color="0.2", va="top", ha="left")
    ax.set_xlabel(f"connection length ‖{vertex_name(s - 1)} − {vertex_name(s)}‖ (r = {data['radius']:g})",
                  fontsize=12)
    ax.set_ylabel("VCM weights (stacked)", fontsize=12)
    # the short path as the radius grows
    nums, radii = data["short"], data["radius_sweep"]["radius"]
    ax2 = fig.add_axes([0.14, 0.17, 0.83, 0.34])
    _stacked(ax2, radii, data["radius_sweep"]["vcm_weights"],
             data["radius_sweep"]["vcm_merge_weights"], k, s, nums["can_sample"])
    ax2.axvline(data["radius"], color="0.3", lw=1.0, ls=":")
    ax2.text(data["radius"] * 1.12, 0.97, f"r = {data['radius']:g}, as above", fontsize=10,
             color="0.2", va="top", ha="left")
    ax2.set_xlabel("merging radius r (the middle panel's path)", fontsize=12)
    ax2.set_ylabel("VCM weights (stacked)", fontsize=12)
    handles, labels = ax2.get_legend_handles_labels()
    ax2.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.42, -0.2), ncol=3,
               fontsize=10, frameon=False)
    return mpl_image(fig)


def mis_weights_vcm_figure(scene: Scene, data: dict) -> Image.Image:
    """The slide 16 figure under VCM: the same long and short connection edges and the same
    family of corner paths, every weight over the connections and the merges together."""
    s, k = data["s"], data["k"]
    mis, beta, radius, P = data["mis"], data["beta"], data["radius"], data["n_light"]
    (pw, ph), bar_h, gx = SLIDE16_PANEL, SLIDE16_BARS, SLIDE16_GAP
    sweep_w = 560
    conn = f"{vertex_name(s - 1)}{vertex_name(s)}"
    sub = [f"The paths of the bidirectional figure, now under vertex connection and merging (r = "
           f"{radius:g}, N_L = {P}, η = 2r · N_L = {2 * radius * P:.3g}): beside the {k + 2} "
           f"connections, merging at {vertex_name(1)} and at {vertex_name(2)} can build each path, "
           f"and one MIS ({heuristic_name(mis, beta)}) weighs all {2 * k + 1}. Merging at xᵢ samples "
           f"every edge (each sub-path its own) and pays with the kernel instead: its pdf is "
           f"η p→(xᵢ) times that of the connection s = i. The short edge {conn} is still the "
           f"connection's weak spot. Both merges sample that edge (merging at {vertex_name(1)} traces it "
           f"from {vertex_name(2)}, at {vertex_name(2)} from {vertex_name(1)}), so their pdfs grow like "
           f"1 / ‖{vertex_name(1)} − {vertex_name(2)}‖ as those of s = 1 and s = 3 do, and they keep their "
           f"share as the edge shrinks, until it is shorter than r and the corner clips the kernel. "
           f"Merging takes over as r grows (below, right)."]
    img, draw, y0 = _slide16_page("High and low MIS weight with merging: who takes the short edge",
                                  sub, [("dash", dr.CONNECTION, f"connection edge {conn}"),
                                        ("line", KERNEL, "merging techniques' weights")], sweep_w)
    f_t, f_n, f_txt, f_big = font(22, bold=True), font(16), font(17), font(19, bold=True)
    cases = [("long", "A long connection edge"), ("short", "A very short connection edge")]
    for ci, (key, title) in enumerate(cases):
        x = 32 + ci * (pw + gx)
        y = y0
        nums = data[key]
        draw.text((x, y), title, font=f_t, fill=INK)
        draw.text((x, y + 32), f"the same path as in the bidirectional figure, r = {radius:g}",
                  font=f_n, fill=(70, 70, 70))
        if not _slide16_path(img, draw, scene, nums, s, (x, y + 64), short=key == "short"):
            continue
        yb = y + 64 + ph + 10
        img.paste(_vcm_bars(nums, s, mis, beta, (pw, bar_h)), (x, yb))
        yt = yb + bar_h + 4
        w_bpt, w = nums["weights"][s], nums["vcm_weights"][s]
        m = nums["vcm_merge_weights"]
        draw.text((x + 10, yt), f"‖{vertex_name(1)} − {vertex_name(2)}‖ = {nums['r']:.3g}", font=f_big,
                  fill=INK)
        draw.text((x + 10, yt + 30), f"w{dr.subscript('', s)}: {w_bpt:.3g} without merging, {w:.3g} with",
                  font=f_txt, fill=INK)
        draw.text((x + 10, yt + 56), "merging: " + ", ".join(
            f"w(at {vertex_name(i)}) = {m[i - 1]:.3g}" for i in range(1, k)) +
            f", together {m.sum():.0%}", font=f_txt, fill=INK)
    x = 32 + 2 * (pw + gx)
    y = y0
    draw.text((x, y), "Along the family, and as r grows", font=f_t, fill=INK)
    draw.text((x, y + 32), f"{vertex_name(1)} and {vertex_name(2)} slid into the corner; "
              "then the short path, r varied" if data["sweep"] is not None else "", font=f_n,
              fill=(70, 70, 70))
    if data["sweep"] is None or data["radius_sweep"] is None:
        hatch_box(img, (x, y + 64, x + sweep_w, y + 64 + ph), "no lit corner in view of the camera",
                  font(18))
    else:
        img.paste(_vcm_sweep_plots(data, (sweep_w, ph + 10 + bar_h + 40)), (x, y + 64))
        rs = data["radius_sweep"]
        m = rs["vcm_merge_weights"].sum(axis=1)
        over = rs["radius"][np.argmax(m > 0.5)] if np.any(m > 0.5) else None
        yt = y + 64 + ph + 10 + bar_h + 44
        text = (f"Merging carries half of the short path from r ≈ {over:.2g} on." if over is not None
                else "Merging never carries half of the short path in this range of r.")
        _paragraph(draw, (x + 10, yt), text, f_txt, sweep_w - 20)
    return img


def _outer_corners(a, b):
    """The two corner indices whose joining lines outline the zoom (they cross neither box)."""
    (ax0, ay0), (ax1, ay1) = a[0], a[2]
    (bx0, by0), (bx1, by1) = b[0], b[2]
    right = bx0 >= ax1
    left = bx1 <= ax0
    below = by0 >= ay1
    above = by1 <= ay0
    if (right or left) and (below or above):          # diagonal: the two other corners
        return (0, 2) if (right and above) or (left and below) else (1, 3)
    if right or left:
        return (1, 2) if left else (0, 3)
    return (2, 3) if above else (0, 1)


def _with_inset(scene, canvas, tf, nums, s):
    """The finished panel with a magnified view of the connection edge where it hides least."""
    pos = nums["pos"]
    a, b = pos[s - 1], pos[s]
    mid = 0.5 * (a + b)
    r = float(np.hypot(*(b - a)))
    half = 2.2 * r
    view = (mid[0] - half, mid[1] - half, mid[0] + half, mid[1] + half)
    size = 200
    icanvas, itf = dr.draw_scene(scene, size=(size, size), view=view, margin=0)
    dr.draw_path(ImageDraw.Draw(icanvas), itf, pos, s, note=False, label_size=16, radius=5.5,
                 arrows=False)
    inset = dr.finish(icanvas, itf)
    q0, q1 = tf(np.array([view[0], view[3]])), tf(np.array([view[2], view[1]]))
    box = (min(q0[0], q1[0]) - 3, min(q0[1], q1[1]) - 3, max(q0[0], q1[0]) + 3, max(q0[1], q1[1]) + 3)
    bx, by = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    from dataclasses import replace
    flat = replace(tf, supersample=1)
    mask = Image.new("RGB", flat.size, (0, 0, 0))
    white = (255, 255, 255)
    dr.draw_path(ImageDraw.Draw(mask), flat, pos, s, light_color=white, camera_color=white,
                 connection_color=white, note=False, width=5, radius=7, labels=False,
                 arrows=False)
    ox, oy = _inset_place(dr.finish(canvas, tf), np.asarray(mask)[..., 0] > 0, size, (bx, by))
    # the magnified spot boxed, joined to the inset by the two outer corner lines
    d = ImageDraw.Draw(canvas)
    spot = [(box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])]
    frame = [(ox, oy), (ox + size, oy), (ox + size, oy + size), (ox, oy + size)]
    for i in _outer_corners(spot, frame):
        d.line([(tf.px(spot[i][0]), tf.px(spot[i][1])), (tf.px(frame[i][0]), tf.px(frame[i][1]))],
               fill=(110, 110, 110), width=round(tf.px(1.0)))
    d.rectangle([tf.px(v) for v in box], outline=(50, 50, 50), width=round(tf.px(1.8)))
    out = dr.finish(canvas, tf)
    out.paste(inset, (ox, oy))
    d = ImageDraw.Draw(out)
    d.rectangle((ox - 1, oy - 1, ox + size, oy + size), outline=(50, 50, 50), width=2)
    mag = size / (2 * half) / tf.scale
    d.text((ox + 8, oy + size - 8), f"×{mag:.0f}", font=font(16, bold=True), fill=INK, anchor="ld",
           stroke_width=3, stroke_fill=BACKGROUND)
    d.text((ox + size - 8, oy + size - 8), f"‖{vertex_name(s - 1)} − {vertex_name(s)}‖ = {r:.2g}", font=font(15),
           fill=INK, anchor="rd", stroke_width=3, stroke_fill=BACKGROUND)
    return out


# =====================================================================================
# the entry point
# =====================================================================================

def write_technique_figures(scene: Scene, length: int, out_dir, spp: int = 1024, seed: int = 0,
                            mis: str = "balance", beta: float = 2.0,
                            max_length: int | None = None, merge: float | None = None) -> list[Path]:
    """Write ``technique_table.png``, ``all_techniques.png`` and ``mis_weights.png``.

    ``length`` is the length of the example path of ``all_techniques.png`` and, by
    default, the longest row K of the table (``max_length`` overrides K).  The table
    comes from one :func:`~flatland.integrators.bpt.render_bpt` call over k = 1 … K with
    ``spp`` samples per pixel; the other two figures from a few sampled or
    constructed paths (fixed seeds derived from ``seed``).  Returns the paths written.

    ``merge`` = r (scene units) writes the VCM versions instead, with the merging
    techniques beside the connections: ``technique_table_vcm.png`` (from
    :func:`~flatland.integrators.vcm.render_vcm_lengths`, ``spp`` iterations),
    ``all_techniques_vcm.png`` and ``mis_weights_vcm.png``, and, in a scene with mirrors
    or glass, ``all_techniques_vcm_specular.png`` (:func:`write_specular_example`).
    Without it the figures are the BPT ones, bit for bit.
    """
    from ..integrators.bpt import check_settings, heuristic_code, render_bpt
    from ..kernels.render import _threads
    from ..path_class import MAX_BYTES, ClassSums, scene_letters

    K = length if max_length is None else max_length
    check_settings(length, spp, seed)
    check_settings(K, spp, seed, name="max_length")
    heuristic_code(mis, beta)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SceneError("--out", f"{str(out)!r} is a file; give a directory")
    sd = compile_scene(scene)
    if merge is not None:
        from ..integrators.vcm import check_merge_settings
        check_merge_settings(merge, 1.0, float(sd.scene_size))
        out.mkdir(parents=True, exist_ok=True)
        return _write_vcm_figures(scene, sd, length, K, out, spp, seed, mis, beta, float(merge))
    out.mkdir(parents=True, exist_ok=True)

    written = []
    # split by path class where that fits in memory, to name what each technique misses
    classes = ClassSums.bytes_needed(scene_letters(scene), 1, K, sd.cam_pixels, 2 * _threads()) \
        <= MAX_BYTES
    bpt = render_bpt(scene, 1, K, spp, seed, mis, beta, compiled=sd, classes=classes)
    p = out / "technique_table.png"
    technique_table(bpt, scene).save(p)
    written.append(p)

    ex = example_path(scene, length, seed=seed + 1, mis=mis, beta=beta, compiled=sd)
    p = out / "all_techniques.png"
    if ex is None:
        _nothing("All possible bidirectional techniques", _no_example(scene, length)).save(p)
    else:
        all_techniques_figure(scene, ex, mis, beta).save(p)
    written.append(p)

    data = mis_weights_data(scene, seed=seed + 3, mis=mis, beta=beta, compiled=sd)
    p = out / "mis_weights.png"
    mis_weights_figure(scene, data).save(p)
    written.append(p)
    return written


def _no_example(scene, length) -> str:
    return (f"No sampled path of length {length} in {scene.name} has only non-delta (diffuse "
            f"or glossy) inner vertices, so no single path can be built by every connection "
            f"technique: try another --length or --seed.")


def _write_vcm_figures(scene, sd, length, K, out, spp, seed, mis, beta, radius) -> list[Path]:
    """The VCM versions of the three figures (see :func:`write_technique_figures`)."""
    from ..integrators.bpt import heuristic_code
    from ..integrators.vcm import render_vcm_lengths

    written = []
    vcm = render_vcm_lengths(scene, 1, K, spp, seed, radius=radius, mis=mis, beta=beta,
                             compiled=sd)
    p = out / "technique_table_vcm.png"
    technique_table(vcm, scene).save(p)
    written.append(p)

    heuristic = heuristic_code(mis, beta)
    ex = example_path(scene, length, seed=seed + 1, mis=mis, beta=beta, compiled=sd)
    p = out / "all_techniques_vcm.png"
    if ex is None:
        _nothing("All possible techniques: connections and merging", _no_example(scene, length)).save(p)
    else:
        nums = vcm_path_numbers(sd, ex, radius, seed + 1, heuristic, beta)
        all_techniques_figure(scene, ex, mis, beta, vcm=nums, compiled=sd).save(p)
    written.append(p)

    data = mis_weights_vcm_data(scene, radius, seed=seed + 3, mis=mis, beta=beta, compiled=sd)
    p = out / "mis_weights_vcm.png"
    mis_weights_vcm_figure(scene, data).save(p)
    written.append(p)

    # a scene with mirrors or glass: the same diagram for a path through them (the rule)
    from ..kernels.bsdf import is_delta
    specular = [is_delta(sd, m) for m in sd.seg_mat]
    if any(specular) and not all(specular):
        written.append(write_specular_example(scene, length, out, radius, seed=seed, mis=mis,
                                              beta=beta))
    return written


def write_specular_example(scene: Scene, length: int, out_dir, radius: float, seed: int = 0,
                           mis: str = "balance", beta: float = 2.0,
                           name: str = "all_techniques_vcm_specular.png") -> Path:
    """Write the all-techniques diagram under VCM for a path with specular and smooth inner
    vertices (:func:`specular_example`, stream seed + 1): the connections that touch a
    specular vertex and the merges at one are greyed, with the technique model's words."""
    from ..integrators.bpt import check_settings, heuristic_code
    from ..integrators.vcm import check_merge_settings

    check_settings(length, 1, seed)
    heuristic_code(mis, beta)
    sd = compile_scene(scene)
    check_merge_settings(radius, 1.0, float(sd.scene_size))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = out / name
    found = specular_example(scene, length, radius, seed=seed + 1, mis=mis, beta=beta, compiled=sd)
    title = f"All possible techniques of a path through a specular surface: {scene.name}"
    if found is None:
        _nothing(title, f"No sampled path of length {length} in {scene.name} has both specular and "
                        f"smooth inner vertices: try another length or seed.").save(p)
        return p
    ex, vcm = found
    spec = ", ".join(vertex_name(i) for i in range(1, length) if ex["delta"][i])
    note = (f"Here {spec} {'is' if spec.count(',') == 0 else 'are'} specular (a mirror or glass): "
            f"no connection can touch {'it' if spec.count(',') == 0 else 'them'} and no merge can be "
            f"made there, so only the techniques drawn in colour can build this path.")
    all_techniques_figure(scene, ex, mis, beta, vcm=vcm, compiled=sd, title=title, note=note).save(p)
    return p


def _nothing(title, text):
    img = Image.new("RGB", (1400, 160), BACKGROUND)
    draw = ImageDraw.Draw(img)
    _title(draw, 1400, title, [text])
    return img
