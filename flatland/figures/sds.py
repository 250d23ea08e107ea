"""Where local path sampling fails: the caustics on the bottom of a pool (L S D S E).

Křivánek's course, "Limitations of local path sampling": a pool (the bottom is
diffuse, D) filled with water (specular, S), a pinhole camera and a small light.
The caustic seen through the water is made of paths x_0 x_1 x_2 x_3 x_4 =
L S D S E.  Every technique of bidirectional path tracing builds a path from a light
sub-path and a camera sub-path joined by one connection edge; along L S D S E every
edge has a specular vertex (or the point light, or the pinhole) at one end, and a
connection needs a smooth (non-delta) vertex at both ends:

* s = 1 would connect x_0 (light) to x_1 (water: specular);
* s = 2 would connect x_1 (water) to x_2 (bottom);
* s = 3 would connect x_2 (bottom) to x_3 (water);
* s = 4 (t = 1, light tracing) would connect x_3 (water) to x_4 (the camera);
* s = 0 needs the camera sub-path to hit the light: impossible for a point light;
* s = 5 (t = 0) needs the light sub-path to hit the lens: impossible for a pinhole.

So with a point light and a pinhole no technique samples these paths, and their
MIS combination renders the caustic black (exactly zero, not just noisy).  With a
light of finite size ℓ, s = 0 is left: a camera path that is refracted by the water,
bounces off the bottom and is refracted again must hit the light by chance, with a
probability ∝ ℓ, and then carries Le ∝ 1/ℓ (at constant power): its variance per
sample grows like 1/ℓ.  With a thin lens of aperture a and a point light, t = 0 is
left instead, with variance ∝ 1/a.

:func:`compute` returns the numbers (no drawing); :func:`write` draws the figures:

``sds_path.png``     the slide's diagram: the pool, the point light, the pinhole,
                     one L S D S E path (constructed by tracing refractions), every
                     connection marked impossible, and why;
``sds_zero.png``     every technique's length-4 image under a point light and a
                     pinhole (zero over the caustic pixels), beside the same with a
                     small segment light (s = 0 alone) and a thin lens (t = 0 alone);
``sds_variance.png`` relative variance over the caustic pixels against the light's
                     size and against the lens aperture, log-log, with fitted slopes.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..technique import Technique, techniques_of_length
from ..scene import Camera, PointLight, Scene, compile_scene
from . import draw as dr
from .draw import vertex_name
from .gallery import jsonable
from .page import BACKGROUND, INK, MUTED, WARN, font, mpl_figure, mpl_image, paragraph
from .strips import hatch_box, strip_image

#: the length of L S D S E: x_0 (light) x_1 (water) x_2 (bottom) x_3 (water) x_4 (eye)
CAUSTIC_LENGTH = 4
#: lengths whose images the zero check also reports (k = 4 is the one that must vanish)
CHECK_LENGTHS = (3, 4, 5, 6)
#: the size sweeps (log-spaced, largest first)
SIZE_RANGE = (0.2, 0.0005)


# =====================================================================================
# scene variants
# =====================================================================================

def pool_scene() -> Scene:
    """The built-in pool (segment lamp of length 0.02, pinhole camera)."""
    from ..scene import load_scene
    return load_scene("pool")


def _lamp(scene: Scene):
    """(shape index, shape, material) of the pool's segment lamp."""
    for i, sh in enumerate(scene.shapes):
        m = scene.materials[sh.materials[0]]
        if m.emission > 0:
            return i, sh, m
    raise ValueError(f"{scene.name} has no segment light")


def lamp_power(scene: Scene) -> float:
    """Φ = 2 · Le · length · sides of the scene's segment lamp (docs/conventions.md)."""
    _, sh, m = _lamp(scene)
    a, b = sh.segments()
    length = float(np.hypot(*(b - a).T).sum())
    sides = 2 if m.emission_side == "both" else 1
    return 2.0 * m.emission * length * sides


def lamp_centre(scene: Scene) -> np.ndarray:
    _, sh, _ = _lamp(scene)
    return 0.5 * (sh.points[0] + sh.points[-1])


def with_point_light(scene: Scene) -> Scene:
    """The lamp replaced by a point light at its centre with the same power, 2π I = Φ."""
    i, sh, m = _lamp(scene)
    phi = lamp_power(scene)
    shapes = [s for j, s in enumerate(scene.shapes) if j != i]
    materials = {k: v for k, v in scene.materials.items() if k != m.name}
    light = PointLight(position=tuple(lamp_centre(scene)), intensity=phi / (2 * math.pi),
                       name="point light")
    return replace(scene, shapes=shapes, materials=materials, lights=[light],
                   name=scene.name + " (point light)")


def with_segment_light(scene: Scene, length: float) -> Scene:
    """The lamp resized to ``length`` about its centre, its power kept: Le = Φ / (2 ℓ sides)."""
    i, sh, m = _lamp(scene)
    phi = lamp_power(scene)
    sides = 2 if m.emission_side == "both" else 1
    c = lamp_centre(scene)
    e = sh.points[-1] - sh.points[0]
    e = e / np.hypot(*e)
    pts = np.array([c - 0.5 * length * e, c + 0.5 * length * e])
    shapes = list(scene.shapes)
    shapes[i] = replace(sh, points=pts)
    materials = dict(scene.materials)
    materials[m.name] = replace(m, emission=phi / (2 * length * sides))
    return replace(scene, shapes=shapes, materials=materials,
                   name=f"{scene.name} (light {length:g})")


def with_thin_lens(scene: Scene, aperture: float, focus_distance: float) -> Scene:
    """A thin-lens camera (same position, view and pixels) of the given aperture."""
    return replace(scene.with_camera(type="thin_lens", aperture=float(aperture),
                                     focus_distance=float(focus_distance)),
                   name=f"{scene.name} (lens {aperture:g})")


def size_grid(n: int) -> np.ndarray:
    """n log-spaced sizes from SIZE_RANGE[0] down to SIZE_RANGE[1]."""
    return np.geomspace(SIZE_RANGE[0], SIZE_RANGE[1], n)


# =====================================================================================
# geometry: cast camera rays through the water with the engine's own ray caster
# =====================================================================================

def cast(sd, origins, directions):
    """Closest hits (t, segment) of rays o + t·d (unit d) by kernels.geometry.intersect."""
    from ..kernels.geometry import intersect_many
    o = np.ascontiguousarray(np.broadcast_to(origins, np.shape(directions)), dtype=np.float64)
    d = np.ascontiguousarray(directions, dtype=np.float64)
    t = np.empty(len(d))
    seg = np.empty(len(d), dtype=np.int64)
    intersect_many(sd, o, d, 1e-9, np.inf, t, seg)
    return t, seg


def scatter_specular(sd, seg, d):
    """Refracted and reflected unit directions of rays d hitting dielectric segments seg.

    Snell's law with ``ior`` on the back and ``ior_outside`` on the front; the
    refracted direction is NaN under total internal reflection.  Returns
    (refracted, reflected, entering) with ``entering`` True where the ray came from
    the front (the air side).
    """
    n = sd.seg_n[seg]
    m = sd.seg_mat[seg]
    cos_i = -(d * n).sum(axis=1)
    entering = cos_i > 0
    eta_i = np.where(entering, sd.mat_ior_out[m], sd.mat_ior[m])
    eta_t = np.where(entering, sd.mat_ior[m], sd.mat_ior_out[m])
    nn = np.where(entering[:, None], n, -n)          # normal on the incident side
    ci = np.abs(cos_i)
    r = eta_i / eta_t
    sin2_t = r * r * (1 - ci * ci)
    with np.errstate(invalid="ignore"):
        cos_t = np.sqrt(1 - sin2_t)
    refr = r[:, None] * d + (r * ci - cos_t)[:, None] * nn
    refl = d + 2 * ci[:, None] * nn
    return refr, refl, entering


