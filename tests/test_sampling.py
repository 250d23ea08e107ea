"""Every sampler against its own pdf; pdf normalization; reciprocity; albedo.

Samplers are checked by Pearson's χ² on binned angles (flatland.testing), with the
expected counts from quadrature of the pdf the kernels report, so a sampler and the
pdf MIS will use cannot drift apart.  Each test uses a fixed seed; the threshold
p > 1e-4 per test means a correct sampler fails once in 10⁴ seeds, while a wrong
pdf with 10⁵–10⁶ samples gives p ≈ 0.
"""

import math

import numpy as np
import pytest

from flatland import Camera, Material, PointLight, Scene, Shape, compile_scene
from flatland.kernels import diagnostics as dg
from flatland.kernels.bsdf import IMPORTANCE, RADIANCE, fresnel_dielectric, log_cos_power_norm
from flatland.testing import chi2_angle_test, z_score

P_MIN = 1e-4
N = 200_000

GLOSSY_EXPONENTS = [0.5, 1.0, 10.0, 1e3, 1e4, 1e6]


def _scene():
    mats = {"diffuse": Material("diffuse", albedo=0.7),
            "mirror": Material("mirror", type="mirror", reflectance=0.9),
            "glass": Material("glass", type="dielectric", ior=1.5),
            "water": Material("water", type="dielectric", ior=1.33, ior_outside=1.1)}
    for e in GLOSSY_EXPONENTS:
        mats[f"glossy{e:g}"] = Material(f"glossy{e:g}", type="glossy", albedo=0.8, exponent=e)
    mats["lamp"] = Material("lamp", emission=2.0)
    mats["lamp1"] = Material("lamp1", emission=1.0, emission_side="front")
    names = list(mats)
    shapes = [Shape(points=[[i, 0.0], [i + 0.5, 0.0]], materials=n, name=n) for i, n in enumerate(names)]
    return Scene(camera=Camera(pixels=8), materials=mats, shapes=shapes,
                 lights=[PointLight((0.0, 3.0), 0.5)]), names


SCENE, NAMES = _scene()
SD = compile_scene(SCENE)
MAT = {n: i for i, n in enumerate(SCENE.materials)}
# an arbitrary, non-axis-aligned normal, so no formula can lean on n = (0, 1)
PHI_N = 0.7
NX, NY = math.cos(PHI_N), math.sin(PHI_N)


def wo_at(theta, side=1.0):
    """Unit direction at angle θ from the normal, on the given side."""
    phi = PHI_N + theta if side > 0 else PHI_N + math.pi + theta
    return math.cos(phi), math.sin(phi)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


THETAS = [0.0, 0.5, 1.2, 1.5, 1.5707]


