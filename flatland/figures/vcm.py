"""Vertex connection and merging: the course's way out of the pool ("nearly there").

Lesson 6 and :mod:`flatland.figures.sds` show the failure: under a point light and a
pinhole no bidirectional technique samples the pool's caustic L S D S E, and the
caustic pixels are exactly zero.  Merging at the bottom vertex x_2 (docs/vertex_merging.md)
samples it.  :func:`pool_numbers`, :func:`radius_numbers` and :func:`time_numbers`
compute; :func:`write` draws:

``vcm_pool.png``    the pool under a point light: BPT (exactly 0 on the caustic pixels),
                    VCM, and an independent reference — a round lamp of radius a and
                    radiance Le has the intensity 2a·Le in every direction, like a point
                    light of that intensity, and s = 0 samples its caustic; below, VCM
                    technique by technique: merging at x₂ carries the caustic;
``vcm_radius.png``  the radius trade-off, on a floor under a point light where the exact
                    image is known: bias and variance of merging against r at the same
                    number of iterations (the same time: the times are in the data),
                    against the kernel's prediction — the closed-form image blurred by
                    the 1D box of half-width r;
``vcm_time.png``    RMSE of the caustic pixels against time in the pool with its small
                    lamp: BPT, VCM at a fixed radius, progressive VCM.

The references are independent of the kernels: the round lamp is rendered by BPT's s = 0,
the floor's blurred image is integrated here from its closed form, and the pool's
long reference for the RMSE is BPT (unbiased).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..integrators.bpt import render_techniques
from ..integrators.vcm import render_vcm
from ..reference.quadrature import quadrature_image
from ..reference.scenes import point_light_floor
from ..scene import Material, PointLight, Scene, Shape, load_scene
from ..technique import Technique
from .sds import caustic_pixels, lamp_centre

#: the caustic's path length, L S D S E
K = 4
#: the round lamp of the reference: radius a, radiance Le, a regular polygon of this many sides
LAMP_RADIUS, LAMP_LE, LAMP_SIDES = 0.01, 50.0, 32


def round_lamp(scene: Scene, a: float = LAMP_RADIUS, le: float = LAMP_LE, sides: int = LAMP_SIDES) -> Scene:
    """The pool's lamp replaced by a round lamp (a closed regular polygon, emitting outward
    with radiance ``le``, absorbing) of radius ``a`` at the lamp's centre."""
    c = lamp_centre(scene)
    phi = 2 * math.pi * np.arange(sides) / sides
    bulb = Shape(c + a * np.stack([np.cos(phi), np.sin(phi)], axis=1), ("bulb",), closed=True, name="bulb")
    shapes = [sh for sh in scene.shapes if sh.name != "lamp"] + [bulb]
    mat = Material("bulb", "diffuse", albedo=0.0, emission=le, emission_side="front")
    return replace(scene, shapes=shapes, materials={**scene.materials, "bulb": mat},
                   name=f"{scene.name} (round lamp a = {a:g})")


def round_lamp_intensity(a: float = LAMP_RADIUS, le: float = LAMP_LE, sides: int = LAMP_SIDES) -> float:
    """The round lamp's intensity: Le times the width it shows, 2a for a circle; for the
    polygon its mean width, perimeter / π (it varies by 1 − cos(π/sides) with direction)."""
    return le * sides * 2 * a * math.sin(math.pi / sides) / math.pi


def point_pool(scene: Scene, intensity: float) -> Scene:
    """The pool's lamp replaced by a point light of ``intensity`` at its centre."""
    shapes = [sh for sh in scene.shapes if sh.name != "lamp"]
    light = PointLight(position=tuple(lamp_centre(scene)), intensity=intensity, name="point light")
    return replace(scene, shapes=shapes, lights=[light], name=f"{scene.name} (point light)")


def _region_mean(img, err, mask):
    return float(img[mask].mean()), float(math.sqrt((err[mask] ** 2).sum()) / mask.sum())