def pixel_rays(camera: Camera, rays_per_pixel: int):
    """Unit pinhole-ray directions [P, R, 2] at R points spanning each pixel, edges included."""
    P = camera.pixels
    f = np.linspace(0.0, 1.0, rays_per_pixel) if rays_per_pixel > 1 else np.array([0.5])
    f = np.clip(f, 1e-6, 1 - 1e-6)
    u = -camera.tan_half + (np.arange(P)[:, None] + f[None, :]) * camera.pixel_width
    d = camera.direction[None, None, :] + u[..., None] * camera.right[None, None, :]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _material_segments(scene: Scene, sd, mtype: str, name: str | None = None) -> np.ndarray:
    names = list(scene.materials)
    mats = [i for i, n in enumerate(names) if scene.materials[n].type == mtype
            and (name is None or n == name)]
    return np.isin(sd.seg_mat, mats)


def bottom_segments(scene: Scene, sd) -> np.ndarray:
    """Boolean per segment: the pool's bottom (the lowest horizontal diffuse segment)."""
    a, b = sd.seg_a, sd.seg_b
    diffuse = _material_segments(scene, sd, "diffuse") & (sd.seg_light < 0)
    horizontal = np.abs(a[:, 1] - b[:, 1]) < 1e-12
    low = np.min(np.where(diffuse & horizontal, a[:, 1], np.inf))
    return diffuse & horizontal & (a[:, 1] == low)


def caustic_pixels(scene: Scene, rays_per_pixel: int = 33) -> dict:
    """The pixels whose every length-4 path is L S D S E, found by casting rays.

    A pinhole ray through the pixel (``rays_per_pixel`` of them, pixel edges
    included, must all agree) must (1) first hit the water surface from the air,
    (2) once refracted, hit the pool's bottom, and (3) once reflected, leave the
    scene (hit nothing): a reflected ray that met a diffuse surface would give the
    pixel L D D S E paths, which connections do sample.  Pixels passing (1) and (2)
    are "bottom" pixels; those passing all three are the "caustic" pixels.  Then x_3
    is the water, x_2 the bottom, and x_1, seen from the bottom and lit by the light,
    can only be the water again (the water covers the pool from wall to wall, so
    the light sees nothing under it).  Uses kernels.geometry.intersect.
    """
    cam = scene.camera
    if cam.type != "pinhole":
        scene = scene.with_camera(type="pinhole")
        cam = scene.camera
    sd = compile_scene(scene)
    d = pixel_rays(cam, rays_per_pixel)
    P, R, _ = d.shape
    d = d.reshape(-1, 2)
    t1, s1 = cast(sd, np.asarray(cam.position, float), d)
    water = _material_segments(scene, sd, "dielectric")
    bottom = bottom_segments(scene, sd)
    hit_water = (s1 >= 0) & water[np.maximum(s1, 0)]
    ok_bottom = np.zeros(len(d), bool)
    ok_escape = np.zeros(len(d), bool)
    idx = np.flatnonzero(hit_water)
    if idx.size:
        x1 = np.asarray(cam.position, float) + t1[idx, None] * d[idx]
        refr, refl, entering = scatter_specular(sd, s1[idx], d[idx])
        good = entering & np.isfinite(refr).all(axis=1)
        refr = np.where(good[:, None], refr, 0.0)
        t2, s2 = cast(sd, x1, refr / np.maximum(np.linalg.norm(refr, axis=1), 1e-300)[:, None])
        ok_bottom[idx] = good & (s2 >= 0) & bottom[np.maximum(s2, 0)]
        t3, s3 = cast(sd, x1, refl)
        ok_escape[idx] = s3 < 0
    bottom_px = (hit_water & ok_bottom).reshape(P, R).all(axis=1)
    caustic_px = (hit_water & ok_bottom & ok_escape).reshape(P, R).all(axis=1)
    return dict(bottom=bottom_px, caustic=caustic_px, rays_per_pixel=R)


