"""Numerical stability at the extremes: no NaN or Inf anywhere, and sensible values.

* Connection edges down to 1e-12 of the scene size.  On explicitly constructed paths
  through a corner whose connection edge shrinks 1e-1 → 1e-12: the kernels' connection
  factor equals f_s G f_s from the formulas, the fast MIS weights (kernels/mis.py, on
  sub-path arrays built from the path) equal the slow reference, the weight of the
  short ("VPL-like") connection goes to 0 and its MIS-weighted contribution stays
  bounded.  Renders of a 1 × 2e-12 slot (a furnace: exact answer Le ρ^(k−1)) and of a
  corner with the camera and a lamp within 1e-12 of the corner.
* Grazing angles: a camera looking along a floor at 5e-5 and 5e-10 rad, lamps at grazing
  incidence (diffuse floor against quadrature; glossy floor).
* Glossy exponents 1e6 and 1e7 in the glossy-plates scene: finite, weights in [0, 1], fast weights
  equal to the reference, and the image equal to its e → ∞ limit (a mirror of
  reflectance ρ|cos θ|, integrated here by ray casting).
* A segment light shrinking at constant power (lengths 1e-1 … 1e-9), and a polygonal
  light shrinking toward the point light it becomes (radius 1e-8).
* Paths of length 32 and 64 in the furnace: Le ρ^(k−1).
* Scene scale 10^±6 (the furnace; the Cornell box against quadrature), dielectric
  interfaces of ior 1.0001 and 4 from both sides against Fresnel, and a furnace of
  10^6 segments.
Every heuristic at every extreme.  Tolerances are 4 standard errors (the renderer's
keep σ to the precision of the samples, kernels/moments.py, also for estimates that are
deterministic to ~1e-10), with one documented addition, a measured or computed quantity
rather than a fudge factor: where a technique's share of a pixel rests on events of
probability ~1e-9 per sample, that share as measured in the run
(``assert_matches_but_rare``) or, for the uniform heuristic, as computed exactly.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flatland import Camera, Material, PointLight, Scene, Shape, compile_scene, load_scene
from flatland.kernels import subpath as sp
from flatland.kernels.diagnostics import sample_technique_paths
from flatland.kernels.mis import HEURISTICS, mis_weight
from flatland.kernels.scenedata import GLOSSY
from flatland.kernels.techniques import connection
from flatland.reference.mis import PathPdfs, reference_weights
from flatland.reference.furnace import furnace_value
from flatland.reference.quadrature import quadrature_image_with_error
from flatland.integrators.bpt import render_bpt
from flatland.testing import chi2_sf, z_score

HEURISTIC_NAMES = list(HEURISTICS)          # balance, power, max, uniform, none
Z_MAX = 4.0
P_MIN = 1e-4


# --------------------------------------------------------------------- helpers

def assert_sane(bpt, where):
    """Every array finite; estimates ≥ 0; weights in [0, 1]; image = Σ_s weighted."""
    for r in bpt.lengths:
        at = f"{where} k={r.length}"
        for name in ("unweighted", "unweighted_stderr", "weighted", "weighted_stderr",
                     "image", "image_stderr", "weights", "shares"):
            a = getattr(r, name)
            assert np.all(np.isfinite(a)), f"{at}: non-finite {name}: {a}"
        for name in ("unweighted", "unweighted_stderr", "weighted", "weighted_stderr",
                     "image", "image_stderr"):
            assert np.all(getattr(r, name) >= 0), f"{at}: negative {name}"
        w = r.weights
        assert np.all((w >= 0) & (w <= 1 + 1e-12)), f"{at}: weights outside [0, 1]: {w}"
        assert not r.unweighted[~r.can_sample].any(), f"{at}: an impossible technique is non-zero"
        np.testing.assert_allclose(r.image, r.weighted.sum(axis=0), rtol=1e-9,
                                   atol=1e-300, err_msg=at)
    assert np.all(np.isfinite(bpt.image)) and np.all(np.isfinite(bpt.image_stderr)), where
    np.testing.assert_allclose(bpt.image, sum(r.image for r in bpt.lengths), rtol=1e-9,
                               atol=1e-300, err_msg=where)


def assert_matches(image, err, ref, ref_err, where):
    """The pixel mean within 4σ, and the per-pixel z² against χ²_P (pixels with σ > 0)."""
    image, err = np.asarray(image, float), np.asarray(err, float)
    ref = np.broadcast_to(np.asarray(ref, float), image.shape)
    ref_err = np.broadcast_to(np.asarray(ref_err, float), image.shape)
    P = len(image)
    sigma = np.sqrt(err ** 2 + ref_err ** 2)
    z_mean = float(z_score(image.mean(), ref.mean(), math.sqrt((sigma ** 2).sum()) / P))
    assert abs(z_mean) < Z_MAX, \
        f"{where}: mean {image.mean():.8g} vs {ref.mean():.8g}, z = {z_mean:.2f}"
    varied = sigma > 0
    if varied.sum() >= 2:
        z = (image[varied] - ref[varied]) / sigma[varied]
        p = chi2_sf(float((z ** 2).sum()), int(varied.sum()))
        assert p > P_MIN, f"{where}: per-pixel χ² = {(z ** 2).sum():.1f} on {varied.sum()}, p = {p:.2g}"
    return z_mean


# ============================================ 1. connection edges down to 1e-9

RHO, LE = 0.7, 2.0


def corner_scene(d=None, far=True, pixels=8):
    """Floor (1,0)→(0,0) and wall (0,0)→(0,1), one polyline, fronts into the quadrant.

    ``d`` set: a lamp (1d, 4d)–(3d, 4d), both sides, and the camera at (3d, 2d) looking at
    the corner; ``far``: a lamp (0.3, 1)–(0.7, 1) facing down.  d = None: only the far
    lamp, the camera at (1.5, 1.2) looking at the corner.
    """
    mats = {"wall": Material("wall", albedo=RHO),
            "near": Material("near", albedo=0.0, emission=1.0),
            "far": Material("far", albedo=0.0, emission=LE, emission_side="front")}
    shapes = [Shape([(1.0, 0.0), (0.0, 0.0), (0.0, 1.0)], "wall", name="corner")]
    if far:
        shapes.append(Shape([(0.3, 1.0), (0.7, 1.0)], "far", name="far lamp"))
    if d is None:
        cam = Camera(position=(1.5, 1.2), look_at=(0.0, 0.0), fov=60.0, pixels=pixels)
    else:
        shapes.append(Shape([(1 * d, 4 * d), (3 * d, 4 * d)], "near", name="near lamp"))
        cam = Camera(position=(3 * d, 2 * d), look_at=(0.0, 0.0), fov=90.0, pixels=pixels)
    return Scene(camera=cam, materials=mats, shapes=shapes, name=f"corner d={d}")


FLOOR, WALL, FAR = 0, 1, 2


def _G(p, q, n_p, n_q):
    w = q - p
    r = math.hypot(*w)
    w = w / r
    return abs(w @ n_p) * abs(w @ n_q) / r


def corner_path(sd, r):
    """x0 on the far lamp, x1 on the wall and x2 on the floor, both r/√2 from the corner
    (connection edge x1x2 of length r, 45° at both ends), x3 the pinhole."""
    a = r / math.sqrt(2)
    X = np.array([[0.5, 1.0], [0.0, a], [a, 0.0], list(sd.cam_pos)])
    return X, np.array([FAR, WALL, FLOOR, -1]), int(sd.seg_light[FAR])


def measurement(sd, X):
    """f_j(x̄) = Le G01 f_s G12 f_s G23 W_e, from docs/conventions.md."""
    n = [sd.seg_n[FAR], sd.seg_n[WALL], sd.seg_n[FLOOR], sd.cam_dir]
    w = (X[2] - X[3]) / np.linalg.norm(X[2] - X[3])
    we = 1.0 / (sd.cam_du * (w @ sd.cam_dir) ** 3)
    return (LE * _G(X[0], X[1], n[0], n[1]) * RHO / 2 * _G(X[1], X[2], n[1], n[2]) * RHO / 2
            * _G(X[2], X[3], n[2], n[3]) * we)


def connection_factor(sd, X, s):
    """c_{s,t} = (Le or f_s) G(x_{s−1} ↔ x_s) (f_s or W_e) from the formulas (k = 3)."""
    n = [sd.seg_n[FAR], sd.seg_n[WALL], sd.seg_n[FLOOR], sd.cam_dir]
    light_end = LE if s == 1 else RHO / 2
    if s == 3:
        w = (X[2] - X[3]) / np.linalg.norm(X[2] - X[3])
        camera_end = 1.0 / (sd.cam_du * (w @ sd.cam_dir) ** 3)
    else:
        camera_end = RHO / 2
    return light_end * _G(X[s - 1], X[s], n[s - 1], n[s]) * camera_end


def subpaths_from_path(sd, X, seg, light, s, path):
    """Sub-path arrays (as the walks record them) for technique s of the path X.

    Light vertices y_i = x_i (i < s), camera vertices z_j = x_{k−j} (j < t), with the
    p→ / p← recorded from ``path`` (PathPdfs); the connection-dependent ones are
    recomputed by the MIS code anyway.
    """
    k = len(X) - 1
    t = k + 1 - s
    Lf, Li = sp.new_subpath(k + 1)
    Cf, Ci = sp.new_subpath(k + 1)

    def fill(vf, vi, row, i, prev, kind, pdf_fwd, pdf_rev):
        vf[row, sp.F_PX], vf[row, sp.F_PY] = X[i]
        vf[row, sp.F_NX], vf[row, sp.F_NY] = path.normal(i)
        if prev is not None:
            w = (X[prev] - X[i]) / np.linalg.norm(X[prev] - X[i])
            vf[row, sp.F_WX], vf[row, sp.F_WY] = w
        vf[row, sp.F_PDF_AREA_FWD], vf[row, sp.F_PDF_AREA_REV] = pdf_fwd, pdf_rev
        vi[row, sp.I_KIND] = kind
        vi[row, sp.I_SEG] = seg[i]
        vi[row, sp.I_MAT] = sd.seg_mat[seg[i]] if seg[i] >= 0 else -1
        vi[row, sp.I_LIGHT] = light if kind == sp.LIGHT_VERTEX else (
            sd.seg_light[seg[i]] if seg[i] >= 0 else -1)
        vi[row, sp.I_DELTA] = 0

    for i in range(s):
        fill(Lf, Li, i, i, i - 1 if i > 0 else None,
             sp.LIGHT_VERTEX if i == 0 else sp.SURFACE_VERTEX, path.fwd[i], path.rev[i])
    for j in range(t):
        i = k - j
        fill(Cf, Ci, j, i, i + 1 if j > 0 else None,
             sp.CAMERA_VERTEX if j == 0 else sp.SURFACE_VERTEX, path.rev[i], path.fwd[i])
    return Lf, Li, Cf, Ci


def fast_weight(sd, X, seg, light, s, path, heuristic, beta=2.0):
    k = len(X) - 1
    Lf, Li, Cf, Ci = subpaths_from_path(sd, X, seg, light, s, path)
    S = k + 2
    lf = np.zeros((k + 1, sp.NL))
    enabled = np.ones(S, dtype=bool)                   # every technique in use
    return mis_weight(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled, np.zeros(S),
                      np.zeros(S), np.zeros(S, dtype=np.int64), np.zeros(S),
                      np.zeros(S, dtype=bool))


EDGES = [10.0 ** -e for e in range(1, 13)]          # 1e-1 … 1e-12


def test_short_connection_edge_weights_vanish_and_contribution_stays_bounded():
    """f is computed from the formulas (f_s G f_s with G = cos cos / r, W_e = 1/(Δu cos³));
    the kernels' ``connection`` on constructed vertex arrays must give the same c_{s,t}."""
    sd = compile_scene(corner_scene())
    k, s_vpl = 3, 2                                   # the connection x1 x2 is technique 2
    rows = {h: [] for h in HEURISTIC_NAMES}
    for r in EDGES:
        X, seg, light = corner_path(sd, r)
        path = PathPdfs(sd, X, seg, light)
        f = measurement(sd, X)
        assert np.isfinite(f) and f > 0
        for s in range(1, k + 1):
            Lf, Li, Cf, Ci = subpaths_from_path(sd, X, seg, light, s, path)
            c, _ = connection(sd, Lf, Li, s, Cf, Ci, k + 1 - s)
            assert c == pytest.approx(connection_factor(sd, X, s), rel=1e-9), f"r={r} s={s}"
        p = np.array([path.technique_pdf(s) for s in range(k + 2)])
        assert np.all(np.isfinite(p))
        for h, code in HEURISTICS.items():
            ref = reference_weights(sd, X, seg, light, code, 2.0)
            assert np.all(np.isfinite(ref)) and np.all((ref >= 0) & (ref <= 1)), (r, h, ref)
            for s in range(k + 2):
                if s in (0, k + 1):
                    continue        # no sub-path arrays for these here (pinhole: t = 0 is 0)
                fw = fast_weight(sd, X, seg, light, s, path, code)
                assert fw == pytest.approx(ref[s], rel=1e-9, abs=1e-300), f"r={r} {h} s={s}"
            contribution = ref[s_vpl] * f / p[s_vpl]
            assert np.isfinite(contribution)
            rows[h].append((r, ref[s_vpl], contribution))
    lines = [f"{h:8s} " + "  ".join(f"r={r:.0e}: w={w:.2e} wf/p={c:.4e}" for r, w, c in rows[h][::4])
             for h in HEURISTIC_NAMES]
    msg = "\n".join(lines)
    for h in ("balance", "power", "max"):
        r_, w, c = (np.array(col) for col in zip(*rows[h]))
        assert np.all(np.diff(w) <= 0), f"{h}: weight not decreasing\n{msg}"
        assert w[-1] < {"balance": 1e-8, "power": 1e-16, "max": 1e-300}[h], msg
        bound = 2 * max(c[0], c[-1], 1e-300)
        assert np.all(c <= bound), f"{h}: contribution not bounded\n{msg}"
    # balance: w·f/p = f / Σ n_i p_i has a finite, non-zero limit
    c = np.array([row[2] for row in rows["balance"]])
    assert c[-1] > 0 and abs(c[-1] / c[-2] - 1) < 1e-6, msg
    # power: ∝ r
    c = np.array([row[2] for row in rows["power"]])
    assert c[-1] < 1e-6 * c[0], msg
    # uniform / none do not damp the connection: its contribution grows like 1/r (finite)
    c = np.array([row[2] for row in rows["uniform"]])
    assert c[-1] / c[0] == pytest.approx(EDGES[0] / EDGES[-1], rel=0.05), msg
    print("\n" + msg)


