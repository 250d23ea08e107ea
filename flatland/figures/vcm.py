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
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..integrators.bpt import render_techniques
from ..integrators.vcm import render_vcm
from ..reference.quadrature import quadrature_image
from ..reference.scenes import point_light_floor
from ..scene import Material, PointLight, Scene, Shape, load_scene
from ..technique import Technique
from .page import pyplot_figure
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

#: where the blocker of ``point_light_floor(blocker=True)`` casts its shadow (x) and sits
SHADOW = (5.0 / 7.0, 9.0 / 7.0)
BLOCKER_Y, BLOCKER_X = 0.3, (0.8, 1.2)


def _floor_antiderivative(x, h):
    """∫ h / ((x' − 1)² + h²) dx' = atan((x − 1)/h)."""
    return np.arctan((x - 1.0) / h)


def floor_blurred(scene: Scene, radius: float, n_u: int = 400) -> np.ndarray:
    """The k = 2 image of ``point_light_floor`` (with or without its blocker) that merging
    with radius r converges to, from the closed form: the floor's outgoing radiance
    L_o(x) = ρ/2 · I h / ((x − x_L)² + h²), zero in the blocker's shadow, averaged over the
    1D box |x' − x| < r,

        L_r(x) = (ρ I / 2) / (2r) · Σ over the lit parts [a, b] of [x − r, x + r] of
                 [atan((b − x_L)/h) − atan((a − x_L)/h)],

    then over each pixel (n_u points per pixel in u = tan θ, the pixel's measure); a camera
    ray that meets the black blocker first sees 0.  r = 0 gives the exact image."""
    cam = scene.camera
    light = scene.lights[0]
    lx, h = float(light.position[0]), float(light.position[1])
    assert lx == 1.0, "the closed form below puts the light at x = 1"
    rho = scene.materials["floor"].albedo
    blocker = any(sh.name == "blocker" for sh in scene.shapes)
    c = np.asarray(cam.position, float)
    d, rt = np.asarray(cam.direction, float), np.asarray(cam.right, float)
    out = np.empty(cam.pixels)
    for j in range(cam.pixels):
        u = -cam.tan_half + (j + (np.arange(n_u) + 0.5) / n_u) * cam.pixel_width
        w = d[None, :] + u[:, None] * rt[None, :]
        x = c[0] + (-c[1] / w[:, 1]) * w[:, 0]
        if radius == 0:
            L = rho / 2 * light.intensity * h / ((x - lx) ** 2 + h * h)
            if blocker:
                L[(x > SHADOW[0]) & (x < SHADOW[1])] = 0.0
        else:
            a, b = x - radius, x + radius
            F = _floor_antiderivative(b, h) - _floor_antiderivative(a, h)
            if blocker:   # minus the shadowed part of [a, b]
                sa, sb = np.maximum(a, SHADOW[0]), np.minimum(b, SHADOW[1])
                F = F - np.where(sb > sa, _floor_antiderivative(sb, h) - _floor_antiderivative(sa, h), 0.0)
            L = rho / 2 * light.intensity * F / (2 * radius)
        if blocker:       # the camera ray meets the blocker before the floor
            xb = c[0] + ((BLOCKER_Y - c[1]) / w[:, 1]) * w[:, 0]
            L = np.where((xb > BLOCKER_X[0]) & (xb < BLOCKER_X[1]), 0.0, L)
        out[j] = L.mean()
    return out


RADII = tuple(0.32 * 2.0 ** (-h / 2) for h in range(15))[::-1]   # 0.0025 … 0.32, steps of √2
#: points per pixel of the closed forms behind the exact bias
N_U = 20000
#: the budgets of the equal-time curves (CPU seconds)
BUDGETS = (0.1, 1.0, 10.0, 100.0)


