"""The pdf that technique s assigns to a path equals the density with which s samples it.

MIS is only right if p_s(x̄) = ∏_{i<s} p→(x_i) ∏_{i≥s} p←(x_i) (flatland.reference.mis,
kernels/mis.py) is the density, in the product area measure dA(x_0) … dA(x_k), of the
paths that technique s actually builds from its sub-paths.  This is checked by Monte
Carlo on a binned path space, in small scenes where that space is 2D or 3D:

* (a) a segment light over a floor, a 1-pixel pinhole camera looking at the floor,
  k = 2: path space (x_0 on the light) × (x_1 on the floor), techniques s = 0, 1, 2;
  the floor diffuse, or glossy (exponent 20, so that s = 0 samples a non-diffuse
  lobe); and a thin-lens variant: path space (x_0, x_1, x_2 on the lens), every
  technique s = 0 … 3 (s = 3 is t = 0, the light sub-path entering the lens);
* (b) k = 3 with a light and two walls (floor B, wall A meeting at a corner),
  x_0 on the light, x_1 on A, x_2 on B: path space 3D, techniques s = 0 … 3 (the
  connections s = 1, 2 included), walls diffuse or both glossy (exponent 20).

For each technique, N sub-path pairs are drawn (``sample_technique_paths``, pixel 0;
with P = 1 the pixel is the whole field of view).  The paths it builds (value ≠ 0) with
the expected topology are histogrammed over the arc-length parameters of their
vertices on a domain D; the expected count of a bin is N ∫_bin p_s dA…dA, computed by
tensor Gauss–Legendre quadrature; one extra bin holds "no path, another topology, or
outside D", expecting N (1 − ∫_D p_s).  Pearson's χ² (flatland.testing.chi2_counts)
must give p > 1e-4.

D is chosen so that on it every path is buildable by every technique (no occlusion,
f > 0, inside the pixel for every lens point — checked at every quadrature node), so
the density of the built paths on D is exactly p_s there: the χ² sees any factor of
p_s that is wrong (a cosine, a distance, a sample count, a lobe normalisation).

For speed the quadrature evaluates p_s with a vectorised numpy re-implementation of
the same formulas (below); it is cross-checked against ``PathPdfs`` (the slow
reference) at random points of D and at sampled paths, to 1e-10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from flatland import Camera, Material, Scene, Shape, compile_scene
from flatland.kernels.diagnostics import sample_technique_paths
from flatland.kernels.scenedata import DIFFUSE, GLOSSY, THIN_LENS
from flatland.reference.mis import PathPdfs
from flatland.testing import chi2_counts

P_MIN = 1e-4
GLOSSY_E = 20.0


# --------------------------------------------------------------------------- scenes

def _mat(name, glossy):
    if glossy:
        return Material(name, type="glossy", albedo=0.8, exponent=GLOSSY_E)
    return Material(name, albedo=0.6)


def floor_scene(glossy=False, lens=False) -> Scene:
    """(a): lamp y = 1, x ∈ [0.8, 1.8] facing down; floor y = 0, x ∈ [−4, 4]; camera
    at (−1.2, 0.9) looking at the origin, fov 30°, 1 pixel (footprint x ≈ [−0.5, 1.04]).
    The camera rays never reach y = 1, so nothing occludes anything."""
    if lens:
        cam = Camera(position=(-1.2, 0.9), look_at=(0.0, 0.0), fov=30.0, pixels=1,
                     type="thin_lens", aperture=0.2, focus_distance=1.3)
    else:
        cam = Camera(position=(-1.2, 0.9), look_at=(0.0, 0.0), fov=30.0, pixels=1)
    return Scene(camera=cam,
                 materials={"floor": _mat("floor", glossy),
                            "lamp": Material("lamp", albedo=0.5, emission=1.0,
                                             emission_side="front")},
                 shapes=[Shape([(4.0, 0.0), (-4.0, 0.0)], "floor", name="floor"),
                         Shape([(0.8, 1.0), (1.8, 1.0)], "lamp", name="lamp")],
                 name="density_floor")


def corner_scene(glossy=False) -> Scene:
    """(b): wall A x = 2, y ∈ [0, 2] facing left, floor B y = 0, x ∈ [0, 2] facing up
    (one polyline, corner (2, 0)); lamp y = 2, x ∈ [0.2, 1.0] facing down; camera at
    (−0.3, 1) looking at (0.9, 0), fov 24°, 1 pixel (footprint x ≈ [0.49, 1.6])."""
    return Scene(camera=Camera(position=(-0.3, 1.0), look_at=(0.9, 0.0), fov=24.0, pixels=1),
                 materials={"A": _mat("A", glossy), "B": _mat("B", glossy),
                            "lamp": Material("lamp", albedo=0.5, emission=1.0,
                                             emission_side="front")},
                 shapes=[Shape([(2.0, 2.0), (2.0, 0.0), (0.0, 0.0)], ("A", "B"), name="walls"),
                         Shape([(0.2, 2.0), (1.0, 2.0)], "lamp", name="lamp")],
                 name="density_corner")


# ------------------------------------------------- p→, p← in numpy (same formulas)

def _dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _unit(p, q):
    d = q - p
    r = np.hypot(d[..., 0], d[..., 1])
    return d / r[..., None], r


def _log_norm(e):
    """log N_e, N_e = ∫ cos^e α dα over (−π/2, π/2) = √π Γ((e+1)/2) / Γ(e/2 + 1)."""
    return 0.5 * math.log(math.pi) + math.lgamma(0.5 * (e + 1)) - math.lgamma(0.5 * e + 1)


def _scatter(sd, seg, x, frm, to, what):
    """BSDF pdf (rad⁻¹) or value f_s at x on ``seg`` for wo toward frm, wi toward to."""
    m = sd.seg_mat[seg]
    n = sd.seg_n[seg]
    wo, _ = _unit(x, frm)
    wi, _ = _unit(x, to)
    co, ci = _dot(wo, n), _dot(wi, n)
    same = co * ci > 0
    if sd.mat_type[m] == DIFFUSE:
        val = 0.5 * np.abs(ci) if what == "pdf" else np.full(co.shape, 0.5 * sd.mat_albedo[m])
    elif sd.mat_type[m] == GLOSSY:
        e = sd.mat_exponent[m]
        mir = 2 * co[..., None] * n - wo
        h = 0.5 * ((mir - wi) ** 2).sum(-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            lc = np.where(h < 1, np.log1p(-np.minimum(h, 1 - 1e-300)), -np.inf)
        if what == "pdf":
            val = np.exp(e * lc - _log_norm(e))
        else:
            val = sd.mat_albedo[m] * np.exp(e * lc - _log_norm(e + 1))
    else:
        raise AssertionError("only diffuse and glossy here")
    return np.where(same, val, 0.0)


def np_path_pdfs(sd, X, segs, light):
    """p→(x_i), p←(x_i) [M, k+1] and the support of f (f > 0, x_{k−1} in the pixel).

    X [M, k+1, 2]: x_0 on the segment light ``light``, x_i on ``segs[i−1]``
    (1 ≤ i ≤ k−1), x_k the camera vertex (the pinhole, or a point of the lens).
    """
    M, K1, _ = X.shape
    k = K1 - 1
    lseg = sd.light_seg[light]
    lmat = sd.seg_mat[lseg]
    front, back = sd.mat_emit_front[lmat], sd.mat_emit_back[lmat]
    lens = sd.cam_type == THIN_LENS
    d, rgt = sd.cam_dir, sd.cam_right
    normals = [sd.seg_n[lseg]] + [sd.seg_n[s] for s in segs]

    def arrival(i, w):
        if i == k:
            return np.abs(_dot(w, d)) if lens else np.zeros(M)
        return np.abs(_dot(w, normals[i]))

    fwd = np.zeros((M, K1))
    rev = np.zeros((M, K1))
    support = np.ones(M, dtype=bool)
    # light end
    fwd[:, 0] = sd.light_prob[light] / sd.seg_len[lseg]
    w, r = _unit(X[:, 0], X[:, 1])
    c = _dot(w, normals[0])
    emits = ((c > 0) & (front > 0)) | ((c < 0) & (back > 0))
    fwd[:, 1] = np.where(emits, 0.5 * np.abs(c) / (front + back), 0.0) * arrival(1, w) / r
    support &= emits
    for i in range(2, K1):
        w, r = _unit(X[:, i - 1], X[:, i])
        fwd[:, i] = _scatter(sd, segs[i - 2], X[:, i - 1], X[:, i - 2], X[:, i], "pdf") \
            * arrival(i, w) / r
    # camera end
    rev[:, k] = 1.0 / sd.cam_aperture if lens else 1.0
    w, r = _unit(X[:, k], X[:, k - 1])
    c = _dot(w, d)
    with np.errstate(divide="ignore"):
        rev[:, k - 1] = np.where(c > 0, 1.0 / (sd.cam_du * c * c), 0.0) * arrival(k - 1, w) / r
    for i in range(k - 2, -1, -1):
        w, r = _unit(X[:, i + 1], X[:, i])
        rev[:, i] = _scatter(sd, segs[i], X[:, i + 1], X[:, i + 2], X[:, i], "pdf") \
            * arrival(i, w) / r
    # the measurement contribution's support: scattering and the pixel
    for i in range(1, k):
        support &= _scatter(sd, segs[i - 1], X[:, i], X[:, i - 1], X[:, i + 1], "f") > 0
    w_cam, _ = _unit(X[:, k], X[:, k - 1])
    u = _dot(w_cam, rgt) / _dot(w_cam, d)
    if lens:
        u = u + _dot(X[:, k] - sd.cam_pos, rgt) / sd.cam_focus
    support &= (_dot(w_cam, d) > 0) & (np.abs(u) < sd.cam_tan_half)
    return fwd, rev, support


def technique_pdf(fwd, rev, s):
    return np.prod(fwd[:, :s], axis=1) * np.prod(rev[:, s:], axis=1)


# --------------------------------------------------------------- the path space

@dataclass
class Dim:
    """One vertex's coordinate: arc length from seg_a on segment ``seg``, or the lens
    offset v along cam_right (seg = −1); the domain [lo, hi] cut into ``bins``."""
    seg: int
    lo: float
    hi: float
    bins: int

    def point(self, sd, t):
        if self.seg < 0:
            return sd.cam_pos + t[:, None] * sd.cam_right
        a, b = sd.seg_a[self.seg], sd.seg_b[self.seg]
        return a + t[:, None] * (b - a) / sd.seg_len[self.seg]

    def coord(self, sd, X):
        if self.seg < 0:
            return _dot(X - sd.cam_pos, sd.cam_right)
        a, b = sd.seg_a[self.seg], sd.seg_b[self.seg]
        return _dot(X - a, b - a) / sd.seg_len[self.seg]

    @property
    def edges(self):
        return np.linspace(self.lo, self.hi, self.bins + 1)


def floor_footprint(sd, v_values, floor_seg):
    """Arc-length interval of the floor (y = 0) seen through the pixel from every lens
    offset v (the intersection over v; v = 0 for a pinhole)."""
    lo, hi = -math.inf, math.inf
    c, d, r = sd.cam_pos, sd.cam_dir, sd.cam_right
    F = sd.cam_focus if sd.cam_type == THIN_LENS else 1.0
    for v in v_values:
        l = c + v * r
        xs = []
        for u in (-sd.cam_tan_half, sd.cam_tan_half):
            q = c + F * (d + u * r)
            w = q - l
            t = -l[1] / w[1]
            assert t > 0
            xs.append(Dim(floor_seg, 0, 0, 1).coord(sd, (l + t * w)[None])[0])
        lo, hi = max(lo, min(xs)), min(hi, max(xs))
    return lo, hi


def path_space(sd, dims, pinhole):
    """Points of the path space: a function from coordinate arrays to X [M, k+1, 2]."""
    def build(coords):
        pts = [dim.point(sd, t) for dim, t in zip(dims, coords)]
        if pinhole:
            pts.append(np.broadcast_to(sd.cam_pos, pts[0].shape))
        return np.stack(pts, axis=1)
    return build


def expected_fractions(sd, dims, build, segs, light, s, q):
    """∫_bin p_s over every bin of the tensor grid, by q-point Gauss–Legendre per bin."""
    x, w = np.polynomial.legendre.leggauss(q)
    axes, wts = [], []
    for dim in dims:
        e = dim.edges
        half = 0.5 * (e[1:] - e[:-1])
        mid = 0.5 * (e[1:] + e[:-1])
        axes.append((mid[:, None] + half[:, None] * x).ravel())
        wts.append((half[:, None] * w).ravel())
    grids = np.meshgrid(*axes, indexing="ij")
    coords = [g.ravel() for g in grids]
    fwd, rev, support = np_path_pdfs(sd, build(coords), segs, light)
    assert support.all(), "the domain must lie inside the support of f"
    p = technique_pdf(fwd, rev, s).reshape(grids[0].shape)
    # weights: outer product, then sum the q nodes of each bin
    W = wts[0]
    for wt in wts[1:]:
        W = np.multiply.outer(W, wt)
    pw = p * W
    shape = []
    for dim in dims:
        shape += [dim.bins, q]
    pw = pw.reshape(shape)
    return pw.sum(axis=tuple(range(1, 2 * len(dims), 2)))


def observed_counts(sd, dims, sampled, s, segs, light):
    """Histogram of technique s's paths with the expected topology, and the rest."""
    pos, seg, value, lights = sampled
    n = value.shape[0]
    k = pos.shape[2] - 1
    keep = value[:, s] != 0
    keep &= lights[:, s] == light
    keep &= seg[:, s, 0] == sd.light_seg[light]
    for i, sg in enumerate(segs, start=1):
        keep &= seg[:, s, i] == sg
    keep &= seg[:, s, k] == -1          # x_k: the pinhole or a point of the lens
    X = pos[keep, s]
    coords = np.stack([dim.coord(sd, X[:, i]) for i, dim in enumerate(dims)], axis=1)
    counts, _ = np.histogramdd(coords, bins=[dim.edges for dim in dims])
    return counts, n - counts.sum(), X


