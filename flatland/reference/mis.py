"""The slow, obviously correct reference for MIS: every p_s(x̄) from scratch.

Given a complete path x̄ = x_0 … x_k (its points, the segments they lie on, the light
x_0 belongs to), this computes for every technique s' the path pdf

    p_{s'}(x̄) = ∏_{i<s'} p→(x_i) · ∏_{i≥s'} p←(x_i)

directly, each factor evaluated afresh from the geometry with the same elementary
pdfs the samplers use (``bsdf_pdf``, ``light_pdf_area``, ``light_pdf_angle``,
``camera_pdf_area``, ``camera_pdf_angle``; a delta vertex's event probability times
``delta_measure``), then the weights straight from their definitions.  No ratios,
no recorded sub-path data: it shares nothing with the fast bookkeeping in
``kernels/mis.py`` but the elementary pdfs, so the tests can hold one against the
other.  Python loops, one path at a time: for tests, figures, the lessons and the
inspector, not renders.
"""

from __future__ import annotations

import math

import numpy as np

from ..technique import Technique, techniques_of_length
from ..kernels.bsdf import bsdf_pdf, delta_measure, delta_pdf_rev, is_delta
from ..kernels.camera import camera_pdf_angle, camera_pdf_area
from ..kernels.lights import light_pdf_angle, light_pdf_area
from ..kernels.mis import BALANCE, MAXIMUM, NONE, UNIFORM
from ..kernels.scenedata import POINT_LIGHT, THIN_LENS


def direction_and_distance(a, b):
    """(the unit vector from a to b, the distance ‖b − a‖) of a path edge."""
    d = np.asarray(b, float) - np.asarray(a, float)
    r = math.hypot(d[0], d[1])
    return d / r, r


class PathPdfs:
    """p→(x_i), p←(x_i) and delta flags of one path, each computed from scratch."""

    def __init__(self, sd, pos, seg, light):
        self.sd = sd
        self.pos = np.asarray(pos, float)
        self.seg = np.asarray(seg, int)
        self.light = int(light)
        self.k = len(self.pos) - 1
        k = self.k
        self.point_light = sd.light_type[self.light] == POINT_LIGHT
        self.pinhole = sd.cam_type != THIN_LENS
        self.delta = np.array([i not in (0, k) and is_delta(sd, sd.seg_mat[self.seg[i]])
                               for i in range(k + 1)], dtype=bool)
        self.fwd = np.array([self._p_fwd(i) for i in range(k + 1)])
        self.rev = np.array([self._p_rev(i) for i in range(k + 1)])

    def normal(self, i):
        if i == self.k:
            return self.sd.cam_dir
        if i == 0:
            if self.point_light:
                return np.zeros(2)
            return self.sd.seg_n[self.sd.light_seg[self.light]]
        return self.sd.seg_n[self.seg[i]]

    def arrival_cos(self, i, w):
        """|cos| at x_i for a walk arriving along w; 0 at a point light or a pinhole."""
        if (i == 0 and self.point_light) or (i == self.k and self.pinhole):
            return 0.0
        n = self.normal(i)
        return abs(n[0] * w[0] + n[1] * w[1])

    def _scatter_pdf(self, v, frm, to):
        """Density (rad⁻¹, or P·η|cos| for a delta) of going v → ``to`` having arrived from ``frm``."""
        sd = self.sd
        m = sd.seg_mat[self.seg[v]]
        n = sd.seg_n[self.seg[v]]
        wo, _ = direction_and_distance(self.pos[v], self.pos[frm])
        wi, _ = direction_and_distance(self.pos[v], self.pos[to])
        if is_delta(sd, m):
            return delta_pdf_rev(sd, m, n[0], n[1], wi[0], wi[1], wo[0], wo[1]) \
                * delta_measure(sd, m, n[0], n[1], wi[0], wi[1])
        return bsdf_pdf(sd, m, n[0], n[1], wo[0], wo[1], wi[0], wi[1])

    def _p_fwd(self, i):
        """p→(x_i): x_i sampled from x_{i−1} by a walk that started at the light."""
        sd = self.sd
        if i == 0:
            return light_pdf_area(sd, self.light)
        w, r = direction_and_distance(self.pos[i - 1], self.pos[i])
        if i == 1:
            n = self.normal(0)
            pd = light_pdf_angle(sd, self.light, n[0], n[1], w[0], w[1])
        else:
            pd = self._scatter_pdf(i - 1, i - 2, i)
        return pd * self.arrival_cos(i, w) / r

    def _p_rev(self, i):
        """p←(x_i): x_i sampled from x_{i+1} by a walk that started at the camera."""
        sd = self.sd
        k = self.k
        if i == k:
            return camera_pdf_area(sd)
        w, r = direction_and_distance(self.pos[i + 1], self.pos[i])
        if i == k - 1:
            pd = camera_pdf_angle(sd, w[0], w[1])
        else:
            pd = self._scatter_pdf(i + 1, i + 2, i)
        return pd * self.arrival_cos(i, w) / r

    def can_sample(self, s):
        """Whether technique s can build this path at all (flags, not pdfs; the rule is
        the technique model's)."""
        return Technique(self.k, s).can_sample(self.delta, self.point_light, self.pinhole)

    def why_not(self, s):
        """Why technique s cannot build this path, briefly (None if it can)."""
        return Technique(self.k, s).why_not(self.delta, self.point_light, self.pinhole)

    def technique_pdf(self, s):
        """p_s(x̄) as a plain product (fine for the short paths of the tests)."""
        return float(np.prod(self.fwd[:s]) * np.prod(self.rev[s:]))

    def can_merge(self, i):
        """Whether merging at x_i can build this path (the technique model's rule)."""
        return Technique.merge(self.k, i).can_sample(self.delta, self.point_light, self.pinhole)

    def merge_pdf(self, i, radius):
        """p_{M,i}(x̄) = ℓ_r(x_i) · ∏_{j≤i} p→(x_j) · ∏_{j≥i} p←(x_j), in the measure of
        p_s(x̄) (ℓ_r(x_i) p→(x_i) is a probability: the light's landing within the kernel's
        support around x_i; docs/vertex_merging.md)."""
        ell = merge_support_length(self.sd, self.seg[i], self.pos[i], radius)
        return ell * float(np.prod(self.fwd[:i + 1]) * np.prod(self.rev[i:]))

    def merged_at(self, i, fwd, rev):
        """The densities of a merge's path at x_i as the estimator reads them: p→(x_i) and
        (i ≥ 2) p←(x_{i−2}) replaced by ``fwd`` and ``rev``, what the light sub-path's own
        step y_{i−1} → y_i recorded (docs/vertex_merging.md: the light vertex y_i lies
        beside x_i, not on it).  Changes this object; returns it."""
        self.fwd[i] = float(fwd)
        if i >= 2:
            self.rev[i - 2] = float(rev)
        return self