def radius_numbers(quick: bool = False, seed: int = 0) -> dict:
    """Merging alone (BPM) at k = 2 on the floor under a point light with a blocker (a hard
    shadow: the bias of a box blur is O(r) there, O(r²) elsewhere), for each radius: the
    squared bias from the closed form, the variance of one iteration and the CPU time of
    one iteration measured; their sum at equal time, bias² + variance · t / T, for each
    budget T; and, at the middle budget, a render of that time per radius (its measured
    error against the exact image)."""
    scene = point_light_floor(blocker=True, pixels=64)
    exact = quadrature_image(scene, 2)
    # the bias against the closed form at r = 0, integrated over the pixels the same way
    # and finely (N_U points a pixel: a jump sampled by n points is off by ~jump/n), so
    # that the pixel integration's own error does not pose as a bias
    unblurred = floor_blurred(scene, 0.0, n_u=N_U)
    spp = 48 if quick else 400
    rows = []
    render_vcm(scene, 2, spp=2, seed=seed, radius=RADII[0], merge_only=True)     # compiled
    for r in RADII:
        c0 = time.process_time()
        res = render_vcm(scene, 2, spp=spp, seed=seed, radius=r, merge_only=True)
        cpu = (time.process_time() - c0) / spp
        pred = floor_blurred(scene, r, n_u=N_U)
        rows.append(dict(radius=r, cpu_per_iteration=cpu, image=res.image, stderr=res.image_stderr,
                         predicted=pred, bias2=float(np.mean((pred - unblurred) ** 2)),
                         variance=float(np.mean(res.image_stderr ** 2) * spp),
                         z_vs_predicted=float((res.image - pred).mean()
                                              / (math.sqrt((res.image_stderr ** 2).sum()) / len(pred)))))
    budget = BUDGETS[0] if quick else BUDGETS[1]
    for row in rows:
        n = max(2, int(round(budget / row["cpu_per_iteration"])))
        c0 = time.process_time()
        res = render_vcm(scene, 2, spp=n, seed=seed + 1, radius=row["radius"], merge_only=True)
        row["equal_time"] = dict(spp=n, cpu=time.process_time() - c0,
                                 rmse=float(np.sqrt(np.mean((res.image - exact) ** 2))))
    for row in rows:
        row["mse_at"] = {T: row["bias2"] + row["variance"] * row["cpu_per_iteration"] / T for T in BUDGETS}
    return dict(scene=scene, exact=exact, spp=spp, rows=rows, budget=budget)


# ------------------------------------------------------------------ RMSE against time

def time_numbers(quick: bool = False, seed: int = 0, pixels: int = 64) -> dict:
    """RMSE of the caustic pixels of the pool (its own small lamp) against CPU time: BPT,
    VCM with a fixed radius and progressive VCM, each at doubling budgets (the sample
    count for a budget from a timed pilot; independent seeds), against a long BPT
    reference (unbiased): the mean squared error less the reference's own variance (NaN
    where that is not positive); the reference's RMS standard error is drawn as the floor
    below which a measured RMSE means little."""
    pool = load_scene("pool").with_camera(pixels=pixels)
    caustic = caustic_pixels(pool)["caustic"]
    ref = render_techniques(pool, K, spp=4096 if quick else 524288, seed=seed + 99)
    budgets = (0.05, 0.1, 0.2, 0.4) if quick else (0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 6.4)
    methods = {"BPT": lambda n, s: render_techniques(pool, K, spp=n, seed=s),
               "VCM, r = 0.004": lambda n, s: render_vcm(pool, K, spp=n, seed=s, radius=0.004),
               "progressive VCM, r₁ = 0.02, α = 0.8": lambda n, s: render_vcm(pool, K, spp=n, seed=s,
                                                                             radius=0.02, alpha=0.8)}
    out = {}
    for name, run in methods.items():
        run(2, seed)                                           # compiled and warm
        c0 = time.process_time()
        run(32, seed + 1)
        per_spp = (time.process_time() - c0) / 32
        pts = []
        for i, T in enumerate(budgets):
            n = max(1, int(round(T / per_spp)))
            c0 = time.process_time()
            res = run(n, seed + 2 + i)
            cpu = time.process_time() - c0
            # the squared error against the reference, less the reference's own variance
            d2 = (res.image[caustic] - ref.image[caustic]) ** 2 - ref.image_stderr[caustic] ** 2
            pts.append((cpu, n, float(math.sqrt(d2.mean())) if d2.mean() > 0 else math.nan))
        out[name] = pts
    floor = float(math.sqrt(np.mean(ref.image_stderr[caustic] ** 2)))
    return dict(pool=pool, caustic=caustic, reference=ref, runs=out, reference_error=floor)