# ------------------------------------------------------------------------ the cases

def case(name):
    """(scene, sd, dims, segs, light, pinhole, k, techniques, N) of a named case."""
    glossy = "glossy" in name
    if name.startswith("floor"):
        lens = "lens" in name
        scene = floor_scene(glossy=glossy, lens=lens)
        sd = compile_scene(scene)
        floor, lamp = 0, 1
        light = int(sd.seg_light[lamp])
        vs = np.linspace(-0.5, 0.5, 3) * sd.cam_aperture if lens else [0.0]
        lo, hi = floor_footprint(sd, vs, floor)
        dims = [Dim(lamp, 0.0, sd.seg_len[lamp], 8 if lens else 12),
                Dim(floor, lo, hi, 8 if lens else 12)]
        if lens:
            dims.append(Dim(-1, -0.5 * sd.cam_aperture, 0.5 * sd.cam_aperture, 3))
        techniques = [0, 1, 2, 3] if lens else [0, 1, 2]
        N = 250_000 if lens else 150_000
        return scene, sd, dims, [floor], light, not lens, 2, techniques, N
    scene = corner_scene(glossy=glossy)
    sd = compile_scene(scene)
    A, B, lamp = 0, 1, 2
    light = int(sd.seg_light[lamp])
    lo, hi = floor_footprint(sd, [0.0], B)
    # wall A from y = 2 down to y = 0.25: away from the corner, where p_s ~ 1/r
    dims = [Dim(lamp, 0.0, sd.seg_len[lamp], 4), Dim(A, 0.0, 1.75, 5), Dim(B, lo, hi, 5)]
    return scene, sd, dims, [A, B], light, True, 3, [0, 1, 2, 3], 200_000