def slot_scene(gap=1e-9, pixels=8):
    """A closed 1 × gap rectangle, every side emitting Le = 1 with ρ = 0.5 (a furnace);
    the camera in the middle of the slot, looking along it."""
    return Scene(camera=Camera(position=(0.5, gap / 2), look_at=(1.0, gap / 2), fov=90.0,
                               pixels=pixels),
                 materials={"f": Material("f", albedo=0.5, emission=1.0)},
                 shapes=[Shape([(0, 0), (1, 0), (1, gap), (0, gap)], "f", closed=True)],
                 name="slot")


def rare_share(r, good):
    """unweighted − weighted of technique ``good``, per pixel: the part of the image that
    the heuristic entrusts to the *other* techniques on the paths ``good`` samples.

    In the extreme scenes below the other techniques find those paths only with
    probability ~1e-9 per sample: unbiased, but over a finite run their share is, with
    overwhelming probability, simply missing, and the sample standard error cannot
    know it (it only sees the events that happened).  This measured share is the
    window a correct renderer may fall short by; the tests also require it to be tiny.
    """
    return np.maximum(r.unweighted[good] - r.weighted[good], 0.0)


def assert_matches_but_rare(r, ref, ref_err, good, max_share, where):
    share = rare_share(r, good)
    ref = np.broadcast_to(np.asarray(ref, float), r.image.shape)
    assert np.all(share <= max_share * ref), f"{where}: rare share {share / ref} too large"
    sigma = np.sqrt(r.image_stderr ** 2 + np.asarray(ref_err, float) ** 2)
    lo = ref - share - Z_MAX * sigma
    hi = ref + Z_MAX * sigma
    assert np.all((r.image >= lo) & (r.image <= hi)), \
        (f"{where}: image {r.image} outside [ref − share − 4σ, ref + 4σ]; ref {ref}, "
         f"share/ref {share / ref}, σ/ref {sigma / ref}")


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
def test_slot_furnace_with_a_gap_of_2e_12(mis):
    """Every vertex is within ~1e-9 of the next: still a furnace.  s = 0 is exact in a
    furnace (Le ρ^(k−1) to rounding); the other techniques see the slot's short edges
    (and light tracing its camera) only with probability ~1e-9 per sample.  So: s = 0
    exact; the combined image within 4σ of Le ρ^(k−1), short by at most the share the
    heuristic gives the others on s = 0's paths (balance: ~3e-7 of the value; power
    and max: ~0).  The uniform and 'none' combinations give that share a fixed
    1/(k+1) and k/(k+1) of the value, so for them only finiteness is checked."""
    scene = slot_scene(2e-12)
    bpt = render_bpt(scene, 2, 4, spp=256, seed=11, mis=mis)
    assert_sane(bpt, f"slot {mis}")
    for r in bpt.lengths:
        ref = furnace_value(0.5, 1.0, r.length)
        np.testing.assert_allclose(r.unweighted[0], ref, rtol=1e-12)
        np.testing.assert_allclose(r.unweighted_stderr[0], 0.0, atol=1e-12 * ref)
        if mis in ("balance", "power", "max"):
            assert_matches_but_rare(r, ref, 0.0, 0, 1e-5, f"slot {mis} k={r.length}")


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
@pytest.mark.parametrize("d", [1e-9, 1e-12])
def test_corner_within_d(mis, d):
    """Camera and a lamp within d of a corner, a far lamp at distance 1.  k = 2 against
    the quadrature (d = 1e-9: the quadrature's own ray offsets, 1e-9 of the scene, do
    not resolve a scene of features 1e-12), k = 2 … 4 against the scene scaled by 1/d."""
    bpt = render_bpt(corner_scene(d, far=True), 2, 4, spp=256, seed=12, mis=mis)
    assert_sane(bpt, f"corner+far {mis}")
    near = corner_scene(d, far=False)
    bpt = render_bpt(near, 2, 4, spp=512, seed=13, mis=mis)
    assert_sane(bpt, f"corner {mis}")
    if mis == "none":
        return
    if d >= 1e-9:
        q, qerr = quadrature_image_with_error(near, 2)
        r2 = bpt.by_length(2)
        assert_matches(r2.image, r2.image_stderr, q, qerr, f"corner {mis} k=2 vs quadrature")
    # k = 2 … 4 against the same scene scaled by 1/d (segment lights: the same image)
    big = render_bpt(near.scaled(1 / d), 2, 4, spp=512, seed=14, mis=mis)
    assert_sane(big, f"corner×{1 / d:g} {mis}")
    for r in bpt.lengths:
        b = big.by_length(r.length)
        assert_matches(r.image, r.image_stderr, b.image, b.image_stderr,
                       f"corner {mis} k={r.length} vs scaled by {1 / d:g}")


