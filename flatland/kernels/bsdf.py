"""Scattering in flatland: evaluate, sample and pdf for every material.

Directions are unit 2-vectors pointing *away* from the surface; ``n`` is the
segment's unit front normal; angles θ are measured from the normal, θ ∈ (−π/2, π/2)
on each side.  ``wo`` is the direction toward the previous vertex of the sub-path
being built, ``wi`` the sampled direction toward the next one.  In RADIANCE mode
(camera sub-paths) light flows wi → wo; in IMPORTANCE mode (light sub-paths) it
flows wo → wi.

Sampling comes in threes: ``bsdf_sample`` draws wi and returns the throughput
weight f·|cos θ_i| / p; ``bsdf_pdf`` is the density p_σ(wi | wo) in plane angle
(rad⁻¹); ``bsdf_eval`` is f_s(wo, wi) (rad⁻¹).  Delta materials (mirror,
dielectric) evaluate to 0 at any given pair of directions and report the discrete
probability of the event they chose as their "pdf", with the delta flag set.

Materials (all two-sided):

* Lambertian, f = ρ/2, because ∫_{−π/2}^{π/2} cos θ dθ = 2.  Cosine sampling
  θ = asin(2u − 1) has p_σ(θ) = cos θ / 2 and weight ρ.
* Mirror: wi = 2 (n·wo) n − wo, weight ρ_s.
* Dielectric, ``ior`` η_b on the back, ``ior_outside`` η_f on the front.  Snell in
  the plane, η_o sin θ_o = η_t sin θ_t, and the exact unpolarized Fresnel
  reflectance F = (r_s² + r_p²)/2.  Reflection is chosen with probability F,
  refraction with 1 − F.  In 2D the radiance invariant is L/η (docs/conventions.md), so
  the refracted *radiance* is scaled by η_o/η_t (one power, not two): a camera
  sub-path's weight for refraction is η_o/η_t, where η_o is the index on the side
  of wo.  A light sub-path carries flux, which refraction conserves up to 1 − F,
  so its weight is 1.  Derivation: Snell gives η_o cos θ_o dθ_o = η_t cos θ_t dθ_t,
  so the refraction delta written in the outgoing angle picks up the Jacobian
  η_i cos θ_i / (η_o cos θ_o); f_s(x→y→z)|cos θ_z| / p with the delta in the
  direction of z is (1 − F)/(1 − F) = 1 for light flowing along the light
  sub-path, while the adjoint (the camera sub-path) carries the extra η_o/η_t.
* Glossy: a normalized Phong lobe around the mirror direction,
  f = ρ cos^e(α)₊ / C_e, α the angle between wi and the mirror image of wo
  (symmetric in wo, wi, so reciprocal) and C_e = ∫_{−π/2}^{π/2} cos^{e+1} α dα.
  The albedo A(θ_o) = ∫ f |cos θ_i| dθ_i equals ρ at normal incidence and is
  smaller at every other angle (the integral of two symmetric unimodal functions is
  largest when they are aligned), grazing included.  Sampling draws α with density
  cos^e α / N_e, N_e = ∫_{−π/2}^{π/2} cos^e α dα = √π Γ((e+1)/2) / Γ(e/2 + 1), by
  exact rejection; a sample below the horizon is lost (weight 0), so the lobe's
  pdf restricted to the hemisphere integrates to ≤ 1 and is exact as written.
"""

import math

import numba
import numpy as np

from .rng import uniform
from .sampling import sample_cosine
from .scenedata import DIELECTRIC, DIFFUSE, GLOSSY, MIRROR

RADIANCE = 0
IMPORTANCE = 1


@numba.njit(cache=True)
def is_delta(sd, m):
    """True for materials whose scattering is a Dirac delta in direction."""
    t = sd.mat_type[m]
    return t == MIRROR or t == DIELECTRIC


@numba.njit(cache=True)
def log_cos_power_norm(e):
    """log N_e, N_e = ∫_{−π/2}^{π/2} cos^e α dα = √π Γ((e+1)/2) / Γ(e/2 + 1)."""
    return 0.5 * math.log(math.pi) + math.lgamma(0.5 * (e + 1.0)) - math.lgamma(0.5 * e + 1.0)


@numba.njit(cache=True)
def _mirror(nx, ny, wx, wy):
    c = nx * wx + ny * wy
    return 2.0 * c * nx - wx, 2.0 * c * ny - wy


