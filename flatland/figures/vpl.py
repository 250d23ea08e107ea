"""Figures: VPL rendering as a path sampling technique, and what clamping costs.

The course (slides 4–11): instant radiosity distributes VPLs (= samples light
sub-paths), shoots camera rays (= camera sub-paths of one edge) and sums VPL
contributions (= connects the two): it is the bidirectional technique s = k − 1,
t = 2, unbiased, with nothing importance sampled along the connection edge.  Its
connection factor c = f_s G f_s is huge for spiky BRDFs and diverges as the VPL
approaches the shaded point (G = cos cos / r).  Because the same VPLs serve every
pixel, the error is correlated across pixels: *splotches*, which are variance just
like path tracing's noise.  Clamping c at c_max bounds the splotches and darkens the
image where they came from.

``write(out_dir)`` writes

* ``vpl_splotches_glossy.png``: the Cornell box with a glossy tall box (exponent
  1000): few-VPL images next to the converged reference and the equal-cost BPT image,
  as strips and as curves (a 1D image is a curve: splotches are smooth bumps, noise is
  jagged); on the left the course's instant-radiosity slide: the VPLs of set 1 drawn in
  the scene, sized by their power (step 1, distribute), above the fluence of the light
  they stand for (the light leaving the surfaces, k = 2 … 3 in the plane view), which
  the camera rays then gather (step 2);
* ``vpl_splotches_corners.png``: the same for the diffuse Cornell box, whose splotches
  sit where VPLs come close to the shaded surfaces (corners);
* ``vpl_clamping.png``: the bias curve (relative energy lost against the reference,
  as a function of c_max, with standard errors from independent replicas) and, per
  pixel, where in the image the clamped render darkens.

All renders are of the indirect light, path lengths k = 3 and 4 (VPLs y_1 and y_2
off the surfaces).  Length 2 is excluded on purpose: its "VPLs" are points on the
light, whose factor c carries Le, so a threshold on c means something else there;
VPL renderers usually compute direct light separately anyway.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..integrators.bpt import render_bpt
from ..integrators.plane import render_plane
from ..integrators.vpl import render_vpl, vpl_positions
from ..scene import Material, Scene, compile_scene
from .draw import LIGHT_PATH, draw_scene, finish
from .page import BACKGROUND, INK, font, pyplot_figure
from .strips import auto_white, draw_strips
from .surfaces import label_surfaces, pixel_hits, surface_runs

KMIN, KMAX = 3, 4
GLOSSY_EXPONENT = 1000.0


# =====================================================================================
# scenes
# =====================================================================================

def glossy_cornell() -> Scene:
    """The Cornell box with a glossy tall box (albedo 0.75, exponent 1000)."""
    from .. import load_scene
    base = load_scene("cornell")
    mats = dict(base.materials)
    mats["glossy"] = Material("glossy", "glossy", albedo=0.75, exponent=GLOSSY_EXPONENT)
    shapes = [dataclasses.replace(s, materials=("glossy",) * len(s.materials)) if s.name == "tall box" else s
              for s in base.shapes]
    return dataclasses.replace(base, materials=mats, shapes=shapes, name="cornell, glossy tall box")


def vpl_scenes() -> dict:
    """The two scenes of the VPL figures: {"glossy": …, "corners": …}."""
    from .. import load_scene
    return {"glossy": glossy_cornell(), "corners": load_scene("cornell")}


# =====================================================================================
# measures
# =====================================================================================

def _mean_se(images):
    """Image mean per replica → (mean, standard error) over replicas."""
    m = np.asarray(images).mean(axis=-1)
    return float(m.mean()), float(m.std(ddof=1) / np.sqrt(len(m)))


def neighbour_correlation(errors: np.ndarray, same: np.ndarray) -> float:
    """Mean correlation, over replicas, of the errors of pixels j and j+1 (seeing one surface).

    errors [R, P]; same [P−1] True where pixels j, j+1 see the same surface.
    """
    e = errors - errors.mean(axis=0, keepdims=True)
    a, b = e[:, :-1], e[:, 1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        c = (a * b).sum(0) / np.sqrt((a * a).sum(0) * (b * b).sum(0))
    ok = same & np.isfinite(c)
    return float(c[ok].mean()) if ok.any() else float("nan")


def _bpt_rays_per_sample(kmin: int, kmax: int) -> int:
    """Rays per BPT sample (upper bound): both sub-paths to kmax edges, one shadow ray per
    connection technique (s ≥ 1, t ≥ 1) of every length."""
    return kmax + kmax + sum(k for k in range(kmin, kmax + 1))


# =====================================================================================
# the computations
# =====================================================================================

def settings(quick: bool) -> dict:
    """Sample counts.  The full thresholds are the quick ones and the steps between them
    (1-2-3-5-10 per decade), so that SHOWN and CHECK are in both."""
    if quick:
        return dict(ref_spp=1024, few_paths=32, few_replicas=16, bpt_replicas=8,
                    curve_paths=96, curve_spp=2, curve_replicas=24,
                    thresholds=[100.0, 30.0, 10.0, 3.0, 1.0, 0.3, 0.1, 0.03, 0.01])
    return dict(ref_spp=8192, few_paths=32, few_replicas=32, bpt_replicas=16,
                curve_paths=256, curve_spp=4, curve_replicas=96,
                thresholds=[100.0, 50.0, 30.0, 20.0, 10.0, 5.0, 3.0, 2.0, 1.0, 0.5, 0.3, 0.2, 0.1,
                            0.05, 0.03, 0.02, 0.01])


#: thresholds whose per-pixel darkening is plotted, and the one checked independently
SHOWN = {"glossy": [3.0, 1.0, 0.1], "corners": [0.3, 0.1, 0.03]}
CHECK = {"glossy": 1.0, "corners": 0.1}


def compute(scene: Scene, key: str, quick: bool, seed: int) -> dict:
    """Every number behind the figures of one scene (arrays kept for drawing)."""
    cfg = settings(quick)
    P = scene.camera.pixels
    sd = compile_scene(scene)
    # the converged reference (all techniques, balance heuristic)
    ref = render_bpt(scene, KMIN, KMAX, cfg["ref_spp"], seed + 11, compiled=sd)
    R = ref.image
    R_se = ref.image_stderr
    R_mean, R_mean_se = float(R.mean()), float(np.sqrt((R_se ** 2).sum()) / P)
    per_len_ref = {k: ref.by_length(k) for k in range(KMIN, KMAX + 1)}

    # few VPLs, unclamped: the splotches
    few = render_vpl(scene, KMIN, KMAX, cfg["few_paths"], 1, seed + 21, cfg["few_replicas"],
                     [np.inf], compiled=sd)
    few_images = few.replica_images[:, 0, KMIN:].sum(axis=1)            # [R, P]
    used_vpls = few.n_vpl - cfg["few_paths"]                            # y_1, y_2 (y_0 is on the light)
    vpl_rays = 1 + used_vpls + cfg["few_paths"] * (KMAX - 2) / P        # per pixel
    bpt_spp = max(1, int(round(vpl_rays / _bpt_rays_per_sample(KMIN, KMAX))))
    bpts = np.array([render_bpt(scene, KMIN, KMAX, bpt_spp, seed + 31 + r, compiled=sd).image
                     for r in range(cfg["bpt_replicas"])])
    seg, _ = pixel_hits(scene)
    same = seg[1:] == seg[:-1]
    rel_rms = lambda imgs: float(np.sqrt(np.mean((imgs - R[None, :]) ** 2)) / R_mean)
    splotches = {
        "light_paths": cfg["few_paths"], "vpls": float(used_vpls), "vpl_rays_per_pixel": float(vpl_rays),
        "bpt_spp_equal_cost": bpt_spp, "bpt_rays_per_sample": _bpt_rays_per_sample(KMIN, KMAX),
        "neighbour_error_correlation": {"vpl": neighbour_correlation(few_images - R, same),
                                        "bpt": neighbour_correlation(bpts - R, same)},
        "relative_rms_error": {"vpl": rel_rms(few_images), "bpt": rel_rms(bpts)},
        "vpl_mean": _mean_se(few_images)[0], "vpl_mean_stderr": _mean_se(few_images)[1],
        "bpt_mean": _mean_se(bpts)[0], "bpt_mean_stderr": _mean_se(bpts)[1],
    }

    # the bias curve: clamped renders, the thresholds off (inf) included
    thresholds = [float(t) for t in cfg["thresholds"]]
    curve = render_vpl(scene, KMIN, KMAX, cfg["curve_paths"], cfg["curve_spp"], seed + 41,
                       cfg["curve_replicas"], [np.inf] + thresholds, compiled=sd)
    reps = curve.replica_images                                          # [R, Q, K+1, P]
    totals = reps[:, :, KMIN:].sum(axis=2)                               # [R, Q, P]
    m = totals.mean(axis=2)                                              # [R, Q]
    mean = m.mean(axis=0)
    se = m.std(axis=0, ddof=1) / np.sqrt(m.shape[0])
    loss = (R_mean - mean) / R_mean
    loss_se = np.hypot(se, R_mean_se) / R_mean
    per_length = {}
    for k in range(KMIN, KMAX + 1):
        Rk = per_len_ref[k].image
        Rk_mean = float(Rk.mean())
        Rk_se = float(np.sqrt((per_len_ref[k].image_stderr ** 2).sum()) / P)
        mk = reps[:, :, k].mean(axis=2)
        mk_mean, mk_se = mk.mean(axis=0), mk.std(axis=0, ddof=1) / np.sqrt(mk.shape[0])
        per_length[str(k)] = {"reference": Rk_mean, "reference_stderr": Rk_se,
                              "loss": ((Rk_mean - mk_mean[1:]) / Rk_mean).tolist(),
                              "loss_stderr": (np.hypot(mk_se[1:], Rk_se) / Rk_mean).tolist(),
                              "unclamped_loss": float((Rk_mean - mk_mean[0]) / Rk_mean),
                              "unclamped_loss_stderr": float(np.hypot(mk_se[0], Rk_se) / Rk_mean)}
    # per pixel: where it darkens
    pix_mean = totals.mean(axis=0)                                       # [Q, P]
    pix_se = totals.std(axis=0, ddof=1) / np.sqrt(totals.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        dark = np.where(R > 0, (R[None, :] - pix_mean) / R[None, :], 0.0)
        dark_se = np.where(R > 0, np.hypot(pix_se, R_se[None, :]) / R[None, :], 0.0)

    # an independent clamped render at one threshold, against the curve
    c_check = CHECK[key]
    chk = render_vpl(scene, KMIN, KMAX, cfg["curve_paths"], cfg["curve_spp"], seed + 1041,
                     cfg["curve_replicas"], [c_check], compiled=sd)
    chk_mean, chk_se = _mean_se(chk.replica_images[:, 0, KMIN:].sum(axis=1))
    q = 1 + thresholds.index(c_check)
    chk_loss = (R_mean - chk_mean) / R_mean
    check = {"threshold": c_check, "seed": seed + 1041, "mean": chk_mean, "stderr": chk_se,
             "loss": chk_loss, "loss_stderr": float(np.hypot(chk_se, R_mean_se) / R_mean),
             "curve_loss": float(loss[q]), "curve_loss_stderr": float(loss_se[q]),
             # the reference is common to both, so the difference has the VPL errors only
             "z_vs_curve": float((mean[q] - chk_mean) / np.hypot(se[q], chk_se))}

    data = {
        "scene": scene.name, "lengths": [KMIN, KMAX], "pixels": P,
        "reference": {"method": "bpt", "spp": cfg["ref_spp"], "seed": seed + 11, "mean": R_mean,
                      "stderr": R_mean_se},
        "splotches": splotches,
        "curve": {"light_paths": cfg["curve_paths"], "spp": cfg["curve_spp"],
                  "replicas": cfg["curve_replicas"], "seed": seed + 41, "vpls": float(curve.n_vpl),
                  "thresholds": thresholds,
                  "mean": mean[1:].tolist(), "stderr": se[1:].tolist(),
                  "loss": loss[1:].tolist(), "loss_stderr": loss_se[1:].tolist(),
                  "unclamped": {"mean": float(mean[0]), "stderr": float(se[0]), "loss": float(loss[0]),
                                "loss_stderr": float(loss_se[0])},
                  "per_length": per_length,
                  "clamped_fraction_of_pixels_darker_2sigma": {
                      str(t): float(np.mean(dark[1 + i] > 2 * dark_se[1 + i])) for i, t in enumerate(thresholds)}},
        "check": check,
    }
    # the VPLs of set 1 (replica 0 of the few-VPL render) and the fluence they stand for:
    # VPL y_i emits the light that travels edge i + 1, i.e. plane lengths KMIN − 1 … KMAX − 1
    vpls = vpl_positions(scene, KMAX, cfg["few_paths"], seed + 21, 0, compiled=sd)
    fluence = render_plane(scene, "fluence", KMIN - 1, KMAX - 1, 100_000 if quick else 1_000_000,
                           (160, 160) if quick else (320, 320), (-1.0, 1.0, -1.0, 1.0), seed + 51,
                           compiled=sd)
    data["vpl_set_1"] = {"vpls": int(len(vpls["power"])), "light_paths": cfg["few_paths"],
                         "power_min": float(vpls["power"].min()), "power_max": float(vpls["power"].max()),
                         "fluence_lengths": [KMIN - 1, KMAX - 1], "fluence_paths": fluence.paths}
    arrays = dict(vpls=vpls, fluence=fluence, ref=R, ref_se=R_se, few=few_images, bpts=bpts, dark=dark, dark_se=dark_se,
                  thresholds=thresholds, loss=loss, loss_se=loss_se, per_length=per_length)
    return {"data": data, "arrays": arrays}


# =====================================================================================
# the figures
# =====================================================================================

def instant_radiosity_panels(scene: Scene, vpls: dict, fluence, size=(340, 340)):
    """The course's instant radiosity slide: the VPLs in the scene, each a dot whose area is
    its power β^L_i, above the fluence of the light they stand for."""
    from .plane import auto_white as plane_white, plane_panel
    canvas, tf = draw_scene(scene, size=size, margin=6)
    d = ImageDraw.Draw(canvas)
    beta = vpls["power"]
    top = float(beta.max()) if len(beta) else 1.0
    for (x, y), b, v in zip(vpls["position"], beta, vpls["vertex"]):
        r = tf.px(7.0 * np.sqrt(b / top))
        cx, cy = tf.canvas((x, y))
        fill = LIGHT_PATH if v == 1 else (250, 180, 110)
        d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=fill, outline=(90, 40, 0),
                  width=max(1, round(tf.px(0.6))))
    top_pic = finish(canvas, tf)
    head = 40
    a = Image.new("RGB", (top_pic.width, top_pic.height + head), BACKGROUND)
    a.paste(top_pic, (0, head))
    da = ImageDraw.Draw(a)
    da.text((4, 2), f"1. distribute: {len(beta)} VPLs of set 1", font=font(15, bold=True), fill=INK)
    da.text((4, 21), "area ∝ power β; dark: y₁ (k = 3), light: y₂ (k = 4)", font=font(12), fill=INK)
    white = 2 * plane_white([fluence.image])     # a smooth field: keep its shading off white
    b = plane_panel(scene, fluence.image, fluence.extent, white,
                    "2. gather: the light they stand for",
                    f"fluence leaving the surfaces, k = {fluence.min_length}…{fluence.max_length}",
                    size)
    out = Image.new("RGB", (max(a.width, b.width), a.height + b.height + 6), BACKGROUND)
    out.paste(a, (0, 0))
    out.paste(b, (0, a.height + 6))
    return out


def splotch_figure(scene: Scene, key: str, res: dict):
    d, a = res["data"], res["arrays"]
    sp = d["splotches"]
    P = d["pixels"]
    R = a["ref"]
    runs = surface_runs(scene)
    fig = pyplot_figure((15, 10.6))
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 3.3], height_ratios=[1, 2.9], hspace=0.1, wspace=0.1,
                          left=0.015, right=0.835, top=0.865, bottom=0.06)
    what = (f"The tall box is glossy (exponent {GLOSSY_EXPONENT:g}): a spiky BRDF at one end of the "
            "connection makes c = f_s G f_s huge" if key == "glossy"
            else "All diffuse: c = f_s G f_s diverges as a VPL comes close to the shaded point (G = cos cos / r)")
    fig.suptitle("VPL rendering = one bidirectional technique (s = k−1, t = 2): splotches are variance",
                 x=0.015, ha="left", fontsize=16, fontweight="bold")
    fig.text(0.015, 0.925, f"{scene.name}.  {what}.", fontsize=11, color="#333")
    fig.text(0.015, 0.915,
             f"Indirect light, path lengths {KMIN}–{KMAX}.  {sp['light_paths']} light sub-paths = "
             f"{sp['vpls']:.0f} VPLs, one camera ray per pixel.  Equal cost = equal ray count: BPT with "
             f"{sp['bpt_spp_equal_cost']} spp\n(≈ {sp['bpt_rays_per_sample']} rays per sample, against "
             f"{sp['vpl_rays_per_pixel']:.0f} rays per VPL pixel).  One exposure for all strips.",
             fontsize=10.5, color="#555", va="top")
    ax0 = fig.add_subplot(gs[1, 0])
    ax0.imshow(np.asarray(instant_radiosity_panels(scene, a["vpls"], a["fluence"])))
    ax0.set_axis_off()
    white = auto_white([R]) * 1.15
    rows = [(f"reference (BPT, {d['reference']['spp']} spp)", R, f"mean {R.mean():.4f}"),
            (f"VPL, set 1 ({sp['vpls']:.0f} VPLs, unclamped)", a["few"][0], f"mean {a['few'][0].mean():.4f}"),
            (f"VPL, set 2 ({sp['vpls']:.0f} other VPLs)", a["few"][1], f"mean {a['few'][1].mean():.4f}"),
            (f"BPT, equal cost ({sp['bpt_spp_equal_cost']} spp)", a["bpts"][0], f"mean {a['bpts'][0].mean():.4f}")]
    ax1 = fig.add_subplot(gs[0, 1])
    draw_strips(ax1, rows, white, P)
    ax1.set_xlim(-0.5, P - 0.5)
    ax2 = fig.add_subplot(gs[1, 1], sharex=ax1)
    x = np.arange(P)
    ax2.plot(x, a["bpts"][0], color="#888", lw=0.9, label="BPT, equal cost")
    ax2.plot(x, a["few"][0], color="#d95f02", lw=1.6, label="VPL, set 1")
    ax2.plot(x, a["few"][1], color="#7570b3", lw=1.6, label="VPL, set 2")
    ax2.plot(x, R, color="k", lw=2.2, label="reference")
    top = max(np.percentile(np.concatenate([a["few"][0], a["few"][1], a["bpts"][0]]), 99.5), R.max() * 1.3)
    ax2.set_ylim(0, top * 1.08)
    ax2.set_xlim(-0.5, P - 0.5)
    ax2.set_xlabel("pixel (left to right in the strips above)")
    ax2.set_ylabel("pixel value (W·m⁻¹·rad⁻¹)")
    label_surfaces(ax2, runs)
    ax2.legend(loc="upper left", fontsize=10, framealpha=0.92, bbox_to_anchor=(1.01, 1.0))
    c = sp["neighbour_error_correlation"]
    e = sp["relative_rms_error"]
    ax2.text(1.015, 0.755,
             "error of pixel j vs pixel j+1,\ncorrelation over "
             f"{len(a['few'])} VPL sets\nand {len(a['bpts'])} BPT renders:\n"
             f"  VPL  {c['vpl']:+.2f}\n  BPT  {c['bpt']:+.2f}\n\n"
             f"RMS error / mean:\n  VPL  {100 * e['vpl']:.0f} %\n  BPT  {100 * e['bpt']:.0f} %\n"
             "The same VPLs light every\npixel, so a VPL's error is\nshared by its neighbours:\n"
             "a smooth bump, a splotch.\nBPT's errors are independent\nfrom pixel to pixel: noise.\n"
             "Both are unbiased; the image\nmean ± its standard error\nover the sets and renders:\n"
             f"  VPL  {sp['vpl_mean']:.4f} ± {sp['vpl_mean_stderr']:.4f}\n"
             f"  BPT  {sp['bpt_mean']:.4f} ± {sp['bpt_mean_stderr']:.4f}\n"
             f"  ref.  {d['reference']['mean']:.4f} ± {d['reference']['stderr']:.4f}",
             transform=ax2.transAxes, fontsize=9.2, va="top", ha="left", linespacing=1.15)
    return fig


def clamping_figure(scenes: dict, results: dict):
    import matplotlib.ticker as mticker
    keys = list(results)
    fig = pyplot_figure((15, 11.5))
    outer = fig.add_gridspec(1, 2, width_ratios=[1.0, 1.5], left=0.06, right=0.985, top=0.87,
                             bottom=0.06, wspace=0.17)
    fig.suptitle("Clamping VPL contributions: bounded splotches, at the price of energy",
                 x=0.06, ha="left", fontsize=16, fontweight="bold")
    fig.text(0.06, 0.935, "Every VPL's connection factor c = f_s · G · f_s (m⁻¹·rad⁻²) is replaced by "
             "min(c, c_max).  Energy lost = (reference − clamped VPL image) / reference,\nover the image "
             f"(left) and per pixel (right); indirect light, k = {KMIN}–{KMAX}.  Error bars and bands: "
             "±2 standard errors, from independent VPL sets and the reference's own error.",
             fontsize=10.5, color="#444", va="top")
    ax = fig.add_subplot(outer[0, 0])
    colors = {"glossy": "#b8860b", "corners": "#1f78b4"}
    markers = {"glossy": "o", "corners": "s"}
    for key in keys:
        d = results[key]["data"]["curve"]
        t = np.array(d["thresholds"])
        off = t.max() * 10 ** 0.75
        xs = np.concatenate([t, [off]])
        ys = 100 * np.array(d["loss"] + [d["unclamped"]["loss"]])
        es = 200 * np.array(d["loss_stderr"] + [d["unclamped"]["loss_stderr"]])
        order = np.argsort(xs)
        ax.errorbar(xs[order], ys[order], es[order], color=colors[key], marker=markers[key], ms=5, lw=1.8,
                    capsize=2.5, label=f"{scenes[key].name}")
        for k, ls in ((str(KMIN), "--"), (str(KMAX), ":")):
            pl = d["per_length"][k]
            yk = 100 * np.array(pl["loss"] + [pl["unclamped_loss"]])
            ax.plot(xs[order], yk[order], color=colors[key], ls=ls, lw=1.1,
                    label=f"   length k = {k} alone")
        chk = results[key]["data"]["check"]
        ax.errorbar([chk["threshold"] * 1.12], [100 * chk["loss"]], [200 * chk["loss_stderr"]], color="k",
                    marker="x", ms=7, capsize=2.5, lw=1, ls="none",
                    label="an independent render" if key == keys[0] else None)
    ax.set_xscale("log")
    tk = list(np.array(results[keys[0]]["data"]["curve"]["thresholds"]))
    off = max(tk) * 10 ** 0.75
    ax.axvspan(max(tk) * 10 ** 0.4, off * 2, color="#eeeeee", zorder=0)
    ax.set_xlim(min(tk) / 1.6, off * 1.6)
    ticks = [10.0 ** e for e in range(int(np.floor(np.log10(min(tk)))), int(np.ceil(np.log10(max(tk)))) + 1)]
    ax.set_xticks(ticks + [off])
    ax.set_xticklabels([f"{v:g}" for v in ticks] + ["off\n(∞)"])
    ax.xaxis.set_minor_locator(mticker.NullLocator())
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("clamping threshold c_max (m⁻¹·rad⁻²)")
    ax.set_ylabel("energy lost (% of the reference)")
    ax.set_title("the bias curve (0 = unbiased; 'off' = no clamping)", loc="left", fontsize=12)
    handles, labels = ax.get_legend_handles_labels()
    first = [i for i, l in enumerate(labels) if not l.startswith("   ") and l != "an independent render"]
    order = []
    for n, i in enumerate(first):   # each scene's curve, then its per-length curves
        order += [i] + [j for j in range(len(labels)) if labels[j].startswith("   ")][2 * n:2 * n + 2]
    order += [i for i, l in enumerate(labels) if l == "an independent render"]
    ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=9, loc="upper right",
              framealpha=0.92)
    ax.grid(alpha=0.3)

    inner = outer[0, 1].subgridspec(2 * len(keys), 1, height_ratios=[0.13, 1] * len(keys), hspace=0.12)
    tcol = ["#1b9e77", "#d95f02", "#7570b3"]
    for i, key in enumerate(keys):
        d, a = results[key]["data"], results[key]["arrays"]
        P = d["pixels"]
        axs = fig.add_subplot(inner[2 * i])
        draw_strips(axs, [("reference", a["ref"], "")], auto_white([a["ref"]]) * 1.15, P)
        axs.set_title(f"{scenes[key].name}: where the clamped image darkens, per pixel", loc="left",
                      fontsize=12, pad=4)
        axp = fig.add_subplot(inner[2 * i + 1], sharex=axs)
        x = np.arange(P)
        thr = a["thresholds"]
        for c, col in zip(SHOWN[key], tcol):
            q = 1 + thr.index(c)
            y, e = 100 * a["dark"][q], 100 * a["dark_se"][q]
            axp.fill_between(x, y - 2 * e, y + 2 * e, color=col, alpha=0.18, lw=0, step="mid")
            axp.step(x, y, where="mid", color=col, lw=1.4, label=f"c_max = {c:g}: {100 * a['loss'][q]:.1f} % lost overall")
        axp.axhline(0, color="k", lw=0.8)
        axp.set_ylim(-10, 100)
        axp.set_xlim(-0.5, P - 0.5)
        axp.set_ylabel("darker by (%)")
        label_surfaces(axp, surface_runs(scenes[key]), y=0.99, fontsize=8)
        axp.legend(fontsize=9, loc="upper left", framealpha=0.92, bbox_to_anchor=(0.0, 0.9))
        if i == len(keys) - 1:
            axp.set_xlabel("pixel")
    return fig


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Write the VPL figures; return {"files": [...], "data": {scene key: numbers}}."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenes = vpl_scenes()
    results = {key: compute(sc, key, quick, seed) for key, sc in scenes.items()}
    files = []
    for key, sc in scenes.items():
        fig = splotch_figure(sc, key, results[key])
        p = out / f"vpl_splotches_{key}.png"
        fig.savefig(p, facecolor="white")
        plt.close(fig)
        files.append(str(p))
    fig = clamping_figure(scenes, results)
    p = out / "vpl_clamping.png"
    fig.savefig(p, facecolor="white")
    plt.close(fig)
    files.append(str(p))
    return {"files": files, "data": {key: r["data"] for key, r in results.items()}}