def focus_on_bottom(scene: Scene, pixel: int | None = None, aperture: float = 0.02) -> float:
    """The focus distance that images the bottom, seen through the water, sharply.

    Rays from lens points v ∈ [−a/2, a/2] aimed at the focus-plane point of the
    centre of ``pixel`` (default: the middle caustic pixel) are refracted by the
    water; the focus distance F is the one that makes them meet the bottom at the
    same place (least spread; a grid of F, refined twice around its best value).
    """
    cam = scene.camera
    sd = compile_scene(scene)
    if pixel is None:
        px = np.flatnonzero(caustic_pixels(scene)["caustic"])
        pixel = int(px[len(px) // 2]) if px.size else cam.pixels // 2
    u = -cam.tan_half + (pixel + 0.5) * cam.pixel_width
    c = np.asarray(cam.position, float)
    dvec, r = cam.direction, cam.right
    v = np.linspace(-0.5, 0.5, 9) * aperture
    lens = c[None, :] + v[:, None] * r[None, :]
    bottom = bottom_segments(scene, sd)

    def spread(F):                                   # F: [n] → spread of the bottom hits [n]
        q = c[None, :] + F[:, None] * (dvec + u * r)[None, :]
        w = q[:, None, :] - lens[None, :, :]
        w /= np.linalg.norm(w, axis=-1, keepdims=True)
        o = np.broadcast_to(lens[None], w.shape).reshape(-1, 2)
        w = w.reshape(-1, 2)
        t1, s1 = cast(sd, o, w)
        good = s1 >= 0
        s1 = np.maximum(s1, 0)
        good &= sd.mat_type[sd.seg_mat[s1]] == 2
        x1 = o + np.where(good, t1, 0)[:, None] * w
        refr, _, _ = scatter_specular(sd, s1, w)
        good &= np.isfinite(refr).all(axis=1)
        refr = np.where(good[:, None], refr, [0.0, -1.0])
        t2, s2 = cast(sd, x1, refr)
        good &= (s2 >= 0) & bottom[np.maximum(s2, 0)]
        x = np.where(good, x1[:, 0] + np.where(good, t2, 0) * refr[:, 0], np.nan).reshape(len(F), -1)
        out = np.ptp(x, axis=1)
        return np.where(np.isfinite(out), out, np.inf)

    lo, hi = 0.3, 4.0
    for _ in range(3):
        grid = np.linspace(lo, hi, 201)
        i = int(np.argmin(spread(grid)))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    return float(0.5 * (lo + hi))


def bottom_irradiance(scene: Scene, n_rays: int = 40001, bins: int = 240, smooth: int = 5):
    """Irradiance on the pool bottom from the (point) light through the water, up to a factor.

    Rays uniform in angle (a point light's rays of equal power) over the fan that
    meets the water are refracted once; their landing points' histogram over the
    bottom, smoothed over ``smooth`` bins, is ∝ the irradiance (Fresnel ignored).
    Returns (bin edges, histogram).
    """
    pl = scene if scene.lights else with_point_light(scene)
    sd = compile_scene(pl)
    L = np.asarray(pl.lights[0].position, float)
    bottom = bottom_segments(pl, sd)
    ba, bb = sd.seg_a[bottom], sd.seg_b[bottom]
    x_lo, x_hi = float(min(ba[:, 0].min(), bb[:, 0].min())), float(max(ba[:, 0].max(), bb[:, 0].max()))
    water = _material_segments(pl, sd, "dielectric")
    wa = np.vstack([sd.seg_a[water], sd.seg_b[water]])
    ang = np.arctan2(wa[:, 1] - L[1], wa[:, 0] - L[0])
    th = np.linspace(ang.min(), ang.max(), n_rays)
    d = np.stack([np.cos(th), np.sin(th)], axis=1)
    ta, sa = cast(sd, L, d)
    ok = (sa >= 0) & water[np.maximum(sa, 0)]
    xa = L + np.where(ok, ta, 0)[:, None] * d
    ra, _, _ = scatter_specular(sd, np.maximum(sa, 0), d)
    ok &= np.isfinite(ra).all(axis=1)
    ra = np.where(ok[:, None], ra, [0.0, -1.0])
    tb, sb = cast(sd, xa, ra)
    ok &= (sb >= 0) & bottom[np.maximum(sb, 0)]
    xb = (xa[:, 0] + np.where(ok, tb, 0) * ra[:, 0])[ok]
    hist, edges = np.histogram(xb, bins=bins, range=(x_lo, x_hi))
    hist = np.convolve(hist.astype(float), np.ones(smooth) / smooth, mode="same")
    return edges, hist


def bottom_points(scene: Scene, pixels) -> np.ndarray:
    """Where the pinhole rays through the centres of ``pixels`` meet the bottom (x, NaN if not)."""
    cam = scene.camera
    sd = compile_scene(scene)
    c = np.asarray(cam.position, float)
    u = -cam.tan_half + (np.asarray(pixels) + 0.5) * cam.pixel_width
    w = cam.direction[None, :] + u[:, None] * cam.right[None, :]
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    t1, s1 = cast(sd, c, w)
    ok = (s1 >= 0) & _material_segments(scene, sd, "dielectric")[np.maximum(s1, 0)]
    x1 = c + np.where(ok, t1, 0)[:, None] * w
    refr, _, _ = scatter_specular(sd, np.maximum(s1, 0), w)
    ok &= np.isfinite(refr).all(axis=1)
    refr = np.where(ok[:, None], refr, [0.0, -1.0])
    t2, s2 = cast(sd, x1, refr)
    ok &= (s2 >= 0) & bottom_segments(scene, sd)[np.maximum(s2, 0)]
    return np.where(ok, x1[:, 0] + np.where(ok, t2, 0) * refr[:, 0], np.nan)


def brightest_caustic_pixel(scene: Scene) -> int:
    """The caustic pixel that sees the brightest spot of the bottom's irradiance."""
    pl = scene if scene.lights else with_point_light(scene)
    pl = pl.with_camera(type="pinhole")
    px = np.flatnonzero(caustic_pixels(pl)["caustic"])
    xb = bottom_points(pl, px)
    edges, hist = bottom_irradiance(pl)
    i = np.clip(np.searchsorted(edges, xb) - 1, 0, len(hist) - 1)
    return int(px[int(np.nanargmax(np.where(np.isfinite(xb), hist[i], -1)))])


def caustic_path(scene: Scene, pixel: int | None = None, n_angles: int = 20001) -> dict:
    """One L S D S E path x_0 … x_4 through the pool, constructed by tracing refractions.

    From the pinhole through the centre of ``pixel`` (default: the middle caustic
    pixel) the ray refracts into the water (x_3) and meets the bottom at x_2.  From
    the light (a point at the lamp's centre) rays over a fan of angles refract at
    the surface and meet the bottom; x_1 is where the ray that lands on x_2 crosses
    the surface (found by bracketing the landing point and bisecting the angle).
    Every point is a real hit of the engine's ray caster.  Returns the points and
    the segments they lie on; ``x1_candidates`` lists every refraction point from
    the light that lands on x_2 (a caustic is where several of them merge).
    """
    pl = scene if scene.lights else with_point_light(scene)
    pl = pl.with_camera(type="pinhole")
    sd = compile_scene(pl)
    cam = pl.camera
    if pixel is None:
        pixel = brightest_caustic_pixel(pl)
    bottom = bottom_segments(pl, sd)
    c = np.asarray(cam.position, float)
    u = -cam.tan_half + (pixel + 0.5) * cam.pixel_width
    w = cam.direction + u * cam.right
    w = (w / np.hypot(*w))[None, :]
    t3, s3 = cast(sd, c, w)
    x3 = c + t3[0] * w[0]
    refr, _, _ = scatter_specular(sd, s3, w)
    t2, s2 = cast(sd, x3, refr)
    x2 = x3 + t2[0] * refr[0]
    L = np.asarray(pl.lights[0].position, float)

    def land(theta):
        th = np.atleast_1d(theta)
        d = np.stack([np.cos(th), np.sin(th)], axis=1)
        ta, sa = cast(sd, L, d)
        out = np.full(len(th), np.nan)
        ok = (sa >= 0) & (sd.mat_type[sd.seg_mat[np.maximum(sa, 0)]] == 2)
        if not ok.any():
            return out, None, None
        xa = L + ta[:, None] * d
        rf, _, ent = scatter_specular(sd, np.maximum(sa, 0), d)
        ok &= ent & np.isfinite(rf).all(axis=1)
        rf = np.where(ok[:, None], rf, [0.0, -1.0])
        tb, sb = cast(sd, xa, rf)
        ok &= (sb >= 0) & bottom[np.maximum(sb, 0)]
        with np.errstate(invalid="ignore"):
            xb = xa + tb[:, None] * rf
        out[ok] = xb[ok, 0] - x2[0]
        return out, xa, sa

    th = np.linspace(-math.pi + 1e-3, -1e-3, n_angles)
    f, _, _ = land(th)
    i = np.flatnonzero(np.isfinite(f[:-1]) & np.isfinite(f[1:]) & (np.sign(f[:-1]) != np.sign(f[1:])))
    a_, b_ = th[i], th[i + 1]
    for _ in range(4):                               # refine every bracket at once
        g = a_[:, None] + (b_ - a_)[:, None] * np.linspace(0, 1, 257)[None, :]
        fg = land(g.ravel())[0].reshape(g.shape)
        sgn = np.sign(fg)
        j = np.argmax(np.isfinite(fg[:, :-1]) & np.isfinite(fg[:, 1:]) & (sgn[:, :-1] != sgn[:, 1:]), axis=1)
        a_, b_ = g[np.arange(len(j)), j], g[np.arange(len(j)), j + 1]
    cands = []
    if len(a_):
        val, xa, sa = land(0.5 * (a_ + b_))
        for q in np.flatnonzero(np.isfinite(val) & (np.abs(val) < 1e-9)):
            cands.append((xa[q], int(sa[q])))
    if not cands:
        raise RuntimeError("no refraction path from the light lands on x_2")
    # the candidate whose surface point is nearest the camera ray's (the tidiest drawing)
    x1, s1 = min(cands, key=lambda p: abs(p[0][0] - x3[0]))
    pts = np.array([L, x1, x2, x3, c])
    return dict(points=pts, segments=[-1, s1, int(s2[0]), int(s3[0]), -1], pixel=pixel,
                x1_candidates=np.array([p[0] for p in cands]))


# =====================================================================================
# rendering: the zero check and the size sweeps
# =====================================================================================

def _warm():
    from ..integrators.bpt import render_bpt
    sc = with_point_light(pool_scene()).with_camera(pixels=4)
    render_bpt(sc, 1, 2, spp=1, seed=0)


def zero_check(scene: Scene, spp: int, seed: int, mask: np.ndarray, lengths=CHECK_LENGTHS) -> dict:
    """Every technique's estimate over the masked pixels, for several lengths.

    One bidirectional render (every technique, sub-path reuse, lengths 1 … max) at
    ``spp``.  Returns, per length k, ``max_abs_unweighted[s]``, ``max_abs_weighted[s]``
    and ``max_abs_image`` over the masked pixels, the mean of the image elsewhere, and
    ``can_sample[s]`` (the renderer's scene-level flags: False for s = 0 without an
    area light and t = 0 without a lens; the connections are zeroed path by path, by
    the delta flags of their end points), plus ``result``, the render itself.
    """
    from ..integrators.bpt import render_bpt
    t0 = time.perf_counter()
    r = render_bpt(scene, 1, max(lengths), spp=spp, seed=seed)
    out = {"spp": spp, "seed": seed, "seconds": time.perf_counter() - t0, "lengths": {}}
    for k in lengths:
        res = r.by_length(k)
        out["lengths"][k] = dict(
            max_abs_unweighted=np.abs(res.unweighted[:, mask]).max(axis=1).tolist(),
            max_abs_weighted=np.abs(res.weighted[:, mask]).max(axis=1).tolist(),
            max_abs_image=float(np.abs(res.image[mask]).max()),
            mean_image_elsewhere=float(res.image[~mask].mean()),
            can_sample=res.can_sample.tolist())
    out["result"] = r
    return out


def relative_variance(res, mask: np.ndarray) -> dict:
    """Per-sample relative variance of each technique and of the MIS image over the mask.

    For technique s: V_s = mean_j (σ²_{s,j} n_s) / (mean_j μ_{s,j})², with μ the
    estimate, σ its standard error and n_s the samples behind each pixel (spp, or
    P·spp for t ≤ 1); likewise for the combined image with n = spp.  NaN where the
    estimate is exactly zero (the technique sampled nothing there).
    """
    n = res.samples[:, None]
    var = (res.unweighted_stderr ** 2 * n)[:, mask].mean(axis=1)
    mean = res.unweighted[:, mask].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rv = np.where(mean != 0, var / mean ** 2, np.nan)
    ivar = float((res.image_stderr ** 2 * res.spp)[mask].mean())
    imean = float(res.image[mask].mean())
    return dict(technique=rv.tolist(), technique_mean=mean.tolist(),
                image=ivar / imean ** 2 if imean != 0 else float("nan"), image_mean=imean)


def sweep(kind: str, sizes, spp, seeds, mask: np.ndarray, base: Scene | None = None,
          focus: float | None = None, check_spp=64) -> dict:
    """Relative variance at length 4 over the caustic pixels against the light's size
    (``kind="light"``: segment lamps of constant power, pinhole) or the aperture
    (``kind="lens"``: thin lens focused on the bottom, point light).

    Two renders per size:

    * the variance: the one technique that can sample L S D S E (s = 0 for the
      light, t = 0 for the lens) alone, on its own sub-paths (``independent=True``,
      the same estimator as inside BPT at a fraction of the cost), ``spp`` samples
      per pixel (one number or one per size), once per seed: its relative variance
      per sample (:func:`relative_variance`), the mean over seeds and the standard
      error of that mean;
    * the check: bidirectional path tracing with every technique (sub-path reuse,
      MIS balance), ``check_spp`` per pixel: the largest |estimate| of every other
      technique over the caustic pixels (exactly 0) and the relative variance of
      the combined image per pixel sample.
    """
    from ..integrators.bpt import render_techniques
    base = pool_scene() if base is None else base
    sizes = [float(x) for x in sizes]
    per_size = lambda v: [int(v)] * len(sizes) if np.ndim(v) == 0 else [int(x) for x in v]
    spps, checks = per_size(spp), per_size(check_spp)
    if kind not in ("light", "lens"):
        raise ValueError(f"kind must be 'light' or 'lens', got {kind!r}")
    if kind == "lens" and focus is None:
        focus = focus_on_bottom(with_point_light(base))
    S = CAUSTIC_LENGTH + 2
    left = 0 if kind == "light" else S - 1
    alone = lambda k, s: s == left
    rv, rv_img, means, others, check_rv, check_t, seconds = [], [], [], [], [], [], []
    t0 = time.perf_counter()
    for size, n, nc in zip(sizes, spps, checks):
        if kind == "light":
            sc = with_segment_light(base, size)
        else:
            sc = with_thin_lens(with_point_light(base), size, focus)
        sd = compile_scene(sc)
        ts = time.perf_counter()
        row, row_img, row_mean = [], [], []
        for sd_seed in seeds:
            res = render_techniques(sc, CAUSTIC_LENGTH, spp=n, seed=int(sd_seed), compiled=sd,
                                    techniques=alone, independent=True)
            v = relative_variance(res, mask)
            row.append(v["technique"][left])
            row_img.append(v["image"])
            row_mean.append(v["technique_mean"][left])
        seconds.append(time.perf_counter() - ts)
        rv.append(row)
        rv_img.append(row_img)
        means.append(row_mean)
        ts = time.perf_counter()
        res = render_techniques(sc, CAUSTIC_LENGTH, spp=nc, seed=int(seeds[0]) + 999, compiled=sd)
        check_t.append(time.perf_counter() - ts)
        others.append([float(max(np.abs(res.unweighted[i, mask]).max(), np.abs(res.weighted[i, mask]).max()))
                       if i != left else None for i in range(S)])
        v = relative_variance(res, mask)
        check_rv.append(dict(technique=v["technique"][left], image=v["image"],
                             image_mean=v["image_mean"]))
    rv = np.array(rv, float)
    nseed = rv.shape[1]

    def mean_se(a):
        a = np.asarray(a, float)
        with np.errstate(invalid="ignore"):
            m = np.nanmean(a, axis=1) if np.isfinite(a).any() else np.full(len(a), np.nan)
            cnt = np.isfinite(a).sum(axis=1)
            se = np.nanstd(a, axis=1, ddof=1) / np.sqrt(np.maximum(cnt, 1)) if nseed > 1 \
                else np.full(len(a), np.nan)
        return m.tolist(), se.tolist()

    rv_mean, rv_se = mean_se(rv)
    img_mean, img_se = mean_se(rv_img)
    return dict(kind=kind, sizes=sizes, spp=spps, check_spp=checks, seeds=[int(x) for x in seeds],
                left=left, focus_distance=focus, seconds=seconds, check_seconds=check_t,
                total_seconds=time.perf_counter() - t0, pixels_in_mask=int(mask.sum()),
                relvar=rv.tolist(), relvar_mean=rv_mean, relvar_se=rv_se,
                image_relvar=np.asarray(rv_img).tolist(), image_relvar_mean=img_mean,
                image_relvar_se=img_se, mean=means,
                others_max_abs=others,
                others_all_zero=bool(all(x == 0 for row in others for x in row if x is not None)),
                check_relvar=[c["technique"] for c in check_rv],
                check_image_relvar=[c["image"] for c in check_rv],
                check_image_mean=[c["image_mean"] for c in check_rv])


def loglog_slope(x, y, y_se=None) -> dict:
    """Least-squares slope of log y against log x, with its standard error."""
    x = np.log(np.asarray(x, float))
    y = np.log(np.asarray(y, float))
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    A = np.stack([x, np.ones_like(x)], axis=1)
    coef, res, *_ = np.linalg.lstsq(A, y, rcond=None)
    n = len(x)
    if n > 2:
        sigma2 = float(((y - A @ coef) ** 2).sum()) / (n - 2)
        cov = sigma2 * np.linalg.inv(A.T @ A)
        se = float(math.sqrt(cov[0, 0]))
    else:
        se = float("nan")
    return dict(slope=float(coef[0]), intercept=float(coef[1]), slope_se=se, points=int(n))


# =====================================================================================
# everything, without drawing
# =====================================================================================

SETTINGS = {
    # quick: well under ~40 s with warm kernels; full: a few minutes.  spp ramps
    # from the first number (largest size) to the second (smallest), ∝ size^(−1/2).
    True: dict(zero_spp=256, n_sizes=5, lens_range=(0.2, 0.002), seeds=4,
               light_spp=(256, 4096), lens_spp=(64, 4096),
               light_check=(128, 2048), lens_check=(64, 2048), strip_spp=512),
    False: dict(zero_spp=4096, n_sizes=9, lens_range=SIZE_RANGE, seeds=4,
                light_spp=(512, 8192), lens_spp=(256, 16384),
                light_check=(256, 8192), lens_check=(256, 8192), strip_spp=2048),
}
#: sizes of the example strips in the variance figure (light length / aperture)
STRIP_SIZES = (0.2, 0.01, 0.0005)
STRIP_LENS = (0.2, 0.02, 0.002)


def _spp_ramp(sizes, lo_hi):
    """More samples for smaller sizes: from lo (largest size) to hi (smallest), log-linearly."""
    lo, hi = lo_hi
    s = np.asarray(sizes, float)
    f = np.log(s[0] / s) / max(np.log(s[0] / s[-1]), 1e-12)
    return [int(round(lo * (hi / lo) ** x)) for x in f]


def compute(quick: bool = True, seed: int = 0) -> dict:
    """All the numbers behind the figures (no drawing).

    Keys: ``caustic_pixels`` / ``bottom_pixels`` (pixel indices), ``zero`` (per
    length, every technique's max |estimate| over the caustic pixels under a point
    light and a pinhole; at k = 4 all exactly 0), ``max_abs_caustic`` (the largest of
    those at k = 4, weighted, unweighted and combined), ``light_sweep`` /
    ``lens_sweep`` (relative variances, see :func:`sweep`), ``light_slope`` /
    ``lens_slope`` (log-log fits of the remaining technique's relative variance
    against the size; ``*_image``: of the combined image), ``path`` (the
    constructed L S D S E path) and ``seconds``.  ``_results`` holds render results
    for the figures (not data: :func:`write` drops it).
    """
    from ..integrators.bpt import render_techniques
    cfg = SETTINGS[bool(quick)]
    t_start = time.perf_counter()
    _warm()
    base = pool_scene()
    pl = with_point_light(base)
    px = caustic_pixels(pl)
    mask = px["caustic"]
    if not mask.any():
        raise RuntimeError("no caustic pixels found in the pool")
    zero = zero_check(pl, cfg["zero_spp"], seed, mask)
    bpt_point = zero.pop("result")
    focus = focus_on_bottom(pl)

    seeds = [seed * 1000 + 17 * i + 1 for i in range(cfg["seeds"])]
    sizes = size_grid(cfg["n_sizes"])
    light = sweep("light", sizes, _spp_ramp(sizes, cfg["light_spp"]), seeds, mask, base,
                  check_spp=_spp_ramp(sizes, cfg["light_check"]))
    apertures = np.geomspace(*cfg["lens_range"], cfg["n_sizes"])
    lens = sweep("lens", apertures, _spp_ramp(apertures, cfg["lens_spp"]), seeds, mask, base,
                 focus, check_spp=_spp_ramp(apertures, cfg["lens_check"]))
    fits = {}
    for name, sw in (("light", light), ("lens", lens)):
        fits[name + "_slope"] = loglog_slope(sw["sizes"], sw["relvar_mean"])
        fits[name + "_slope_image"] = loglog_slope(sw["sizes"], sw["image_relvar_mean"])

    # images for the figures: the shipped lamp (0.02) and a thin lens, every technique,
    # and the remaining technique alone at a few sizes, all at one spp
    from ..integrators.bpt import render_bpt
    n = cfg["strip_spp"]
    bpt_lamp = render_bpt(base, 1, max(CHECK_LENGTHS), spp=n, seed=seed + 7)
    bpt_lens = render_bpt(with_thin_lens(pl, 0.02, focus), 1, max(CHECK_LENGTHS), spp=n,
                          seed=seed + 9)
    strips_light = [render_techniques(with_segment_light(base, x), CAUSTIC_LENGTH, spp=n,
                                      seed=seed + 11, techniques=lambda k, s: s == 0,
                                      independent=True) for x in STRIP_SIZES]
    strips_lens = [render_techniques(with_thin_lens(pl, x, focus), CAUSTIC_LENGTH, spp=n,
                                     seed=seed + 13, techniques=lambda k, s: s == k + 1,
                                     independent=True) for x in STRIP_LENS]
    path = caustic_path(pl)
    k4 = zero["lengths"][CAUSTIC_LENGTH]
    return dict(
        quick=bool(quick), seed=seed, length=CAUSTIC_LENGTH,
        lamp_length=float(np.hypot(*np.subtract(*_lamp(base)[1].points[[-1, 0]]))),
        lamp_power=lamp_power(base), point_intensity=pl.lights[0].intensity,
        lamp_centre=lamp_centre(base).tolist(), focus_distance=focus,
        caustic_pixels=np.flatnonzero(mask).tolist(),
        bottom_pixels=np.flatnonzero(px["bottom"]).tolist(),
        rays_per_pixel=px["rays_per_pixel"], pixels=int(pl.camera.pixels),
        zero=zero,
        max_abs_caustic=max(max(k4["max_abs_unweighted"]), max(k4["max_abs_weighted"]),
                            k4["max_abs_image"]),
        light_sweep=light, lens_sweep=lens, **fits,
        strip_spp=n, strip_sizes=list(STRIP_SIZES), strip_apertures=list(STRIP_LENS),
        path=dict(points=path["points"].tolist(), segments=path["segments"],
                  pixel=path["pixel"], x1_candidates=path["x1_candidates"].tolist()),
        seconds=time.perf_counter() - t_start,
        _results=dict(point=bpt_point, lamp=bpt_lamp, lens=bpt_lens,
                      strips_light=strips_light, strips_lens=strips_lens),
    )


# =====================================================================================
# drawing
# =====================================================================================

CAUSTIC = (236, 150, 30)        # the caustic pixels' marker
SPECULAR = (60, 140, 210)


def _runs(mask) -> list[tuple[int, int]]:
    """[(first, last + 1)] of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _caustic_bar(draw, x0, y, w, mask, h=5):
    P = len(mask)
    for a, b in _runs(mask):
        draw.rectangle((x0 + a * w / P, y, x0 + b * w / P - 1, y + h - 1), fill=CAUSTIC)


def _num(v, fmt=".2f") -> str:
    """A number with a proper minus sign."""
    return format(v, fmt).replace("-", "−")


#: why each technique of L S D S E fails (point light, pinhole): (s, short, reason)
def technique_reasons(k: int = CAUSTIC_LENGTH) -> list[tuple[int, str, str]]:
    delta = np.zeros(k + 1, bool)
    delta[[1, k - 1]] = True    # x₁ and x_{k−1} on the water
    out = []
    for technique in techniques_of_length(k):
        s, t = technique.s, technique.t
        why = technique.reason(technique.obstacle(delta, point_light=True, pinhole=True), explain=True)
        out.append((s, f"s = {s}, t = {t}  ({technique.name})", why))
    return out


def path_figure(data: dict, size=(1560, 860)) -> Image.Image:
    """The slide: the pool, the point light, the pinhole and one L S D S E path."""
    pl = with_point_light(pool_scene())
    sd = compile_scene(pl)
    W, H = size
    panel_w = 600
    view = (-1.02, -0.92, 1.02, 0.97)
    canvas, tf = dr.draw_scene(pl, size=(W - panel_w, H), view=view, wedge_length=0.32)
    _tint_water(canvas, tf, pl)
    _draw_light_fan(canvas, tf, pl, sd)
    _draw_caustic_band(canvas, tf, pl)
    _draw_caustic_path(canvas, tf, data)
    _draw_scene_notes(ImageDraw.Draw(canvas), tf, np.asarray(pl.lights[0].position, float))
    img = Image.new("RGB", (W, H), BACKGROUND)
    img.paste(dr.finish(canvas, tf), (0, 0))
    _explain_path(ImageDraw.Draw(img), data, W - panel_w + 10, panel_w)
    return img


def _overlay(canvas) -> tuple[Image.Image, ImageDraw.ImageDraw]:
    """A transparent layer the size of the canvas, and a pen on it."""
    layer = Image.new("RGBA", canvas.size, (0, 0, 0, 0))
    return layer, ImageDraw.Draw(layer)


def _tint_water(canvas, tf, pl: Scene):
    """The water, tinted light blue (from its surface down to the pool's bottom)."""
    water = next(sh for sh in pl.shapes if pl.materials[sh.materials[0]].type == "dielectric")
    poly = np.vstack([water.points, [[-0.6, -0.8], [0.6, -0.8]]])
    layer, d = _overlay(canvas)
    d.polygon([tuple(p) for p in tf.canvas(poly)], fill=(120, 180, 230, 46))
    canvas.alpha_composite(layer)


def _draw_light_fan(canvas, tf, pl: Scene, sd):
    """A fan of light rays refracted by the waves: they bunch up into caustics on the bottom."""
    C, px = tf.canvas, tf.px
    L = np.asarray(pl.lights[0].position, float)
    th = np.linspace(math.atan2(-0.13 - L[1], -0.6 - L[0]), math.atan2(-0.13 - L[1], 0.6 - L[0]), 121)
    d = np.stack([np.cos(th), np.sin(th)], axis=1)
    t1, s1 = cast(sd, L, d)
    ok = (s1 >= 0) & (sd.mat_type[sd.seg_mat[np.maximum(s1, 0)]] == 2)
    x1 = L + np.where(ok, t1, 0)[:, None] * d
    refr, _, _ = scatter_specular(sd, np.maximum(s1, 0), d)
    ok &= np.isfinite(refr).all(axis=1)
    refr = np.where(ok[:, None], refr, [0.0, -1.0])
    t2, s2 = cast(sd, x1, refr)
    ok &= s2 >= 0
    x2 = x1 + np.where(ok, t2, 0)[:, None] * refr
    fan, fd = _overlay(canvas)
    for i in np.flatnonzero(ok):
        fd.line([tuple(C(L)), tuple(C(x1[i]))], fill=dr.EMITTER_EDGE + (38,), width=round(px(1)))
        fd.line([tuple(C(x1[i])), tuple(C(x2[i]))], fill=dr.EMITTER_EDGE + (70,), width=round(px(1)))
    canvas.alpha_composite(fan)


def _draw_caustic_band(canvas, tf, pl: Scene):
    """The caustic: the irradiance on the bottom, as an orange band whose opacity follows it."""
    C, px = tf.canvas, tf.px
    edges, hist = bottom_irradiance(pl)
    glow, gd = _overlay(canvas)
    top = hist.max() if hist.max() > 0 else 1.0
    for i, hv in enumerate(hist):
        a_ = C((edges[i], -0.8))
        b_ = C((edges[i + 1], -0.8))
        gd.rectangle([a_[0], a_[1] - px(22), b_[0], a_[1] - px(2.5)],
                     fill=(255, 150, 20, int(235 * min(1.0, hv / top) ** 0.8)))
    canvas.alpha_composite(glow)


def _draw_caustic_path(canvas, tf, data: dict):
    """The L S D S E path, and the other refraction paths from the light onto x_2 (a
    caustic is where several of them meet); every edge crossed out, the vertices named."""
    C, px = tf.canvas, tf.px
    P = np.asarray(data["path"]["points"], float)
    cand, cd_ = _overlay(canvas)
    for q in np.asarray(data["path"]["x1_candidates"], float):
        cd_.line([tuple(C(P[0])), tuple(C(q)), tuple(C(P[2]))], fill=dr.LIGHT_PATH + (110,),
                 width=round(px(1.4)))
    canvas.alpha_composite(cand)
    draw = ImageDraw.Draw(canvas)
    PC = C(P)
    for i in range(4):
        color = dr.LIGHT_PATH if i < 2 else dr.CAMERA_PATH
        draw.line([tuple(PC[i]), tuple(PC[i + 1])], fill=color, width=round(px(3.2)))
    _cross_out_connections(draw, tf, PC)
    _draw_path_vertices(draw, tf, PC)


def _cross_out_connections(draw, tf, PC):
    """Impossible connections: a red cross on each edge of the path, with the technique."""
    px = tf.px
    f_badge = font(round(px(15)), bold=True)
    badge_at = [0.45, 0.5, 0.55, 0.62]
    for i in range(4):
        c = PC[i] + badge_at[i] * (PC[i + 1] - PC[i])
        r = px(11)
        draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=(255, 255, 255), outline=WARN,
                     width=round(px(2.2)))
        q = r * 0.5
        for sgn in (-1, 1):
            draw.line([(c[0] - q, c[1] - sgn * q), (c[0] + q, c[1] + sgn * q)], fill=WARN,
                      width=round(px(2.6)))
        e = PC[i + 1] - PC[i]
        n = np.array([e[1], -e[0]]) / np.hypot(*e)
        if n[0] < 0:
            n = -n
        lab = c + n * px(24)
        draw.text(tuple(lab), f"s = {i + 1}", font=f_badge, fill=WARN, anchor="lm",
                  stroke_width=round(px(3)), stroke_fill=BACKGROUND)


def _draw_path_vertices(draw, tf, PC):
    """The inner vertices (white: specular, grey: diffuse) and every vertex's name and kind."""
    px = tf.px
    kinds = ["L", "S", "D", "S", "E"]
    for i in (1, 2, 3):
        c = PC[i]
        r = px(6.5 if i != 2 else 5)
        fill = (255, 255, 255) if kinds[i] == "S" else dr.DIFFUSE
        draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=fill,
                     outline=SPECULAR if kinds[i] == "S" else INK, width=round(px(2.4)))
    f_lab = font(round(px(17)), bold=True)
    offs = {0: (28, -4), 1: (-4, -30), 2: (-40, -24), 3: (-30, -24), 4: (30, -14)}
    for i in range(5):
        c = PC[i] + px(np.array(offs[i], float))
        draw.text(tuple(c), f"{vertex_name(i)} {kinds[i]}", font=f_lab, fill=INK, anchor="mm",
                  stroke_width=round(px(3)), stroke_fill=BACKGROUND)


def _draw_scene_notes(draw, tf, L):
    """Why s = 0 and t = 0 fail, beside the light and the camera; the surfaces named."""
    C, px = tf.canvas, tf.px
    f_note = font(round(px(15)))
    note0 = C(L) + px(np.array([24, 20.0]))
    draw.text(tuple(note0), "s = 0: a camera path cannot hit a point light", font=f_note,
              fill=WARN, stroke_width=round(px(3)), stroke_fill=BACKGROUND)
    draw.text(tuple(C((-0.56, 0.965))), "t = 0: a light path cannot\nhit a pinhole", font=f_note,
              fill=WARN, stroke_width=round(px(3)), stroke_fill=BACKGROUND, spacing=round(px(3)))
    f_small = font(round(px(14)))
    draw.text(tuple(C((0.0, -0.8)) + px(np.array([0, 30.0]))),
              "diffuse bottom (D): the light's caustics (orange), focused by the waves",
              font=f_small, fill=MUTED, anchor="mt")
    draw.text(tuple(C((0.61, -0.135)) + px(np.array([6, 0.0]))), "water (S)", font=f_small,
              fill=SPECULAR, anchor="lm")


def _explain_path(dd, data: dict, x0: int, panel_w: int):
    """The text panel beside the diagram: why each technique fails, and what was measured."""
    y = 30
    dd.text((x0, y), "L S D S E: no technique samples it", font=font(28, bold=True), fill=INK)
    y += 50
    y = paragraph(dd, (x0, y), "A pool (diffuse bottom D, water surface S), a point light L "
                  "and a pinhole camera E.  A technique (s, t) joins s light-path vertices to "
                  "t camera-path vertices by one connection edge, which needs a smooth vertex "
                  "at both ends.  On this path every edge has a specular vertex at one end, "
                  "and neither end can be hit:", font(17), panel_w - 40, fill=(60, 60, 60))
    y += 4
    y = paragraph(dd, (x0, y), "Orange: the path's light half x₀ x₁ x₂; blue: its camera half "
                  "x₂ x₃ x₄.  They meet at x₂ but nothing can join them:", font(17),
                  panel_w - 40, fill=(60, 60, 60))
    y += 12
    f_row, f_why = font(17, bold=True), font(16)
    for s, short, why in technique_reasons():
        c = (x0 + 10, y + 11)
        dd.ellipse([c[0] - 9, c[1] - 9, c[0] + 9, c[1] + 9], outline=WARN, width=2)
        dd.line([(c[0] - 4.5, c[1] - 4.5), (c[0] + 4.5, c[1] + 4.5)], fill=WARN, width=3)
        dd.line([(c[0] - 4.5, c[1] + 4.5), (c[0] + 4.5, c[1] - 4.5)], fill=WARN, width=3)
        dd.text((x0 + 30, y), short, font=f_row, fill=INK)
        y = paragraph(dd, (x0 + 30, y + 23), why, f_why, panel_w - 70, fill=(70, 70, 70))
        y += 8
    y += 8
    n_px = len(data["caustic_pixels"])
    msg = (f"Measured (k = 4, {data['zero']['spp']} spp, all techniques): over the {n_px} caustic "
           f"pixels every technique's estimate, weighted or not, and the MIS image are exactly 0 "
           f"(largest |value|: {data['max_abs_caustic']:g}).  The caustic is not noisy: it is "
           f"missing.")
    y = paragraph(dd, (x0, y), msg, font(17, bold=True), panel_w - 40, fill=WARN)
    y += 10
    ls, lens = data["light_slope"], data["lens_slope"]
    msg = (f"Give the light a length ℓ and s = 0 alone is left, its relative variance "
           f"∝ 1/ℓ (fitted exponent {_num(ls['slope'])}); give the camera an aperture a and t = 0 "
           f"alone is left, ∝ 1/a (exponent {_num(lens['slope'])}).  The thin orange lines: the "
           f"{len(data['path']['x1_candidates'])} refraction paths from the light that land on "
           f"x₂, focused there by the waves.  See sds_variance.png.")
    paragraph(dd, (x0, y), msg, font(16), panel_w - 40, fill=(70, 70, 70))


def zero_figure(data: dict, results: dict) -> Image.Image:
    """Every technique's length-4 image in three pools: point light + pinhole, a small
    segment lamp + pinhole, a point light + thin lens; caustic pixels marked."""
    P = data["pixels"]
    mask = np.zeros(P, bool)
    mask[data["caustic_pixels"]] = True
    cols = [("point light + pinhole", results["point"], "point"),
            (f"lamp of length {data['lamp_length']:g} + pinhole", results["lamp"], "lamp"),
            ("point light + thin lens, a = 0.02", results["lens"], "lens")]
    S = CAUSTIC_LENGTH + 2
    ppx = 3
    cw, sh = P * ppx, 30
    label_w, gap_x = 300, 34
    head_top = 150
    row_h = sh + 38
    rows = ["all"] + list(range(S)) + ["mis"]
    W = 32 + label_w + len(cols) * (cw + gap_x) + 10
    H = head_top + 70 + len(rows) * row_h + 150
    img = Image.new("RGB", (W, H), BACKGROUND)
    d = ImageDraw.Draw(img)
    _zero_header(d, data, int(mask.sum()), W)
    for ri, row in enumerate(rows):
        y = head_top + 60 + ri * row_h
        d.text((32, y + sh / 2), _zero_row_label(row), font=font(16), fill=INK, anchor="lm")
    for ci, (title, bpt, key) in enumerate(cols):
        x = 32 + label_w + ci * (cw + gap_x)
        _zero_column(img, d, (x, head_top), title, bpt, key, rows, row_h, (cw, sh), mask)
    _zero_footer(d, data, head_top + 60 + len(rows) * row_h + 6, W)
    return img


def _zero_header(d, data: dict, n_caustic: int, W: int):
    """The zero figure's title and what its rows and columns are."""
    d.text((32, 18), "The pool's caustic (L S D S E), technique by technique: under a point "
           "light and a pinhole, all exactly zero", font=font(24, bold=True), fill=INK)
    spp_z, spp_s = data["zero"]["spp"], data["strip_spp"]
    paragraph(d, (32, 58), f"Length-4 images, one row per technique s (t = 5 − s), each on its own "
              f"(unweighted); the last row is their MIS combination (balance heuristic), the "
              f"first the whole BPT image (lengths 1 … 6).  Orange bars: the {n_caustic} "
              f"caustic pixels, where the camera sees the pool bottom through the water and every "
              f"length-4 path is L S D S E.  Point light: the lamp's power, 2πI = Φ = "
              f"{data['lamp_power']:.3g} W (half of it upward).  {spp_z} spp (first column), "
              f"{spp_s} spp (others).  Each column has one exposure for its k = 4 rows (W·m⁻¹·rad⁻¹, "
              f"sRGB), so what a technique does elsewhere shows.",
              font(16), W - 64, fill=(70, 70, 70))


def _zero_row_label(row) -> str:
    """The label of a row of the zero figure: "all" (the BPT image), "mis", or technique s."""
    if row == "all":
        return "BPT image, all lengths"
    if row == "mis":
        return "k = 4, MIS combined"
    return "k = 4, " + Technique(CAUSTIC_LENGTH, row).label.replace("  ", " ")


def _zero_column(img, d, xy, title: str, bpt, key: str, rows, row_h: int, size, mask):
    """One pool of the zero figure: its exposures, then one strip per row with the value
    over the caustic pixels (hatched where the technique cannot sample the scene)."""
    x, head_top = xy
    cw, sh = size
    S = CAUSTIC_LENGTH + 2
    f_note = font(13)
    r4 = bpt.by_length(CAUSTIC_LENGTH)
    white_all = float(np.percentile(bpt.image, 99)) or 1.0
    k4 = [r4.unweighted[i] for i in range(S) if r4.can_sample[i]] + [r4.image]
    pos = np.concatenate(k4)
    pos = pos[pos > 0]
    white_k4 = float(np.percentile(pos, 99)) if pos.size else 1.0
    d.text((x, head_top), title, font=font(18, bold=True), fill=INK)
    d.text((x, head_top + 26), f"white: {white_all:.3g} (first row), {white_k4:.3g} (k = 4 rows)",
           font=font(13), fill=MUTED)
    for ri, row in enumerate(rows):
        y = head_top + 60 + ri * row_h
        _caustic_bar(d, x, y - 7, cw, mask)
        if row == "all":
            vals, able = bpt.image, True
        elif row == "mis":
            vals, able = r4.image, True
        else:
            vals, able = r4.unweighted[row], bool(r4.can_sample[row])
        box = (x, y, x + cw, y + sh)
        if not able:
            why = "no point light to hit" if row == 0 and key != "lamp" else "no lens to hit"
            hatch_box(img, box, "cannot sample: " + why, f_note)
            d.rectangle(box, outline=(180, 180, 176))
            continue
        img.paste(strip_image(vals, cw, sh, white_all if row == "all" else white_k4), (x, y))
        d.rectangle(box, outline=(180, 180, 176))
        vm = np.asarray(vals)[mask]
        if row == "all":
            note = f"caustic pixels: mean {vm.mean():.3g}"
        elif np.all(vm == 0):
            note = "caustic pixels: exactly 0"
        else:
            note = f"caustic pixels: mean {vm.mean():.3g}"
        color = WARN if (row != "all" and np.all(vm == 0)) else MUTED
        if key == "point" and row != "all":
            color = WARN
        d.text((x, y + sh + 3), note, font=f_note, fill=color)


def _zero_footer(d, data: dict, y: int, W: int):
    """Below the zero figure: the caustic pixels' legend and what the rows show."""
    longer = ""
    zl = data["zero"]["lengths"]
    ks = [k for k in sorted(zl, key=int) if int(k) > CAUSTIC_LENGTH]
    if ks:
        vals = ", ".join(f"k = {k}: {zl[k]['max_abs_image']:.2g}" for k in ks)
        longer = (f"  Longer paths do reach these pixels under the point light (largest combined "
                  f"value there, {vals}): L D S D S E (a wall above the water line, water, bottom, "
                  f"water) and L S D D S E (water, bottom, a wall under water) have an L–D or D–D edge to connect along — hence the dim bottom "
                  f"in the first row.  Only the caustic itself, L S D S E, is lost.")
    f_note = font(13)
    d.rectangle((32, y + 4, 60, y + 9), fill=CAUSTIC)
    y = paragraph(d, (70, y - 2), "caustic pixels (found by casting the camera's rays: they "
                  "hit the water, refract to the bottom, and their reflection leaves the scene)",
                  f_note, W - 120, fill=MUTED)
    paragraph(d, (32, y + 8), "Point light + pinhole: s = 1 … 4 each need a connection at a "
              "smooth vertex; along L S D S E every edge touches the water (specular), so every "
              "one of them is exactly 0 there — and so is the MIS image.  A lamp of finite size "
              "leaves s = 0 alone (the camera path hits the lamp by chance); a lens leaves t = 0 "
              "alone (the light path hits the lens by chance).  Outside the caustic pixels the "
              "other techniques are at work (the ground and the walls)." + longer,
              font(15), W - 64, fill=(60, 60, 60))


def variance_figure(data: dict, results: dict, size=(1560, 1080)) -> Image.Image:
    """Relative variance against the light's length and the aperture, log-log, with strips."""
    W, H = size
    plot_h = 600
    H = plot_h + 370
    img = Image.new("RGB", (W, H), BACKGROUND)
    img.paste(_variance_plots(data, W, plot_h), (0, 0))
    d = ImageDraw.Draw(img)
    P = data["pixels"]
    mask = np.zeros(P, bool)
    mask[data["caustic_pixels"]] = True
    y0 = plot_h + 10
    _remaining_technique_strips(img, d, data, results, mask, y0, W)
    _variance_caption(d, data, mask, y0 + 66 + 3 * 62 + 6, W)
    return img


def _variance_plots(data: dict, W: int, plot_h: int) -> Image.Image:
    """The two log-log plots: relative variance against ℓ (light) and against a (lens)."""
    fig = mpl_figure((W, plot_h))
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.86, bottom=0.12, wspace=0.22)
    for ax, key, slope_key, xl, tech, other in (
            (axes[0], "light_sweep", "light_slope", "light length ℓ (constant power)",
             "s = 0 alone (camera path hits the light)", "s = 1 … 4: exactly 0 (connections at S)\nt = 0: no lens"),
            (axes[1], "lens_sweep", "lens_slope", "lens aperture a (point light)",
             "t = 0 alone (light path hits the lens)\nper light sub-path", "s = 1 … 4: exactly 0 (connections at S)\ns = 0: point light")):
        _plot_sweep(ax, data, key, slope_key, xl, tech, other)
    axes[0].set_title("segment light of length ℓ, pinhole camera", fontsize=13)
    axes[1].set_title("thin lens of aperture a (focused on the bottom), point light", fontsize=13)
    fig.suptitle("Only one technique is left for L S D S E, and it degrades as the light "
                 "(or the lens) shrinks", fontsize=16, fontweight="bold")
    return mpl_image(fig)