def test_fast_weights_equal_reference_within_1e_12_of_a_corner():
    sd = compile_scene(corner_scene(1e-12, far=True))
    checked = 0
    for k in (2, 3):
        for h, code in HEURISTICS.items():
            pos, seg, value, _, light, _, wall = sample_technique_paths(sd, k, 3, 21, 150, code, 2.0)
            for i, s in list(zip(*np.nonzero(value)))[:60]:
                ref = reference_weights(sd, pos[i, s], seg[i, s], light[i, s], code, 2.0)
                assert np.all(np.isfinite(wall[i, s])) and np.isfinite(value[i, s])
                assert np.allclose(wall[i, s], ref, rtol=1e-9, atol=1e-12), (k, h, s, pos[i, s])
                checked += 1
    assert checked > 200


# ========================================================== 2. grazing angles

def grazing_scene(glossy=False, h=1e-4):
    """A long floor y = 0; the camera h above it looks at (1, 0) with a fov of 20·h
    degrees (h = 1e-4: rays 3e-5 … 7e-5 rad below the horizon; h = 1e-9: 3e-10 … 7e-10
    rad; either way they hit x ≈ 0.5 … 2.1); a vertical lamp at x = 5, y ∈ [h, 2h]
    facing the camera side, and a point light 0.01·h above the floor behind the camera:
    all light arrives within ~h/3 rad of tangent.  Both have power 2π, so that each is
    chosen half the time (light selection ∝ power)."""
    floor = (Material("floor", type="glossy", albedo=0.8, exponent=50.0) if glossy
             else Material("floor", albedo=0.7))
    return Scene(camera=Camera(position=(-1.0, h), look_at=(1.0, 0.0), fov=20 * h, pixels=8),
                 materials={"floor": floor,
                            "lamp": Material("lamp", albedo=0.0, emission=math.pi / h,
                                             emission_side="front")},
                 shapes=[Shape([(10.0, 0.0), (-2.0, 0.0)], "floor", name="floor"),
                         Shape([(5.0, 2 * h), (5.0, h)], "lamp", name="lamp")],
                 lights=[PointLight((-3.0, 0.01 * h), 1.0)], name=f"grazing h={h:g}")


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
@pytest.mark.parametrize("h", [1e-4, 1e-9])
def test_grazing(mis, h):
    """Finite everywhere; the diffuse k = 2 image against quadrature.  Only s = 1 can
    sample these paths in practice (a cosine-sampled ray at 5e-5 rad from tangent does
    not find a 1e-4 lamp, a light path does not find a 0.002° footprint): balance,
    power and max give s = 0 and light tracing shares ≤ 1e-8; uniform gives them a
    fixed 1/2 (point light: s = 1, 2 can sample) or 2/3 (lamp: s = 0, 1, 2), so its
    image is q_point/2 + q_lamp/3 as long as s = 0 and s = 2 built nothing."""
    diffuse = grazing_scene(h=h)
    bpt = render_bpt(diffuse, 1, 4, spp=512, seed=31, mis=mis)
    assert_sane(bpt, f"grazing diffuse {mis}")
    assert bpt.by_length(2).image.min() > 0
    if mis != "none":
        r = bpt.by_length(2)
        q, qerr = quadrature_image_with_error(diffuse, 2)
        if mis == "uniform":
            assert not r.unweighted[0].any() and not r.unweighted[2].any()
            lamp_only = replace(diffuse, lights=[])
            point_only = replace(diffuse, shapes=diffuse.shapes[:1])
            q_l, e_l = quadrature_image_with_error(lamp_only, 2)
            q_p, e_p = quadrature_image_with_error(point_only, 2)
            np.testing.assert_allclose(q_l + q_p, q, rtol=1e-9)
            q, qerr = q_p / 2 + q_l / 3, e_p / 2 + e_l / 3
        assert_matches(r.image, r.image_stderr, q, qerr, f"grazing diffuse {mis} k=2")
    glossy = render_bpt(grazing_scene(glossy=True, h=h), 1, 4, spp=512, seed=32, mis=mis)
    assert_sane(glossy, f"grazing glossy {mis}")
    assert glossy.by_length(2).image.min() > 0