def pool_numbers(quick: bool = False, seed: int = 0, pixels: int = 128, radius: float = 0.004) -> dict:
    """BPT, VCM and the round-lamp reference of the pool under a point light, length 4."""
    pool = load_scene("pool").with_camera(pixels=pixels)
    intensity = round_lamp_intensity()
    point = point_pool(pool, intensity)
    caustic = caustic_pixels(pool)["caustic"]
    spp = 16 if quick else 128
    bpt = render_techniques(point, K, spp=spp, seed=seed)
    vcm = render_vcm(point, K, spp=spp, seed=seed, radius=radius)
    ref = render_techniques(round_lamp(pool), K, spp=1024 if quick else 8192, seed=seed + 1)
    vm, ve = _region_mean(vcm.image, vcm.image_stderr, caustic)
    rm, re_ = _region_mean(ref.image, ref.image_stderr, caustic)
    share = vcm.merge_weighted[:, caustic].sum(axis=1) / max(vcm.image[caustic].sum(), 1e-300)
    return dict(pool=pool, caustic=caustic, bpt=bpt, vcm=vcm, ref=ref, radius=radius, spp=spp,
                intensity=intensity, data=dict(
                    spp=spp, radius=radius, intensity=intensity, lamp_radius=LAMP_RADIUS,
                    caustic_pixels=int(caustic.sum()),
                    bpt_caustic_max=float(np.abs(bpt.image[caustic]).max()),
                    vcm_caustic_mean=vm, vcm_caustic_stderr=ve, reference_caustic_mean=rm,
                    reference_caustic_stderr=re_, z=(vm - rm) / math.hypot(ve, re_),
                    merge_share_caustic={int(i): float(s) for i, s in zip(vcm.merge_vertex, share)},
                    seconds=dict(bpt=bpt.seconds, vcm=vcm.seconds, reference=ref.seconds)))


# ------------------------------------------------------------------ the radius trade-off

def floor_blurred(scene: Scene, radius: float, n_u: int = 400) -> np.ndarray:
    """The k = 2 image of ``point_light_floor`` that merging with radius r converges to:
    L_o(x) = ρ/2 · I h / ((x − x_L)² + h²) averaged over |x' − x| < r (the 1D box),
    (ρ/2) I [atan((x − x_L + r)/h) − atan((x − x_L − r)/h)] / (2r), then over each pixel
    (n_u points per pixel in u = tan θ, the pixel's measure).  r = 0 gives the exact image."""
    cam = scene.camera
    light = scene.lights[0]
    lx, h = float(light.position[0]), float(light.position[1])
    rho = next(m for m in scene.materials.values() if m.emission == 0 and m.albedo > 0).albedo
    c = np.asarray(cam.position, float)
    d, rt = np.asarray(cam.direction, float), np.asarray(cam.right, float)
    out = np.empty(cam.pixels)
    for j in range(cam.pixels):
        u = -cam.tan_half + (j + (np.arange(n_u) + 0.5) / n_u) * cam.pixel_width
        w = d[None, :] + u[:, None] * rt[None, :]
        x = c[0] + (-c[1] / w[:, 1]) * w[:, 0] - lx
        if radius == 0:
            L = rho / 2 * light.intensity * h / (x * x + h * h)
        else:
            L = rho / 2 * light.intensity * (np.arctan((x + radius) / h) - np.arctan((x - radius) / h)) / (2 * radius)
        out[j] = L.mean()
    return out


RADII = (0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32)


def radius_numbers(quick: bool = False, seed: int = 0) -> dict:
    """Merging alone (BPM) at k = 2 on the floor under a point light, for each radius:
    squared bias (against the exact image), variance per iteration, time, and the
    kernel's predicted mean (the blurred closed form)."""
    scene = point_light_floor(pixels=32)
    exact = quadrature_image(scene, 2)
    spp = 64 if quick else 512
    rows = []
    for r in RADII:
        res = render_vcm(scene, 2, spp=spp, seed=seed, radius=r, merge_only=True)
        img, err = res.image, res.image_stderr
        pred = floor_blurred(scene, r)
        rows.append(dict(radius=r, seconds=res.seconds, image=img, stderr=err, predicted=pred,
                         bias2=float(np.mean((img - exact) ** 2 - err ** 2)),
                         bias2_predicted=float(np.mean((pred - exact) ** 2)),
                         variance=float(np.mean(err ** 2) * spp),
                         chi2_vs_predicted=float(np.sum(((img - pred) / err) ** 2)),
                         dof=int(scene.camera.pixels)))
    return dict(scene=scene, exact=exact, spp=spp, rows=rows)