@numba.njit(cache=True)
def _lobe_log_cos(nx, ny, wox, woy, wix, wiy):
    """log cos α between wi and the mirror image of wo (−inf if α ≥ π/2).

    Uses 1 − cos α = |m − wi|²/2 for unit vectors, accurate for the tiny α of a
    spiky lobe where 1 − cos α would cancel.
    """
    mx, my = _mirror(nx, ny, wox, woy)
    h = 0.5 * ((mx - wix) ** 2 + (my - wiy) ** 2)
    if h >= 1.0:
        return -math.inf
    return math.log1p(-h)


@numba.njit(cache=True)
def fresnel_dielectric(cos_i, eta_i, eta_t):
    """Unpolarized Fresnel reflectance for |cos θ_i| = cos_i, from index eta_i into eta_t.

    Returns (F, cos_t); F = 1 and cos_t = 0 under total internal reflection.
    """
    sin2_t = (eta_i / eta_t) ** 2 * max(0.0, 1.0 - cos_i * cos_i)
    if sin2_t >= 1.0:
        return 1.0, 0.0
    cos_t = math.sqrt(1.0 - sin2_t)
    rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t)
    rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t)
    return 0.5 * (rs * rs + rp * rp), cos_t


@numba.njit(cache=True)
def bsdf_eval(sd, m, nx, ny, wox, woy, wix, wiy):
    """f_s(wo, wi) in rad⁻¹ for the non-delta part of material m (0 for deltas)."""
    t = sd.mat_type[m]
    co = nx * wox + ny * woy
    ci = nx * wix + ny * wiy
    if co * ci <= 0.0:  # reflection only: wo and wi on the same side
        return 0.0
    if t == DIFFUSE:
        return 0.5 * sd.mat_albedo[m]
    if t == GLOSSY:
        e = sd.mat_exponent[m]
        lc = _lobe_log_cos(nx, ny, wox, woy, wix, wiy)
        if lc == -math.inf:
            return 0.0
        return sd.mat_albedo[m] * math.exp(e * lc - log_cos_power_norm(e + 1.0))
    return 0.0


@numba.njit(cache=True)
def bsdf_pdf(sd, m, nx, ny, wox, woy, wix, wiy):
    """p_σ(wi | wo) in rad⁻¹ of bsdf_sample (0 for delta materials)."""
    t = sd.mat_type[m]
    co = nx * wox + ny * woy
    ci = nx * wix + ny * wiy
    if co * ci <= 0.0:
        return 0.0
    if t == DIFFUSE:
        return 0.5 * abs(ci)
    if t == GLOSSY:
        e = sd.mat_exponent[m]
        lc = _lobe_log_cos(nx, ny, wox, woy, wix, wiy)
        if lc == -math.inf:
            return 0.0
        return math.exp(e * lc - log_cos_power_norm(e))
    return 0.0


@numba.njit(cache=True)
def sample_cos_power(e, state):
    """α ∈ (−π/2, π/2) with density cos^e α / N_e, by exact rejection sampling.

    For e ≥ 1 the proposal is the normal N(0, 1/e): since log cos α ≤ −α²/2, the
    ratio cos^e α / exp(−e α²/2) is ≤ 1 and the acceptance rate is
    N_e / √(2π/e) ≥ 0.79 (→ 1 as e grows).  For e < 1 the proposal is uniform,
    acceptance N_e / π ≥ 2/π.  After 256 rejections (probability < 10⁻⁵⁰) the
    sample is reported lost (nan), a bias far below float64 resolution.
    """
    for _ in range(256):
        if e >= 1.0:
            u1 = uniform(state)
            u2 = uniform(state)
            a = math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2) / math.sqrt(e)
            if abs(a) >= 0.5 * math.pi:
                uniform(state)
                continue
            s = math.sin(0.5 * a)
            log_ratio = e * (math.log1p(-2.0 * s * s) + 0.5 * a * a)
        else:
            a = (uniform(state) - 0.5) * math.pi
            s = math.sin(0.5 * a)
            log_ratio = e * math.log1p(-2.0 * s * s)
        if uniform(state) < math.exp(log_ratio):
            return a
    return math.nan