# ==================================================== 3. glossy exponent 1e6

def plates(exponent=1e6, backdrop=None, pixels=32):
    scene = load_scene("glossy_plates").with_camera(pixels=pixels)
    mats = {}
    for n, m in scene.materials.items():
        if m.type == "glossy":
            m = replace(m, exponent=exponent)
        elif backdrop is not None and m.emission == 0:
            m = replace(m, albedo=backdrop)
        mats[n] = m
    return replace(scene, materials=mats, name=f"glossy_plates e={exponent:g}")


def _log_norm(e):
    return 0.5 * math.log(math.pi) + math.lgamma(0.5 * (e + 1)) - math.lgamma(0.5 * e + 1)


def mirror_limit_image(scene, n_u=4000):
    """k = 2 image of glossy plates (black backdrop) as e → ∞: the lobe becomes a
    mirror of reflectance ρ |cos θ| N_e / N_{e+1}; midpoint rule over u, numpy ray casting."""
    sd = compile_scene(scene)
    cam = scene.camera
    a, b, n = sd.seg_a, sd.seg_b, sd.seg_n

    def cast(o, w, exclude):
        best = np.full(len(o), np.inf)
        hit = np.full(len(o), -1)
        for j in range(len(a)):
            e = b[j] - a[j]
            den = w[:, 0] * e[1] - w[:, 1] * e[0]
            ao = a[j] - o
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (ao[:, 0] * e[1] - ao[:, 1] * e[0]) / den
                s = (ao[:, 0] * w[:, 1] - ao[:, 1] * w[:, 0]) / den
            ok = (den != 0) & (t > 1e-12) & (s >= 0) & (s <= 1) & (exclude != j) & (t < best)
            best = np.where(ok, t, best)
            hit = np.where(ok, j, hit)
        return hit, best

    P = cam.pixels
    u = -cam.tan_half + (np.arange(P * n_u) + 0.5) * cam.pixel_width / n_u
    w = cam.direction[None] + u[:, None] * cam.right[None]
    w /= np.hypot(w[:, 0], w[:, 1])[:, None]
    o = np.broadcast_to(np.asarray(cam.position, float), w.shape)
    s1, t1 = cast(o, w, np.full(len(w), -1))
    value = np.zeros(len(w))
    m = s1 >= 0
    glossy = np.zeros(len(w), bool)
    glossy[m] = sd.mat_type[sd.seg_mat[s1[m]]] == GLOSSY
    idx = np.nonzero(glossy)[0]
    x = o[idx] + t1[idx, None] * w[idx]
    nn = n[s1[idx]]
    c = np.sum(w[idx] * nn, axis=1)
    mdir = w[idx] - 2 * c[:, None] * nn
    s2, _ = cast(x, mdir, s1[idx])
    mat2 = np.where(s2 >= 0, sd.seg_mat[np.maximum(s2, 0)], 0)
    le = sd.mat_emission[mat2]
    facing = np.sum(-mdir * n[np.maximum(s2, 0)], axis=1)      # light's normal · (light → x)
    emits = np.where(facing > 0, sd.mat_emit_front[mat2], sd.mat_emit_back[mat2])
    mat1 = sd.seg_mat[s1[idx]]
    e = sd.mat_exponent[mat1]
    ratio = np.exp(np.array([_log_norm(v) - _log_norm(v + 1) for v in e]))
    value[idx] = np.where(s2 >= 0, sd.mat_albedo[mat1] * np.abs(c) * ratio * le * emits, 0.0)
    return value.reshape(P, n_u).mean(axis=1)


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
def test_glossy_exponent_1e6(mis):
    bpt = render_bpt(plates(1e6), 2, 3, spp=256, seed=41, mis=mis)
    assert_sane(bpt, f"plates e=1e6 {mis}")
    assert bpt.by_length(2).image.sum() > 0
    if mis == "none":
        return
    # the e → ∞ limit (black backdrop, so k = 2 is lamp → plate → camera only); the
    # blur of a 1e-3 rad lobe moves light between pixels but conserves the pixel mean to
    # O(1/e): compare the mean
    black = plates(1e6, backdrop=0.0)
    r = render_bpt(black, 2, 2, spp=2048, seed=42, mis=mis).lengths[0]
    ref = mirror_limit_image(black)
    P = len(ref)
    z = float(z_score(r.image.mean(), ref.mean(), math.sqrt((r.image_stderr ** 2).sum()) / P))
    assert abs(z) < Z_MAX, f"{mis}: mean {r.image.mean():.6g} vs e→∞ limit {ref.mean():.6g}, z = {z:.2f}"