@pytest.mark.parametrize("mode", [RADIANCE, IMPORTANCE])
@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("theta", THETAS)
def test_diffuse_sampler_matches_pdf(theta, side, mode):
    m = MAT["diffuse"]
    wox, woy = wo_at(theta, side)
    ang, w, pdf, delta = dg.sample_bsdf_batch(SD, m, NX, NY, wox, woy, mode, 11, N)
    assert not delta.any()
    assert np.allclose(w, 0.7)

    def p(a):
        return dg.bsdf_batch(SD, m, NX, NY, wox, woy, np.asarray(a))[1]

    res = chi2_angle_test(ang, p, N)
    assert res.p_value > P_MIN, res
    # the pdf the sampler reports is the one bsdf_pdf computes
    assert np.allclose(pdf, p(ang), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("mode", [RADIANCE, IMPORTANCE])
@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("theta", [0.0, 0.6, 1.4, 1.5707])
@pytest.mark.parametrize("e", GLOSSY_EXPONENTS)
def test_glossy_sampler_matches_pdf(e, theta, side, mode):
    m = MAT[f"glossy{e:g}"]
    wox, woy = wo_at(theta, side)
    ang, w, pdf, delta = dg.sample_bsdf_batch(SD, m, NX, NY, wox, woy, mode, 12, N)
    valid = w > 0
    # angles relative to the mirror direction, where the lobe is centred
    mirror = math.atan2(*reversed(wo_at(-theta, side)))
    rel = wrap(ang[valid] - mirror)
    half = min(math.pi, 8.0 / math.sqrt(e))

    def p(a):
        return dg.bsdf_batch(SD, m, NX, NY, wox, woy, np.asarray(a) + mirror)[1]

    # the horizon, where the cut lobe jumps to zero, relative to the mirror direction
    horizons = [wrap(PHI_N + h - mirror) for h in (math.pi / 2, -math.pi / 2)]
    res = chi2_angle_test(rel, p, N, lo=-half, hi=half, bins=80, breaks=horizons)
    assert res.p_value > P_MIN, res
    assert np.allclose(pdf[valid], p(rel), rtol=1e-9)


@pytest.mark.parametrize("e", GLOSSY_EXPONENTS)
def test_glossy_pdf_integrates_to_one_at_normal_incidence_and_less_elsewhere(e):
    m = MAT[f"glossy{e:g}"]
    from flatland.testing import integrate_bins
    for theta in [0.0, 0.3, 1.0, 1.5, 1.5707963]:
        wox, woy = wo_at(theta)
        mirror = math.atan2(*reversed(wo_at(-theta)))
        half = min(math.pi, 40.0 / math.sqrt(e))
        edges = np.linspace(-half, half, 401)
        total = integrate_bins(lambda a: dg.bsdf_batch(SD, m, NX, NY, wox, woy, a + mirror)[1], edges).sum()
        # exact mass of the lobe above the horizon: ∫ cos^e α over α ∈ (−π/2, π/2) ∩ (θ−π/2, θ+π/2)
        lo, hi = max(-math.pi / 2, theta - math.pi / 2), min(math.pi / 2, theta + math.pi / 2)
        a = np.linspace(lo, hi, 200_001)
        exact = np.trapezoid(np.exp(e * np.log(np.maximum(np.cos(a), 1e-300))), a) / math.exp(log_cos_power_norm(e))
        if theta == 0.0:
            assert total == pytest.approx(1.0, abs=1e-6)
        assert total <= 1.0 + 1e-6
        assert total == pytest.approx(exact, abs=2e-4)


@pytest.mark.parametrize("theta", THETAS)
def test_diffuse_pdf_integrates_to_one(theta):
    from flatland.testing import integrate_bins
    m = MAT["diffuse"]
    wox, woy = wo_at(theta)
    # the horizon (a kink of the pdf) as a bin edge, so quadrature is exact
    edges = np.unique(np.r_[np.linspace(-math.pi, math.pi, 361), wrap(PHI_N + math.pi / 2), wrap(PHI_N - math.pi / 2)])
    total = integrate_bins(lambda a: dg.bsdf_batch(SD, m, NX, NY, wox, woy, a)[1], edges).sum()
    assert total == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("name", ["diffuse"] + [f"glossy{e:g}" for e in GLOSSY_EXPONENTS])
def test_reciprocity(name):
    m = MAT[name]
    rng = np.random.default_rng(5)
    e = SCENE.materials[name].exponent if name != "diffuse" else 1.0
    for _ in range(300):
        side = rng.choice([-1.0, 1.0])
        a = rng.uniform(-1.55, 1.55)
        # pairs near the lobe so glossy values are not all zero
        b = -a + rng.normal(0, 3 / math.sqrt(e)) if name != "diffuse" else rng.uniform(-1.55, 1.55)
        b = float(np.clip(b, -1.5707, 1.5707))
        wo, wi = wo_at(a, side), wo_at(b, side)
        f1 = dg.bsdf_batch(SD, m, NX, NY, *wo, np.array([math.atan2(wi[1], wi[0])]))[0][0]
        f2 = dg.bsdf_batch(SD, m, NX, NY, *wi, np.array([math.atan2(wo[1], wo[0])]))[0][0]
        assert f1 == pytest.approx(f2, rel=1e-9, abs=1e-300)


@pytest.mark.parametrize("name,rho", [("diffuse", 0.7)] + [(f"glossy{e:g}", 0.8) for e in GLOSSY_EXPONENTS])
def test_albedo_at_most_rho_at_every_angle_grazing_included(name, rho):
    """A(θ_o) = ∫ f |cos θ_i| dθ_i ≤ ρ by quadrature, and E[weight] = A by sampling."""
    from flatland.testing import integrate_bins
    m = MAT[name]
    e = SCENE.materials[name].exponent if name != "diffuse" else 0.0
    for theta in [0.0, 0.4, 1.0, 1.4, 1.55, 1.5707, 1.5707963]:
        wox, woy = wo_at(theta)
        mirror = math.atan2(*reversed(wo_at(-theta)))
        half = min(math.pi, 40.0 / math.sqrt(e)) if e > 0 else math.pi

        def integrand(a):
            f, _ = dg.bsdf_batch(SD, m, NX, NY, wox, woy, a + mirror)
            return f * np.abs(np.cos(a + mirror - PHI_N))

        horizons = [wrap(PHI_N + h - mirror) for h in (math.pi / 2, -math.pi / 2)]
        edges = np.unique(np.r_[np.linspace(-half, half, 401), [h for h in horizons if -half < h < half]])
        albedo = integrate_bins(integrand, edges).sum()
        assert albedo <= rho * (1 + 1e-6)
        if theta == 0.0:
            assert albedo == pytest.approx(rho, rel=1e-5)
        _, w, _, _ = dg.sample_bsdf_batch(SD, m, NX, NY, wox, woy, RADIANCE, 13, 50_000)
        z = z_score(w.mean(), albedo, w.std() / math.sqrt(len(w)))
        assert abs(z) < 4, (theta, w.mean(), albedo)


def test_mirror_is_an_exact_delta():
    m = MAT["mirror"]
    for theta in [0.0, 0.5, -1.2, 1.57]:
        for side in [1.0, -1.0]:
            wox, woy = wo_at(theta, side)
            ang, w, pdf, delta = dg.sample_bsdf_batch(SD, m, NX, NY, wox, woy, RADIANCE, 1, 10)
            expect = math.atan2(*reversed(wo_at(-theta, side)))
            assert np.allclose(np.cos(ang - expect), 1.0, atol=1e-14)
            assert delta.all() and np.allclose(w, 0.9) and np.allclose(pdf, 1.0)
            f, p = dg.bsdf_batch(SD, m, NX, NY, wox, woy, ang)
            assert not f.any() and not p.any()  # a delta has no value at a given pair


def test_fresnel_limits():
    F, c = fresnel_dielectric(1.0, 1.0, 1.5)
    assert F == pytest.approx(((1.5 - 1) / 2.5) ** 2, rel=1e-12)
    F, c = fresnel_dielectric(1e-12, 1.0, 1.5)
    assert F == pytest.approx(1.0, abs=1e-9)  # grazing: everything reflects
    crit = math.asin(1 / 1.5)
    assert fresnel_dielectric(math.cos(crit + 1e-6), 1.5, 1.0)[0] == 1.0  # TIR
    # reciprocity: F seen from either side of the same refracted pair
    for ci in np.linspace(0.05, 1.0, 20):
        F1, ct = fresnel_dielectric(ci, 1.0, 1.5)
        F2, ci2 = fresnel_dielectric(ct, 1.5, 1.0)
        assert F1 == pytest.approx(F2, rel=1e-10) and ci2 == pytest.approx(ci, rel=1e-10)


@pytest.mark.parametrize("name,eta_front,eta_back", [("glass", 1.0, 1.5), ("water", 1.1, 1.33)])
@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("theta", [0.0, 0.3, 0.7, 1.0, 1.3, 1.55])
def test_dielectric_snell_fresnel_and_weights(name, eta_front, eta_back, side, theta):
    m = MAT[name]
    wox, woy = wo_at(theta, side)
    eta_o, eta_t = (eta_front, eta_back) if side > 0 else (eta_back, eta_front)
    F, cos_t = fresnel_dielectric(math.cos(theta), eta_o, eta_t)
    n = 100_000
    for mode, weight in [(RADIANCE, eta_o / eta_t), (IMPORTANCE, 1.0)]:
        ang, w, pdf, delta = dg.sample_bsdf_batch(SD, m, NX, NY, wox, woy, mode, 3, n)
        assert delta.all()
        wx, wy = np.cos(ang), np.sin(ang)
        cos_i = wx * NX + wy * NY
        reflected = cos_i * side > 0
        # the choice frequency is F (binomial standard error)
        frac = reflected.mean()
        se = math.sqrt(max(F * (1 - F), 1e-12) / n)
        assert abs(frac - F) < 4 * se + 1e-12
        assert np.allclose(pdf[reflected], F) and np.allclose(pdf[~reflected], 1 - F)
        assert np.allclose(w[reflected], 1.0)
        if (~reflected).any():
            assert np.allclose(w[~reflected], weight, rtol=1e-12)
            # Snell: η_o sin θ_o = η_t sin θ_t, with the tangential direction reversed
            sin_t = wx[~reflected] * -NY + wy[~reflected] * NX
            sin_o = wox * -NY + woy * NX
            assert np.allclose(eta_t * sin_t, -eta_o * sin_o, atol=1e-12)
            assert np.allclose(np.abs(cos_i[~reflected]), cos_t, atol=1e-12)


def test_point_light_direction_is_uniform():
    light, x, y, pdf_area, ang, pdf_angle = dg.sample_light_batch(SD, 4, N)
    point = light == 0
    assert SD.light_type[0] == 0
    res = chi2_angle_test(ang[point], lambda a: np.full(np.shape(a), 1 / (2 * math.pi)), point.sum())
    assert res.p_value > P_MIN, res
    assert np.allclose(pdf_angle[point], 1 / (2 * math.pi))


def test_lights_are_chosen_by_power_and_points_uniformly():
    light, x, y, pdf_area, ang, pdf_angle = dg.sample_light_batch(SD, 5, N)
    counts = np.bincount(light, minlength=len(SD.light_prob))
    from flatland.testing import chi2_counts
    res = chi2_counts(counts.astype(float), N * SD.light_prob)
    assert res.p_value > P_MIN, res
    # power: point 2πI; two-sided segment 2·Le·len·2; one-sided 2·Le·len
    power = np.array([2 * math.pi * 0.5, 2 * 2.0 * 0.5 * 2, 2 * 1.0 * 0.5])
    assert np.allclose(SD.light_prob, power / power.sum())
    for l in (1, 2):
        sel = light == l
        seg = SD.light_seg[l]
        u = (x[sel] - SD.seg_a[seg, 0]) / 0.5
        hist, _ = np.histogram(u, bins=20, range=(0, 1))
        assert chi2_counts(hist.astype(float), np.full(20, sel.sum() / 20)).p_value > P_MIN
        assert np.allclose(pdf_area[sel], SD.light_prob[l] / 0.5)


@pytest.mark.parametrize("light,sides", [(1, 2), (2, 1)])
def test_segment_light_direction_matches_pdf(light, sides):
    lights, x, y, pdf_area, ang, pdf_angle = dg.sample_light_batch(SD, 6, N)
    sel = lights == light
    n_phi = math.atan2(SD.seg_n[SD.light_seg[light], 1], SD.seg_n[SD.light_seg[light], 0])

    def p(a):
        c = np.cos(np.asarray(a) - n_phi)
        front = c > 0
        return np.where(front | (sides == 2), np.abs(c) / (2 * sides), 0.0)

    res = chi2_angle_test(ang[sel], p, sel.sum())
    assert res.p_value > P_MIN, res
    assert np.allclose(pdf_angle[sel], p(ang[sel]))


@pytest.mark.parametrize("camera", [
    Camera(position=(0.2, -0.1), look_at=(1.0, 0.7), fov=100, pixels=7),
    Camera(position=(0.2, -0.1), look_at=(1.0, 0.7), fov=60, pixels=5, type="thin_lens",
           aperture=0.2, focus_distance=1.5)])
def test_camera_rays_match_pdf_and_importance(camera):
    from dataclasses import replace
    sd = compile_scene(replace(SCENE, camera=camera))
    from flatland.kernels.camera import camera_importance
    for pixel in [0, camera.pixels // 2, camera.pixels - 1]:
        ox, oy, ang, pdf_area, pdf_angle = dg.sample_camera_batch(sd, pixel, 8, 100_000)
        d_phi = math.atan2(sd.cam_dir[1], sd.cam_dir[0])
        rel = wrap(ang - d_phi)
        lo, hi = rel.min() - 0.01, rel.max() + 0.01
        if camera.type == "pinhole":
            # u = tan θ uniform in the pixel ⇒ p_σ(θ) = 1/(Δu cos²θ) inside it
            u0 = -camera.tan_half + pixel * camera.pixel_width
            th0, th1 = -math.atan(u0 + camera.pixel_width), -math.atan(u0)  # r is d turned clockwise

            def p(a):
                a = np.asarray(a)
                inside = (a > th0) & (a < th1)
                return np.where(inside, 1 / (camera.pixel_width * np.cos(a) ** 2), 0.0)

            res = chi2_angle_test(rel, p, len(rel), lo=lo, hi=hi, bins=40)
            assert res.p_value > P_MIN, res
        else:
            # lens points uniform over the aperture
            v = (ox - camera.position[0]) * sd.cam_right[0] + (oy - camera.position[1]) * sd.cam_right[1]
            hist, _ = np.histogram(v, bins=20, range=(-0.1, 0.1))
            from flatland.testing import chi2_counts
            assert chi2_counts(hist.astype(float), np.full(20, len(v) / 20)).p_value > P_MIN
            assert np.allclose(pdf_area, 1 / camera.aperture)
        # every sampled ray maps back to its pixel, with W_e cos θ / (p_A p_σ) = 1
        for i in range(0, 100_000, 997):
            wx, wy = math.cos(ang[i]), math.sin(ang[i])
            we, pix = camera_importance(sd, ox[i], oy[i], wx, wy)
            cos = wx * sd.cam_dir[0] + wy * sd.cam_dir[1]
            assert pix == pixel
            assert we * cos / (pdf_area[i] * pdf_angle[i]) == pytest.approx(1.0, rel=1e-12)