# ------------------------------------------------------------------ RMSE against time

def time_numbers(quick: bool = False, seed: int = 0, pixels: int = 64) -> dict:
    """RMSE of the caustic pixels of the pool (its own small lamp) against time: BPT, VCM
    with a fixed radius and progressive VCM, each at doubling sample counts (independent
    seeds), against a long BPT reference (its own variance subtracted)."""
    pool = load_scene("pool").with_camera(pixels=pixels)
    caustic = caustic_pixels(pool)["caustic"]
    ref = render_techniques(pool, K, spp=2048 if quick else 32768, seed=seed + 99)
    counts = (8, 16, 32, 64) if quick else (8, 16, 32, 64, 128, 256, 512)
    methods = {"BPT": lambda n, s: render_techniques(pool, K, spp=n, seed=s),
               "VCM, r = 0.004": lambda n, s: render_vcm(pool, K, spp=n, seed=s, radius=0.004),
               "progressive VCM, r₁ = 0.02, α = 0.8": lambda n, s: render_vcm(pool, K, spp=n, seed=s,
                                                                             radius=0.02, alpha=0.8)}
    out = {}
    for name, run in methods.items():
        run(2, seed)                               # compiled and warm before timing
        pts = []
        for n in counts:
            res = run(n, seed + n)
            d2 = (res.image[caustic] - ref.image[caustic]) ** 2 - ref.image_stderr[caustic] ** 2
            pts.append((res.seconds, n, float(math.sqrt(max(d2.mean(), 0.0)))))
        out[name] = pts
    return dict(pool=pool, caustic=caustic, reference=ref, runs=out)


# ------------------------------------------------------------------ drawing