def reference_weights(sd, pos, seg, light, heuristic: int, beta: float = 2.0) -> np.ndarray:
    """w_s for every technique s = 0 … k+1 of the path, from the definitions.

    Sample counts n_s from the technique model: P for techniques with t ≤ 1 (they
    land anywhere in the image), 1 for the others.
    """
    path = PathPdfs(sd, pos, seg, light)
    k = path.k
    P = sd.cam_pixels
    n = np.array([tq.sample_count(P) for tq in techniques_of_length(k)], float)
    p = np.array([path.technique_pdf(s) if path.can_sample(s) else 0.0 for s in range(k + 2)])
    able = p > 0
    if heuristic == NONE:
        return np.ones(k + 2)
    if heuristic == UNIFORM:
        return able / able.sum()
    if heuristic == MAXIMUM:
        best = (n * p).max()
        top = able & (n * p == best)
        return top / top.sum()
    b = 1.0 if heuristic == BALANCE else beta
    q = np.where(able, (n * p) ** b, 0.0)
    return q / q.sum()


def merge_support_length(sd, seg: int, point, radius: float) -> float:
    """ℓ_r: the length of segment ``seg`` within ``radius`` of ``point`` on it (m), from the
    segment's end points (docs/vertex_merging.md, "Corners")."""
    a, b = np.asarray(sd.seg_a[seg], float), np.asarray(sd.seg_b[seg], float)
    p = np.asarray(point, float)
    return min(radius, float(np.hypot(*(p - a)))) + min(radius, float(np.hypot(*(p - b))))


def reference_vcm_weights(sd, pos, seg, light, heuristic: int, beta: float = 2.0,
                          radius: float = 0.01, n_light_paths: int | None = None,
                          connections=None, merging: bool = True, path: PathPdfs | None = None):
    """Weights of every connection s = 0 … k+1 and every merge at x_1 … x_{k−1} of the
    path, from the definitions: (w_conn [k+2], w_merge [k−1]).

    The merge's pdf from scratch: p_{M,i} = ℓ_r(x_i) · ∏_{j≤i} p→(x_j) · ∏_{j≥i} p←(x_j)
    (x_i sampled by both sub-paths, the light's landing within the kernel's support),
    with N_L samples per pixel sample (P unless ``n_light_paths``).  ``connections``
    [k+2] says which connections run (all by default); ``merging``, whether the merges do.
    ``path``: the path's densities, if at hand (a :class:`PathPdfs`, e.g. of a merge:
    :meth:`PathPdfs.merged_at`); else computed from pos, seg and light.
    """
    path = PathPdfs(sd, pos, seg, light) if path is None else path
    k = path.k
    P = sd.cam_pixels
    conn = techniques_of_length(k)
    merges = [Technique.merge(k, i) for i in range(1, k)]
    run = np.ones(k + 2, bool) if connections is None else np.asarray(connections, bool)
    n = [t.sample_count(P) for t in conn] + [t.sample_count(P, n_light_paths) for t in merges]
    p = [path.technique_pdf(s) if run[s] and path.can_sample(s) else 0.0 for s in range(k + 2)]
    for t in merges:
        i = t.vertex
        p.append(path.merge_pdf(i, radius) if merging and path.can_merge(i) else 0.0)
    n, p = np.array(n, float), np.array(p)
    able = p > 0
    if heuristic == NONE:
        w = np.ones(len(p))
    elif heuristic == UNIFORM:
        w = able / able.sum()
    elif heuristic == MAXIMUM:
        best = (n * p).max()
        top = able & (n * p >= best * (1.0 - 1e-12))   # ties: within a relative 1e-12
        w = top / top.sum()
    else:
        b = 1.0 if heuristic == BALANCE else beta
        q = np.where(able, (n * p) ** b, 0.0)
        w = q / q.sum()
    return w[:k + 2], w[k + 2:]