def test_glossy_exponent_1e6_fast_weights_equal_reference():
    sd = compile_scene(plates(1e6))
    checked = 0
    for k in (2, 3):
        for pixel in (4, 12, 20, 28):
            for h, code in HEURISTICS.items():
                pos, seg, value, _, light, _, wall = sample_technique_paths(sd, k, pixel, 43, 80,
                                                                            code, 2.0)
                for i, s in list(zip(*np.nonzero(value)))[:15]:
                    ref = reference_weights(sd, pos[i, s], seg[i, s], light[i, s], code, 2.0)
                    assert np.all((wall[i, s] >= 0) & (wall[i, s] <= 1 + 1e-12))
                    assert np.allclose(wall[i, s], ref, rtol=1e-9, atol=1e-12), (k, h, s)
                    checked += 1
    assert checked > 200


# ================================= 4. a segment light shrinking toward a point

POWER = 1.0          # Φ = 2 · Le · ℓ · 2 sides


def room(light_shapes, light_mats, lights=(), pixels=16):
    """A floor y = 0 (x ∈ [−4, 3]) and a wall x = 3 (y ∈ [0, 2]), diffuse ρ = 0.6; the
    light near (0, 1); the camera at (−2, 1.5) sees the light, the floor and the wall."""
    return Scene(camera=Camera(position=(-2.0, 1.5), look_at=(0.5, 0.0), fov=60.0, pixels=pixels),
                 materials={"wall": Material("wall", albedo=0.6), **light_mats},
                 shapes=[Shape([(3.0, 2.0), (3.0, 0.0), (-4.0, 0.0)], "wall", name="room"),
                         *light_shapes],
                 lights=list(lights), name="room")