def _draw_pool(nums, path):
    import matplotlib.pyplot as plt
    pool, caustic, bpt, vcm, ref = (nums[k] for k in ("pool", "caustic", "bpt", "vcm", "ref"))
    d = nums["data"]
    px = np.arange(pool.camera.pixels)
    fig, axes = plt.subplots(2, 1, figsize=(11, 7.4), sharex=True)
    top = 1.15 * max(ref.image.max(), vcm.image.max())
    for ax in axes:
        ax.fill_between(px, 0, top, where=caustic, color="tab:cyan", alpha=0.15, step="mid", lw=0,
                        label="caustic pixels (L S D S E only)")
    ax = axes[0]
    ax.fill_between(px, ref.image - 2 * ref.image_stderr, ref.image + 2 * ref.image_stderr, color="k",
                    alpha=0.18, step="mid", lw=0)
    ax.step(px, ref.image, "k", where="mid", lw=1.1,
            label=f"reference: round lamp a = {LAMP_RADIUS:g} (I = 2aLe), s = 0, ±2σ")
    ax.fill_between(px, vcm.image - 2 * vcm.image_stderr, vcm.image + 2 * vcm.image_stderr,
                    color="tab:red", alpha=0.2, step="mid", lw=0)
    ax.step(px, vcm.image, color="tab:red", where="mid", lw=1.1,
            label=f"VCM, point light, r = {nums['radius']:g}, {nums['spp']} iterations, ±2σ")
    ax.step(px, bpt.image, color="tab:blue", where="mid", lw=1.4,
            label=f"BPT, point light: caustic pixels exactly 0 (max |value| {d['bpt_caustic_max']:g})")
    ax.set_ylim(0, top)
    ax.set_ylabel("radiance, length 4")
    ax.set_title(f"VCM fixes the pool: on the caustic pixels VCM {d['vcm_caustic_mean']:.3f} ± "
                 f"{d['vcm_caustic_stderr']:.3f}, reference {d['reference_caustic_mean']:.3f} ± "
                 f"{d['reference_caustic_stderr']:.3f}", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    ax = axes[1]
    for s in vcm.s:
        if vcm.weighted[s].any():
            ax.step(px, vcm.weighted[s], where="mid", lw=0.9, label=Technique(K, int(s)).label + " (weighted)")
    for j, i in enumerate(vcm.merge_vertex):
        if vcm.merge_weighted[j].any():
            ax.step(px, vcm.merge_weighted[j], where="mid", lw=1.3, ls="--",
                    label=f"{Technique.merge(K, int(i)).label} (weighted)")
    ax.set_ylim(0, top)
    ax.set_xlabel("pixel")
    ax.set_ylabel("radiance, length 4")
    share = d["merge_share_caustic"].get(2, 0.0)
    ax.set_title(f"VCM technique by technique: merging at x₂ (the bottom) carries {share:.0%} of the "
                 "caustic pixels", fontsize=10)
    ax.legend(fontsize=7, loc="upper right", ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=100, facecolor="white")
    plt.close(fig)


def _draw_radius(nums, path):
    import matplotlib.pyplot as plt
    rows = nums["rows"]
    r = np.array([x["radius"] for x in rows])
    b2 = np.array([x["bias2"] for x in rows])
    b2p = np.array([x["bias2_predicted"] for x in rows])
    var = np.array([x["variance"] for x in rows])
    sec = np.array([x["seconds"] for x in rows])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    ax.loglog(r, np.maximum(b2, 1e-12), "o", label="bias², measured (noise subtracted)")
    ax.loglog(r, b2p, "k-", lw=1, label="bias², predicted (the exact image blurred by the box)")
    ax.loglog(r, var, "s", label="variance per iteration, measured")
    ax.loglog(r, var[0] * r[0] / r, "k:", lw=1, label="∝ 1/r")
    ax.loglog(r, b2p[-2] * (r / r[-2]) ** 4, "k--", lw=0.8, label="∝ r⁴ (bias ∝ r²)")
    ax.set_xlabel("merging radius r")
    ax.set_title(f"Merging alone, k = 2, floor under a point light ({nums['spp']} iterations)", fontsize=10)
    ax.legend(fontsize=7)
    ax = axes[1]
    mse = b2 + var / nums["spp"]
    ax.loglog(r, np.sqrt(np.maximum(mse, 1e-24)), "o-", label=f"RMSE after {nums['spp']} iterations")
    ax2 = ax.twinx()
    ax2.plot(r, sec, "x:", color="0.5", label="seconds")
    ax2.set_ylim(0, 1.5 * sec.max())
    ax2.set_ylabel("seconds (the same work at every r)")
    ax.set_xlabel("merging radius r")
    ax.set_title("The speed-for-accuracy knob: a small r is noisy, a large one biased", fontsize=10)
    ax.legend(fontsize=7, loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=100, facecolor="white")
    plt.close(fig)


def _draw_time(nums, path):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.4))
    for name, pts in nums["runs"].items():
        t = [p[0] for p in pts]
        e = [p[2] for p in pts]
        ax.loglog(t, e, "o-", label=name)
    ax.set_xlabel("seconds")
    ax.set_ylabel("RMSE over the caustic pixels")
    ax.set_title("The pool with its small lamp: error against time", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100, facecolor="white")
    plt.close(fig)


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Write vcm_pool.png, vcm_radius.png and vcm_time.png; return their files and numbers."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files, data = [], {}
    pool = pool_numbers(quick, seed)
    _draw_pool(pool, out / "vcm_pool.png")
    files.append(str(out / "vcm_pool.png"))
    data["pool"] = pool["data"]
    rad = radius_numbers(quick, seed)
    _draw_radius(rad, out / "vcm_radius.png")
    files.append(str(out / "vcm_radius.png"))
    data["radius"] = [{k: v for k, v in row.items() if k not in ("image", "stderr", "predicted")}
                      for row in rad["rows"]]
    tim = time_numbers(quick, seed)
    _draw_time(tim, out / "vcm_time.png")
    files.append(str(out / "vcm_time.png"))
    data["time"] = {name: [dict(seconds=t, spp=n, rmse=e) for t, n, e in pts]
                    for name, pts in tim["runs"].items()}
    return {"files": files, "data": data}