CASES = ["floor-diffuse", "floor-glossy", "floor-lens", "corner-diffuse", "corner-glossy"]
SEEDS = {n: 101 + i for i, n in enumerate(CASES)}


# the two slowest run in CI's slow suite; the README's test command keeps three
HEAVY = {"floor-lens", "corner-glossy"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in HEAVY else n
                                  for n in CASES])
def test_technique_pdf_is_the_sampling_density(name):
    scene, sd, dims, segs, light, pinhole, k, techniques, N = case(name)
    build = path_space(sd, dims, pinhole)
    pos, seg, value, _, lights, _, _ = sample_technique_paths(sd, k, 0, SEEDS[name], N, 0, 2.0)
    rng = np.random.default_rng(5)

    # the numpy formulas against the slow reference, at random points of the domain
    coords = [rng.uniform(dim.lo, dim.hi, 40) for dim in dims]
    X = build(coords)
    fwd, rev, support = np_path_pdfs(sd, X, segs, light)
    assert support.all()
    for i in range(len(X)):
        ref = PathPdfs(sd, X[i], [-1] + list(segs) + [-1], light)
        np.testing.assert_allclose(fwd[i], ref.fwd, rtol=1e-10, atol=0)
        np.testing.assert_allclose(rev[i], ref.rev, rtol=1e-10, atol=0)
        for s in range(k + 2):
            assert technique_pdf(fwd[i:i + 1], rev[i:i + 1], s)[0] == \
                pytest.approx(ref.technique_pdf(s), rel=1e-10)

    report = []
    for s in techniques:
        obs, other, Xs = observed_counts(sd, dims, (pos, seg, value, lights), s, segs, light)
        assert len(Xs) > 1000, f"{name} s={s}: only {len(Xs)} paths of the topology"
        # ... and at paths technique s really built
        f2, r2, _ = np_path_pdfs(sd, Xs[:20], segs, light)
        for i in range(len(f2)):
            ref = PathPdfs(sd, Xs[i], [-1] + list(segs) + [-1], light)
            np.testing.assert_allclose(f2[i], ref.fwd, rtol=1e-10)
            np.testing.assert_allclose(r2[i], ref.rev, rtol=1e-10)
        q = 8
        frac = expected_fractions(sd, dims, build, segs, light, s, q)
        coarse = expected_fractions(sd, dims, build, segs, light, s, q // 2)
        # the quadrature is converged far below the counting noise
        assert np.all(N * np.abs(frac - coarse) < 0.05 * np.sqrt(N * frac + 1.0)), \
            f"{name} s={s}: quadrature not converged"
        expected = N * frac.ravel()
        res = chi2_counts(np.append(obs.ravel(), other), np.append(expected, N - expected.sum()))
        # the total on D, binomial: more sensitive to a global factor than the χ²
        mass = frac.sum()
        z = (obs.sum() - N * mass) / math.sqrt(max(N * mass * (1 - mass), 1.0))
        report.append(f"s={s}: {int(obs.sum())} paths on D, ∫_D p_s = {mass:.4f} "
                      f"(observed {obs.sum() / N:.4f}, z = {z:+.2f}), {res}")
        assert res.p_value > P_MIN, f"{name} s={s}: {res}\n" + "\n".join(report)
        assert abs(z) < 4, f"{name} s={s}: total on D off by z = {z:.2f}\n" + "\n".join(report)
    print(f"\n{name}\n  " + "\n  ".join(report))