def segment_light_room(length):
    le = POWER / (4 * length)
    return room([Shape([(-length / 2, 1.0), (length / 2, 1.0)], "lamp", name="lamp")],
                {"lamp": Material("lamp", albedo=0.0, emission=le)})


LENGTHS = [10.0 ** -e for e in range(1, 10)]        # 1e-1 … 1e-9


def segment_seen_directly(scene, a, b, le):
    """k = 1 image of a segment light seen by the pinhole, in closed form: Le times the
    part of each pixel that its image [u_a, u_b] covers, / Δu.  The width u_b − u_a is
    computed from e = b − a without cancellation (for a 1e-8 light, u_b − u_a from two
    separately computed u's would carry a relative error ~1e-8)."""
    cam = scene.camera
    c, d, r = np.asarray(cam.position, float), cam.direction, cam.right
    a, b = np.asarray(a, float), np.asarray(b, float)
    pa, e = a - c, b - a
    za, zb = pa @ d, (b - c) @ d
    ua = (pa @ r) / za
    width = ((e @ r) * za - (pa @ r) * (e @ d)) / (za * zb)
    lo, hi = min(ua, ua + width), max(ua, ua + width)
    edges = -cam.tan_half + cam.pixel_width * np.arange(cam.pixels + 1)
    overlap = np.clip(np.minimum(hi, edges[1:]) - np.maximum(lo, edges[:-1]), 0.0, None)
    inside = (lo >= edges[:-1]) & (hi <= edges[1:])
    # a pixel holding the whole image gets |u_b − u_a| itself, not hi − lo (which, as a
    # difference of two u ≈ 0.3, would lose ~1e-8 of a 1e-9 wide image)
    overlap = np.where(inside, abs(width), overlap)
    return le * overlap / cam.pixel_width


def uniform_without_s0(r):
    """The uniform heuristic gives s = 0 the weight 1/(k+1) on every path here (k+1
    techniques can sample each: pinhole, diffuse, an area light); when s = 0 never hits
    the tiny light in the run, the image is k/(k+1) of the truth."""
    assert not r.unweighted[0].any(), "s = 0 hit the tiny light: the premise fails"
    return r.length / (r.length + 1)


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
def test_segment_light_shrinking_at_constant_power(mis):
    """A segment of length ℓ → 0 at constant power tends to a point emitter of
    intensity Le ℓ |cos θ| per side — not an isotropic point light (the polygon test
    below does that).  ℓ = 1e-9 against exact references: k = 1 in closed form, k = 2, 3
    by quadrature.  At k = 1 light tracing is deterministic to ~1e-10, so the share
    (~1e-9) that balance/power give s = 0 — which never hits a 1e-9 light in a finite
    run — is allowed for explicitly (``assert_matches_but_rare``)."""
    for length in LENGTHS if mis == "balance" else LENGTHS[::3] + [LENGTHS[-1]]:
        bpt = render_bpt(segment_light_room(length), 1, 3, spp=128, seed=51, mis=mis)
        assert_sane(bpt, f"segment ℓ={length:g} {mis}")
        assert bpt.image.sum() > 0
    if mis == "none":
        return
    length = LENGTHS[-1]
    scene = segment_light_room(length)
    bpt = render_bpt(scene, 1, 3, spp=512, seed=52, mis=mis)
    le = POWER / (4 * length)
    for r in bpt.lengths:
        where = f"segment ℓ={length:g} {mis} k={r.length}"
        if r.length == 1:
            ref, ref_err = segment_seen_directly(scene, (-length / 2, 1.0), (length / 2, 1.0), le), 0.0
        else:
            ref, ref_err = quadrature_image_with_error(scene, r.length)
        if mis == "uniform":
            f = uniform_without_s0(r)
            assert_matches(r.image, r.image_stderr, f * ref, f * ref_err, where)
        elif r.length == 1:
            assert_matches_but_rare(r, ref, ref_err, 1, 1e-7, where)
        else:
            assert_matches(r.image, r.image_stderr, ref, ref_err, where)