# ------------------------------------------------------------------ drawing

def _draw_pool(nums, path):
    import matplotlib.pyplot as plt
    pool, caustic, bpt, vcm, ref = (nums[k] for k in ("pool", "caustic", "bpt", "vcm", "ref"))
    d = nums["data"]
    px = np.arange(pool.camera.pixels)
    fig = pyplot_figure((11, 7.4))
    axes = fig.subplots(2, 1, sharex=True)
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
    var = np.array([x["variance"] for x in rows])
    cpu = np.array([x["cpu_per_iteration"] for x in rows])
    fig = pyplot_figure((15, 4.3))
    axes = fig.subplots(1, 3)
    ax = axes[0]
    ax.loglog(r, b2, "o-", color="tab:red", label="bias² (exact: the closed form blurred by the box)")
    ax.loglog(r, var, "s-", color="tab:blue", label="variance of one iteration (measured)")
    ax.loglog(r, var[0] * r[0] / r, ":", color="tab:blue", lw=1, label="∝ 1/r (the 2D kernel's 1/(2r))")
    ax.set_xlabel("merging radius r")
    ax.set_title("Bias and variance against r (BPM, k = 2)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, 0.82))
    ax = axes[1]
    for T, colour in zip(BUDGETS, ("tab:orange", "tab:green", "tab:purple", "tab:brown")):
        mse = np.array([x["mse_at"][T] for x in rows])
        ax.loglog(r, np.sqrt(mse), "-", color=colour, label=f"after {T:g} CPU s")
        best = int(np.argmin(mse))
        ax.plot(r[best], np.sqrt(mse[best]), "v", color=colour, ms=8)
    et = np.array([x["equal_time"]["rmse"] for x in rows])
    ax.loglog(r, et, "ko", mfc="none", label=f"measured, ≈ {nums['budget']:g} CPU s each")
    ax.set_xlabel("merging radius r")
    ax.set_title("The speed-for-accuracy knob: at equal time the best r shrinks as the budget grows",
                 fontsize=9)
    ax.set_ylabel("RMSE of the image")
    ax.legend(fontsize=7, loc="lower right", title="predicted RMSE (▼ its best r)", title_fontsize=7)
    ax = axes[2]
    x = np.arange(len(nums["exact"]))
    ax.step(x, nums["exact"], "k", where="mid", lw=1.4, label="exact (quadrature)")
    for i, colour in ((2, "tab:blue"), (8, "tab:orange"), (14, "tab:red")):
        ax.step(x, rows[i]["predicted"], where="mid", color=colour, lw=1,
                label=f"what merging converges to, r = {rows[i]['radius']:g}")
    ax.set_xlabel("pixel")
    ax.set_ylabel("radiance, length 2")
    ax.set_title("The blur: the shadow's edges and the peak under the light", fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle(f"Floor under a point light, with a blocker; {nums['spp']} iterations per radius measure "
                 f"the variance and the time ({cpu.min() * 1e3:.2f}–{cpu.max() * 1e3:.2f} ms CPU per iteration)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100, facecolor="white")
    plt.close(fig)


def _draw_time(nums, path):
    import matplotlib.pyplot as plt
    fig = pyplot_figure((7.5, 4.6))
    ax = fig.subplots()
    for name, pts in nums["runs"].items():
        ax.loglog([p[0] for p in pts], [p[2] for p in pts], "o-", label=name)
    ax.axhline(nums["reference_error"], color="0.5", ls=":", lw=1,
               label="the reference's own error (RMS standard error)")
    ax.set_xlabel("CPU seconds (all threads)")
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
    data["radius_budget"] = rad["budget"]
    tim = time_numbers(quick, seed)
    _draw_time(tim, out / "vcm_time.png")
    files.append(str(out / "vcm_time.png"))
    data["time"] = {name: [dict(cpu_seconds=t, spp=n, rmse=e) for t, n, e in pts]
                    for name, pts in tim["runs"].items()}
    data["time_reference_error"] = tim["reference_error"]
    return {"files": files, "data": data}