def _plot_sweep(ax, data: dict, key: str, slope_key: str, xl: str, tech: str, other: str):
    """One size sweep: the remaining technique's relative variance, its fit, and BPT's."""
    sw = data[key]
    x = np.asarray(sw["sizes"])
    y = np.asarray(sw["relvar_mean"])
    e = np.asarray(sw["relvar_se"])
    ax.errorbar(x, y, yerr=2 * np.nan_to_num(e), fmt="o", ms=7, color="#2266c4", capsize=3,
                label=tech, zorder=3)
    fit = data[slope_key]
    xx = np.geomspace(x.min(), x.max(), 50)
    sym = "ℓ" if key == "light_sweep" else "a"
    ax.plot(xx, np.exp(fit["intercept"]) * xx ** fit["slope"], "-", color="#2266c4", lw=1.2,
            alpha=0.7, label=f"least-squares fit: ∝ {sym} to the power "
                             f"{_num(fit['slope'])} ± {fit['slope_se']:.2f}")
    yi = np.asarray(sw["check_image_relvar"])
    ax.plot(x, yi, "s", mfc="none", ms=9, mew=1.6, color="#c44e22",
            label="BPT, all techniques, MIS image\nper pixel sample")
    if key == "lens_sweep":
        ax.plot(xx, np.exp(data["lens_slope_image"]["intercept"]) * xx ** fit["slope"], ":",
                color="#c44e22", lw=1.0, alpha=0.7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{v:.2g}" for v in x], fontsize=9)
    ax.minorticks_off()
    ax.invert_xaxis()
    ax.set_xlabel(xl + "  →  smaller", fontsize=12)
    ax.set_ylabel("relative variance per sample, caustic pixels", fontsize=11)
    ax.grid(True, which="both", alpha=0.25)
    h, lab = ax.get_legend_handles_labels()
    order = [lab.index(tech), lab.index(next(l for l in lab if l.startswith("least"))),
             lab.index(next(l for l in lab if l.startswith("BPT")))]
    ax.legend([h[i] for i in order], [lab[i] for i in order], fontsize=10, loc="upper left",
              frameon=False)
    ax.text(0.98, 0.04, other, transform=ax.transAxes, ha="right", va="bottom", fontsize=10,
            color="#7a2020")
    ax.set_facecolor((1, 1, 1))


def _remaining_technique_strips(img, d, data: dict, results: dict, mask, y0: int, W: int):
    """The remaining technique's length-4 image at three light lengths and three apertures."""
    P = data["pixels"]
    n = data["strip_spp"]
    d.text((32, y0), f"The remaining technique's length-4 image at {n} spp (lower strips: "
           "smaller light / lens, same power, same number of samples)", font=font(17, bold=True), fill=INK)
    half = (W - 96) // 2
    cw = (half - 130) // P * P
    for gi, (res_list, sizes, name) in enumerate(((results["strips_light"], data["strip_sizes"], "ℓ"),
                                                  (results["strips_lens"], data["strip_apertures"], "a"))):
        x = 32 + gi * (half + 32)
        left = 0 if gi == 0 else CAUSTIC_LENGTH + 1
        white = float(np.percentile(res_list[0].unweighted[left][mask], 99)) or 1.0
        d.text((x, y0 + 34), ("s = 0 alone, pinhole" if gi == 0 else "t = 0 alone, point light")
               + f"   (white = {white:.3g})", font=font(15), fill=MUTED)
        for i, (r, sz) in enumerate(zip(res_list, sizes)):
            y = y0 + 66 + i * 62
            d.text((x, y + 14), f"{name} = {sz:g}", font=font(16), fill=INK, anchor="lm")
            xs = x + 110
            _caustic_bar(d, xs, y - 7, cw, mask)
            img.paste(strip_image(r.unweighted[left], cw, 30, white), (xs, y))
            d.rectangle((xs, y, xs + cw, y + 30), outline=(180, 180, 176))
            v = relative_variance(r, mask)["technique"][left]
            d.text((xs, y + 33), f"relative variance {v:.3g}", font=font(13), fill=MUTED)


def _variance_caption(d, data: dict, mask, y: int, W: int):
    """What the variance figure measured, and what it shows."""
    P = data["pixels"]
    ls = data["light_slope"]
    ln = data["lens_slope"]
    m_l = np.nanmean(np.asarray(data["light_sweep"]["mean"], float), axis=1)
    m_a = np.nanmean(np.asarray(data["lens_sweep"]["mean"], float), axis=1)
    txt = (f"Relative variance = (mean over the {mask.sum()} caustic pixels of the per-sample "
           f"variance) / (their mean)², one point per size: mean of {len(data['light_sweep']['seeds'])} "
           f"seeds, error bars ±2 standard errors.  s = 0 must hit a light of length ℓ (probability "
           f"∝ ℓ) and then carries Le ∝ 1/ℓ, so its variance grows like 1/ℓ: measured slope "
           f"{_num(ls['slope'])} ± {ls['slope_se']:.2f}; t = 0 likewise with the aperture: "
           f"{_num(ln['slope'])} ± {ln['slope_se']:.2f}.  In the limit (point light, pinhole) nothing "
           f"is left.  The mean over the caustic pixels hardly changes (s = 0: {min(m_l):.2f} … "
           f"{max(m_l):.2f}; t = 0: {min(m_a):.2f} … {max(m_a):.2f}): it is the noise that grows, "
           f"as the strips show.  The MIS image has the same variance as the technique left (on the lens side "
           f"per pixel sample, which is P = {P} light sub-paths): MIS cannot help when there is "
           f"only one technique to choose.")
    paragraph(d, (32, y), txt, font(15), W - 64, fill=(60, 60, 60))


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """compute() and draw ``sds_path.png``, ``sds_zero.png``, ``sds_variance.png``.

    Returns {"files": [paths], "data": numbers (JSON-ready)}.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = compute(quick=quick, seed=seed)
    results = data.pop("_results")
    t0 = time.perf_counter()
    files = []
    for name, make in (("sds_path.png", lambda: path_figure(data)),
                       ("sds_zero.png", lambda: zero_figure(data, results)),
                       ("sds_variance.png", lambda: variance_figure(data, results))):
        p = out / name
        make().save(p)
        files.append(str(p))
    data["draw_seconds"] = time.perf_counter() - t0
    return {"files": files, "data": jsonable(data)}