def polygon_light_room(radius, n=256, intensity=0.25):
    """A regular n-gon of radius ``radius`` around (0, 1), wound counter-clockwise and
    emitting outward: its projected width is 2·radius·(1 − O((π/n)²)) in every direction,
    so it tends to an isotropic point light of intensity I = 2 radius Le (power 2π I)."""
    le = intensity / (2 * radius)
    phi = 2 * math.pi * np.arange(n) / n
    pts = np.stack([radius * np.cos(phi), 1.0 + radius * np.sin(phi)], axis=1)
    return room([Shape(pts, "lamp", closed=True, name="polygon lamp")],
                {"lamp": Material("lamp", albedo=0.0, emission=le, emission_side="front")})


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
def test_polygon_light_shrinking_to_the_point_light(mis):
    """The combined image of a radius-1e-8 polygonal light equals the point light's
    (I = 0.25 at (0, 1)) within 4σ, k = 1 … 3 (anisotropy ≤ (π/n)²/2 ≈ 8e-5, far below σ);
    the point light's k = 1 (deterministic) equals I / (Δu cos²θ r) in its pixel."""
    point = room([], {}, lights=[PointLight((0.0, 1.0), 0.25)])
    ref = render_bpt(point, 1, 3, spp=512, seed=61, mis=mis)
    assert_sane(ref, f"point light {mis}")
    for radius in (1e-2, 1e-5, 1e-8):
        bpt = render_bpt(polygon_light_room(radius), 1, 3, spp=512, seed=62, mis=mis)
        assert_sane(bpt, f"polygon r={radius:g} {mis}")
    if mis == "none":
        return
    cam = point.camera
    w = np.array([0.0, 1.0]) - np.asarray(cam.position)
    dist = np.hypot(*w)
    cos = (w / dist) @ cam.direction
    j = int((((w / dist) @ cam.right) / cos + cam.tan_half) // cam.pixel_width)
    exact = np.zeros(cam.pixels)
    exact[j] = 0.25 / (cam.pixel_width * cos ** 2 * dist)
    np.testing.assert_allclose(ref.by_length(1).image, exact, rtol=1e-10, atol=0)
    for r in bpt.lengths:
        p = ref.by_length(r.length)
        f = uniform_without_s0(r) if mis == "uniform" else 1.0
        assert_matches(r.image, r.image_stderr, f * p.image, f * p.image_stderr,
                       f"polygon r=1e-8 vs point light {mis} k={r.length}")


# ============================================= 5. paths of length 32

@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
def test_furnace_length_32(mis):
    scene = load_scene("furnace").with_camera(pixels=16)
    mat = scene.materials["wall"]
    bpt = render_bpt(scene, 32, 32, spp=1024, seed=71, mis=mis)
    assert_sane(bpt, f"furnace k=32 {mis}")
    r = bpt.lengths[0]
    ref = furnace_value(mat.albedo, mat.emission, 32)
    if mis == "none":
        ref *= r.can_sample.sum()            # the plain sum of the 33 techniques
    assert_matches(r.image, r.image_stderr, ref, 0.0, f"furnace k=32 {mis}")


# ================================================ 6. scene scale 10^±6

SCALES_6 = (1e-6, 1e6)


@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
@pytest.mark.parametrize("scale", SCALES_6)
def test_furnace_at_scale(scale, mis):
    """The furnace scaled by 10^±6 (camera, walls; radiance is scale-free): every length
    1 … 4 equals Le ρ^(k−1), exactly as at scale 1."""
    scene = load_scene("furnace").with_camera(pixels=16).scaled(scale)
    mat = scene.materials["wall"]
    bpt = render_bpt(scene, 1, 4, spp=256, seed=81, mis=mis)
    assert_sane(bpt, f"furnace ×{scale:g} {mis}")
    for r in bpt.lengths:
        ref = furnace_value(mat.albedo, mat.emission, r.length)
        if mis == "none":
            ref *= r.can_sample.sum()
        assert_matches(r.image, r.image_stderr, ref, 0.0, f"furnace ×{scale:g} {mis} k={r.length}")


@pytest.mark.parametrize("scale", SCALES_6)
def test_cornell_at_scale_against_quadrature(scale):
    """The Cornell box (a segment light: its image does not change with scale) scaled by
    10^±6: k = 2 against the quadrature of the unscaled box."""
    base = load_scene("cornell").with_camera(pixels=16)
    q, qerr = quadrature_image_with_error(base, 2)
    bpt = render_bpt(base.scaled(scale), 1, 3, spp=512, seed=82)
    assert_sane(bpt, f"cornell ×{scale:g}")
    r = bpt.by_length(2)
    assert_matches(r.image, r.image_stderr, q, qerr, f"cornell ×{scale:g} k=2 vs quadrature")


# ============================ 7. dielectrics: ior 1.0001 and 4, both ways round

def _fresnel(eta_i, eta_t, cos_i):
    """Unpolarized Fresnel reflectance from the incident side (index eta_i); 1 under TIR."""
    sin_t = eta_i / eta_t * np.sqrt(np.maximum(0.0, 1 - cos_i ** 2))
    tir = sin_t >= 1
    cos_t = np.sqrt(np.maximum(0.0, 1 - sin_t ** 2))
    rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t)
    rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t)
    return np.where(tir, 1.0, 0.5 * (rs ** 2 + rp ** 2))


def interface_scene(ior, ior_outside=1.0, pixels=16, fov=120.0):
    """A flat interface y = 0 (drawn right to left: front, index ``ior_outside``, up; back,
    index ``ior``, down) and a black emitting floor y = −1 (Le = 1, facing up) below it;
    the camera at (0, 1) looks straight down.  The only paths are camera → interface
    (refraction) → floor, k = 2, whose value along a ray at angle θ is
    Le (1 − F(θ)) η_o/η_t (docs/conventions.md: L/η is invariant)."""
    return Scene(camera=Camera(position=(0.0, 1.0), look_at=(0.0, 0.0), fov=fov, pixels=pixels),
                 materials={"glass": Material("glass", type="dielectric", ior=ior,
                                              ior_outside=ior_outside),
                            "lamp": Material("lamp", albedo=0.0, emission=1.0,
                                             emission_side="front")},
                 shapes=[Shape([(1e3, 0.0), (-1e3, 0.0)], "glass", name="interface"),
                         Shape([(1e3, -1.0), (-1e3, -1.0)], "lamp", name="floor")],
                 name=f"interface ior={ior:g}/{ior_outside:g}")