@numba.njit(cache=True)
def bsdf_sample(sd, m, nx, ny, wox, woy, mode, state):
    """Sample wi given wo.  Returns (wix, wiy, weight, pdf, delta).

    weight = f_s |cos θ_i| / p (times the mode's η factor for refraction); weight 0
    means the sample was absorbed or lost.  pdf is p_σ in rad⁻¹ or, for a delta
    material, the probability of the discrete event chosen.
    """
    t = sd.mat_type[m]
    co = nx * wox + ny * woy
    side = 1.0 if co > 0.0 else -1.0
    if t == DIFFUSE:
        wix, wiy, c = sample_cosine(nx, ny, side, uniform(state))
        return wix, wiy, sd.mat_albedo[m], 0.5 * c, False
    if t == MIRROR:
        wix, wiy = _mirror(nx, ny, wox, woy)
        return wix, wiy, sd.mat_albedo[m], 1.0, True
    if t == DIELECTRIC:
        if co > 0.0:
            eta_o, eta_t = sd.mat_ior_out[m], sd.mat_ior[m]
        else:
            eta_o, eta_t = sd.mat_ior[m], sd.mat_ior_out[m]
        F, cos_t = fresnel_dielectric(abs(co), eta_o, eta_t)
        if uniform(state) < F:
            wix, wiy = _mirror(nx, ny, wox, woy)
            return wix, wiy, 1.0, F, True
        # refraction: the tangential part of the ray (−wo) shrinks by η_o/η_t
        r = eta_o / eta_t
        tx = wox - co * nx
        ty = woy - co * ny
        wix = -r * tx - side * cos_t * nx
        wiy = -r * ty - side * cos_t * ny
        norm = math.sqrt(wix * wix + wiy * wiy)
        wix /= norm
        wiy /= norm
        weight = r if mode == RADIANCE else 1.0
        return wix, wiy, weight, 1.0 - F, True
    if t == GLOSSY:
        e = sd.mat_exponent[m]
        a = sample_cos_power(e, state)
        if a != a:
            return 0.0, 0.0, 0.0, 0.0, False
        mx, my = _mirror(nx, ny, wox, woy)
        ca = math.cos(a)
        sa = math.sin(a)
        wix = mx * ca - my * sa
        wiy = mx * sa + my * ca
        ci = nx * wix + ny * wiy
        if ci * co <= 0.0:  # below the horizon: the sample is lost
            return wix, wiy, 0.0, 0.0, False
        pdf = bsdf_pdf(sd, m, nx, ny, wox, woy, wix, wiy)
        f = bsdf_eval(sd, m, nx, ny, wox, woy, wix, wiy)
        if pdf <= 0.0:
            return wix, wiy, 0.0, 0.0, False
        return wix, wiy, f * abs(ci) / pdf, pdf, False
    return 0.0, 0.0, 0.0, 0.0, False


@numba.njit(cache=True)
def delta_measure(sd, m, nx, ny, wx, wy):
    """η(w's side) |cos θ_w|: the measure in which a delta vertex's "pdf" is stated.

    A delta vertex has no density in plane angle, only a discrete probability P of
    its event.  MIS needs ratios of path pdfs in which one technique samples the
    specular edge forward and another backward, so both deltas must be written in
    the same measure.  In 2D, Snell's law η_i sin θ_i = η_t sin θ_t gives
    η_i cos θ_i dθ_i = η_t cos θ_t dθ_t: the measure dμ = η |cos θ| dθ is preserved
    by refraction (and trivially by reflection).  A delta written in μ is therefore
    the same on both sides of the vertex, and the density of the event in plane
    angle is P · η |cos θ| · δ_μ.  The sub-paths record P · delta_measure for the
    delta vertex's forward and reverse directions; the δ_μ factors cancel in every
    ratio MIS takes.  (Mirror: η = 1 on both sides.)
    """
    c = abs(nx * wx + ny * wy)
    if sd.mat_type[m] == DIELECTRIC:
        return c * (sd.mat_ior_out[m] if nx * wx + ny * wy > 0.0 else sd.mat_ior[m])
    return c


@numba.njit(cache=True)
def delta_pdf_rev(sd, m, nx, ny, wox, woy, wix, wiy):
    """Probability of the reverse delta event (from wi back to wo).

    Mirror: 1.  Dielectric: F for a reflection, 1 − F for a refraction; Fresnel's
    reciprocity makes F the same from either side of the pair, so this equals the
    forward probability, computed here from wi's side so it stands on its own.
    """
    if sd.mat_type[m] == MIRROR:
        return 1.0
    ci = nx * wix + ny * wiy
    co = nx * wox + ny * woy
    if ci > 0.0:
        eta_o, eta_t = sd.mat_ior_out[m], sd.mat_ior[m]
    else:
        eta_o, eta_t = sd.mat_ior[m], sd.mat_ior_out[m]
    F, _ = fresnel_dielectric(abs(ci), eta_o, eta_t)
    return F if ci * co > 0.0 else 1.0 - F