def interface_reference(scene, spp, nodes=64):
    """The k = 2 image of :func:`interface_scene`: (1/Δu) ∫ (1 − F) η_o/η_t du per pixel,
    Gauss–Legendre in u, cut at the critical angle (TIR beyond it: 0); and the standard
    error of its estimate from ``spp`` samples per pixel, exact: a camera ray at u
    refracts with probability 1 − F and then scores η_o/η_t (else 0), so one sample has
    variance (η_o/η_t)² m − ((η_o/η_t) m)², m = (1/Δu) ∫ (1 − F) du.  (Where F ~ 1e-8,
    a run of 10⁴ samples sees no reflection, and its own standard error reads 0.)"""
    cam = scene.camera
    glass = scene.materials["glass"]
    eta_o, eta_t = glass.ior_outside, glass.ior
    edges = list(-cam.tan_half + cam.pixel_width * np.arange(cam.pixels + 1))
    if eta_o > eta_t:
        uc = math.tan(math.asin(eta_t / eta_o))
        cuts = [c for c in (-uc, uc) if edges[0] < c < edges[-1]]
    else:
        cuts = []
    x, w = np.polynomial.legendre.leggauss(nodes)
    out = np.zeros(cam.pixels)
    for j in range(cam.pixels):
        lo, hi = edges[j], edges[j + 1]
        knots = [lo] + [c for c in cuts if lo < c < hi] + [hi]
        for a, b in zip(knots[:-1], knots[1:]):
            u = 0.5 * (a + b) + 0.5 * (b - a) * x
            cos_i = 1 / np.sqrt(1 + u ** 2)
            out[j] += 0.5 * (b - a) * np.sum(w * (1 - _fresnel(eta_o, eta_t, cos_i)))
    m = out / cam.pixel_width
    ratio = eta_o / eta_t
    return ratio * m, np.sqrt(np.maximum(ratio ** 2 * m - (ratio * m) ** 2, 0.0) / spp)


@pytest.mark.parametrize("ior, ior_outside", [(1.0001, 1.0), (4.0, 1.0), (1.0, 1.0001),
                                              (1.0, 4.0)])
def test_dielectric_interface_against_fresnel(ior, ior_outside):
    """Only s = 0 (and, under the "none" heuristic, nothing else) samples these paths:
    the image equals the analytic (1 − F) η_o/η_t, TIR pixels 0; every other length 0."""
    scene = interface_scene(ior, ior_outside)
    for mis in HEURISTIC_NAMES:
        bpt = render_bpt(scene, 1, 4, spp=512, seed=91, mis=mis)
        assert_sane(bpt, f"{scene.name} {mis}")
        r = bpt.by_length(2)
        ref, err = interface_reference(scene, 512)
        assert_matches(r.image, err, ref, 0.0, f"{scene.name} {mis} k=2")
        for other in bpt.lengths:
            if other.length != 2:
                assert not other.image.any(), f"{scene.name} {mis} k={other.length}"


# ====================================== 8. glossy exponent 10^7, lengths to 64

def test_glossy_exponent_1e7_tends_to_the_mirror_limit():
    """As test_glossy_exponent_1e6, ten times sharper (a 3e-4 rad lobe)."""
    bpt = render_bpt(plates(1e7), 2, 3, spp=256, seed=44)
    assert_sane(bpt, "plates e=1e7")
    black = plates(1e7, backdrop=0.0)
    r = render_bpt(black, 2, 2, spp=2048, seed=45).lengths[0]
    ref = mirror_limit_image(black)
    P = len(ref)
    z = float(z_score(r.image.mean(), ref.mean(), math.sqrt((r.image_stderr ** 2).sum()) / P))
    assert abs(z) < Z_MAX, f"mean {r.image.mean():.6g} vs e→∞ limit {ref.mean():.6g}, z = {z:.2f}"


@pytest.mark.slow
@pytest.mark.parametrize("mis", HEURISTIC_NAMES)
def test_furnace_length_64(mis):
    """The longest path the renderer takes: Le ρ^63 in the furnace (ρ = 0.9, so that the
    value, 1.3e-3, is not lost below the others)."""
    scene = load_scene("furnace").with_camera(pixels=8)
    scene = replace(scene, materials={"wall": replace(scene.materials["wall"], albedo=0.9)})
    bpt = render_bpt(scene, 64, 64, spp=256, seed=72, mis=mis)
    assert_sane(bpt, f"furnace k=64 {mis}")
    r = bpt.lengths[0]
    ref = furnace_value(0.9, 1.0, 64)
    if mis == "none":
        ref *= r.can_sample.sum()
    assert_matches(r.image, r.image_stderr, ref, 0.0, f"furnace k=64 {mis}")


# ============================================ 9. a scene of 10^6 segments

@pytest.mark.slow
def test_a_million_segment_furnace():
    """A regular 10^6-gon (edges of 6e-6), diffuse ρ = 0.5 emitting Le = 1: a furnace, so
    every length is Le ρ^(k−1); the camera inside, off centre."""
    n = 10 ** 6
    phi = 2 * math.pi * np.arange(n) / n
    pts = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    scene = Scene(camera=Camera(position=(0.3, -0.2), look_at=(1.0, 0.4), fov=90.0, pixels=16),
                  materials={"wall": Material("wall", albedo=0.5, emission=1.0)},
                  shapes=[Shape(pts, "wall", closed=True, name="million-gon")],
                  name="million-gon furnace")
    bpt = render_bpt(scene, 1, 3, spp=128, seed=101)
    assert_sane(bpt, "million-gon")
    for r in bpt.lengths:
        assert_matches(r.image, r.image_stderr, furnace_value(0.5, 1.0, r.length), 0.0,
                       f"million-gon k={r.length}")
