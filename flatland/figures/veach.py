"""Figures: Veach's MIS scene in flatland (scene/builtin/veach_mis.toml), path length k = 2.

Two techniques sample the paths light → plate → camera:

* s = 0, "BSDF sampling": the camera ray reflects off the plate by sampling the glossy
  lobe, and scores if it hits a light;
* s = 1, "light sampling" (next event): a point on a light (chosen by power) is
  connected to the plate point.

Each is unbiased on its own (unweighted); MIS over just these two, ``techniques=lambda
k, s: s <= 1``, with the balance or the power heuristic, keeps each where it is good.
BSDF sampling wins where the lobe is narrow compared with the light (sharp plates,
large lights), light sampling where the light is small compared with the lobe (rough
plates, small lights).

``write(out_dir)`` writes ``veach_mis.png`` (the four estimators side by side, as
strips at equal spp, their per-pixel relative errors, and the per-pixel weight of BSDF
sampling) and ``veach_mis_grid.png`` (Veach's 4 × 4 picture as a table: for every
plate and light, which technique wins and by how much).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..integrators.bpt import render_techniques
from .draw import scene_thumbnail
from .page import pyplot_figure
from .strips import draw_strips
from .surfaces import label_surfaces, surface_runs

SCENE = "veach_mis"
BSDF_COLOR = "#2166ac"
LIGHT_COLOR = "#d6604d"


def _techniques(k, s):
    """MIS over s = 0 (BSDF sampling) and s = 1 (light sampling) only."""
    return s <= 1


def _pow10(e: float) -> str:
    p = int(round(math.log10(e)))
    return f"10{str(p).translate(str.maketrans('0123456789', '⁰¹²³⁴⁵⁶⁷⁸⁹'))}" if abs(e - 10 ** p) < 1e-6 * e else f"{e:g}"


def plates_and_lights(scene):
    """(plates, lights): glossy shapes sorted sharpest first, light shapes sorted smallest first."""
    plates = [s for s in scene.shapes if scene.materials[s.materials[0]].type == "glossy"]
    plates.sort(key=lambda s: -scene.materials[s.materials[0]].exponent)
    lights = [s for s in scene.shapes if scene.materials[s.materials[0]].emission > 0]
    lights.sort(key=lambda s: float(np.hypot(*(s.points[1] - s.points[0]))))
    return plates, lights


def highlight_pixels(scene) -> np.ndarray:
    """pixel[p, l]: the pixel that sees the mirror image of light l's centre in plate p (−1: none)."""
    cam = scene.camera
    C = np.asarray(cam.position, float)
    d, r = np.asarray(cam.direction, float), np.asarray(cam.right, float)
    plates, lights = plates_and_lights(scene)
    out = -np.ones((len(plates), len(lights)), dtype=int)
    for i, pl in enumerate(plates):
        a, b = pl.points[0], pl.points[1]
        e = (b - a) / np.hypot(*(b - a))
        n = np.array([e[1], -e[0]])
        for j, li in enumerate(lights):
            Lc = li.points.mean(axis=0)
            Lm = Lc - 2 * np.dot(Lc - a, n) * n          # the light's mirror image
            # where C → Lm crosses the plate's line: a + t e = C + u (Lm − C)
            t, u = np.linalg.solve(np.array([e, -(Lm - C)]).T, C - a)
            if not (0 <= t <= np.hypot(*(b - a)) and 0 < u < 1):
                continue
            X = a + t * e
            v = X - C
            uu = np.dot(v, r) / np.dot(v, d)
            pix = int(math.floor((uu + cam.tan_half) / cam.pixel_width))
            if 0 <= pix < cam.pixels:
                out[i, j] = pix
    return out


def _names(scene):
    plates, lights = plates_and_lights(scene)
    names = {p.name: [f"plate e = {_pow10(scene.materials[p.materials[0]].exponent)}"] for p in plates}
    names["backdrop"] = ["backdrop", "backdrop"]
    return names


def compute(scene, quick: bool, seed: int) -> dict:
    spp_show = 16
    spp_hi = 128 if quick else 2048
    show = {h: render_techniques(scene, 2, spp_show, seed + 1, mis=h, techniques=_techniques)
            for h in ("balance", "power")}
    hi = {h: render_techniques(scene, 2, spp_hi, seed + 2, mis=h, techniques=_techniques)
          for h in ("balance", "power")}
    ref = hi["balance"].image
    pix = highlight_pixels(scene)
    plates, lights = plates_and_lights(scene)
    # per-sample relative variance of each estimator at each pixel (from the high-spp run)
    def rel_var(values, stderr, spp):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(ref > 0, (stderr ** 2 * spp) / np.where(ref > 0, ref, 1) ** 2, np.nan)
    hb, hp = hi["balance"], hi["power"]
    rv = {"bsdf": rel_var(hb.unweighted[0], hb.unweighted_stderr[0], spp_hi),
          "light": rel_var(hb.unweighted[1], hb.unweighted_stderr[1], spp_hi),
          "balance": rel_var(hb.image, hb.image_stderr, spp_hi),
          "power": rel_var(hp.image, hp.image_stderr, spp_hi)}
    cells = []
    for i, pl in enumerate(plates):
        for j, li in enumerate(lights):
            c = {"plate": pl.name, "exponent": scene.materials[pl.materials[0]].exponent,
                 "light": li.name, "light_length": float(np.hypot(*(li.points[1] - li.points[0]))),
                 "pixel": int(pix[i, j])}
            if pix[i, j] >= 0:
                w = slice(max(0, pix[i, j] - 1), pix[i, j] + 2)
                tot = hb.image[w].sum()
                c["bsdf_share_balance"] = float(hb.weighted[0, w].sum() / tot) if tot > 0 else float("nan")
                totp = hp.image[w].sum()
                c["bsdf_share_power"] = float(hp.weighted[0, w].sum() / totp) if totp > 0 else float("nan")
                for k, v in rv.items():
                    c[f"relative_variance_{k}"] = float(np.nanmean(v[w]))
                c["winner"] = "bsdf" if c["relative_variance_bsdf"] < c["relative_variance_light"] else "light"
            cells.append(c)
    # image-wide: the mean relative variance over the lit pixels
    lit = ref > 0.05 * np.percentile(ref[ref > 0], 90) if (ref > 0).any() else ref > 0
    summary = {k: float(np.nanmean(v[lit])) for k, v in rv.items()}
    summary["lit_pixels"] = int(lit.sum())
    data = {"scene": scene.name, "length": 2, "pixels": scene.camera.pixels,
            "spp_shown": spp_show, "spp_weights": spp_hi, "seed": seed,
            "mean_relative_variance_per_sample": summary, "cells": cells,
            "image_mean": {"bsdf": float(hb.unweighted[0].mean()), "light": float(hb.unweighted[1].mean()),
                           "balance": float(hb.image.mean()), "power": float(hp.image.mean())}}
    return {"data": data, "show": show, "hi": hi, "rv": rv, "pix": pix, "ref": ref}


def main_figure(scene, res):
    """``veach_mis.png``: the four estimators as strips, plate by plate as curves, their
    per-pixel relative errors, and the per-pixel weight of BSDF sampling."""
    d = res["data"]
    P = d["pixels"]
    ref = res["ref"]
    runs = surface_runs(scene, _names(scene))
    plate_runs = [(a, b, name) for a, b, name, _ in runs if name.startswith("plate")]
    fig = pyplot_figure((16, 19))
    outer = fig.add_gridspec(4, 1, height_ratios=[1.05, 2.6, 1.0, 0.8], hspace=0.2, left=0.105, right=0.985,
                             top=0.935, bottom=0.035)
    fig.suptitle("Veach's MIS scene in flatland: BSDF sampling, light sampling, and MIS of the two",
                 x=0.01, y=0.993, ha="left", fontsize=17, fontweight="bold")
    fig.text(0.01, 0.969, "Length-2 paths light → glossy plate → camera.  Plates: exponent 10⁶ (sharpest) "
             "to 10³; lights: lengths 0.004 to 0.108, equal power.  Each plate shows the four lights, smallest "
             "first (left).", fontsize=11.5, color="#444")
    fig.text(0.01, 0.958, f"Images: {d['spp_shown']} spp each.  Errors and weights: from {d['spp_weights']} spp.  "
             "MIS is over these two techniques only (render_techniques(..., techniques=lambda k, s: s <= 1)).",
             fontsize=11.5, color="#444")
    _strips_panel(fig, outer[0], scene, res, runs)
    _plate_curves(fig, outer[1], res, plate_runs)
    plate_px = np.zeros(P, bool)
    for a, b, _ in plate_runs:
        plate_px[a:b + 1] = ref[a:b + 1] > 0.01 * ref[a:b + 1].max()
    ax2 = fig.add_subplot(outer[2])
    _relative_errors(ax2, res, runs, plate_px)
    _bsdf_weights(fig.add_subplot(outer[3], sharex=ax2), res, runs, plate_px)
    return fig


def _strips_panel(fig, cell, scene, res, runs):
    """The scene diagram beside the strips of the four estimators and the reference."""
    d = res["data"]
    P = d["pixels"]
    sb, sp = res["show"]["balance"], res["show"]["power"]
    ref = res["ref"]
    top = cell.subgridspec(1, 2, width_ratios=[1, 5.2], wspace=0.02)
    ax0 = fig.add_subplot(top[0, 0])
    scene_thumbnail(ax0, scene, size=(360, 360))
    pos = ax0.get_position()
    ax0.set_position([0.0, pos.y0 - 0.01, 0.125, pos.height + 0.02])
    lit = ref[ref > 0]
    white = float(np.percentile(lit, 75)) if lit.size else 1.0
    rows = [("BSDF sampling alone (s = 0)", sb.unweighted[0], ""),
            ("light sampling alone (s = 1)", sb.unweighted[1], ""),
            ("MIS, balance heuristic", sb.image, ""),
            ("MIS, power heuristic (β = 2)", sp.image, ""),
            (f"reference ({d['spp_weights']} spp)", ref, "")]
    ax1 = fig.add_subplot(top[0, 1])
    draw_strips(ax1, rows, white, P)
    ax1.set_xlim(-0.5, P - 0.5)
    label_surfaces(ax1, [r for r in runs if r[2].startswith("plate")], y=1.0, fontsize=10.5, min_width=20)
    ax1.text(0, -0.06, f"strips: sRGB, white = {white:.3g} (the brightest highlights clip)", fontsize=9,
             color="#666", transform=ax1.transAxes, va="top")


def _plate_curves(fig, cell, res, plate_runs):
    """The four estimators, plate by plate, as curves over the reference."""
    d = res["data"]
    sb, sp = res["show"]["balance"], res["show"]["power"]
    ref = res["ref"]
    est = [("BSDF sampling alone", sb.unweighted[0], BSDF_COLOR),
           ("light sampling alone", sb.unweighted[1], LIGHT_COLOR),
           ("MIS, balance", sb.image, "k"),
           ("MIS, power", sp.image, "#1b7837")]
    mid = cell.subgridspec(len(est), len(plate_runs), hspace=0.12, wspace=0.12)
    for c, (a, b, name) in enumerate(plate_runs):
        xs = np.arange(a, b + 1)
        ymax = 1.5 * max(ref[a:b + 1].max(), 1e-12)
        for r, (label, values, col) in enumerate(est):
            ax = fig.add_subplot(mid[r, c])
            ax.fill_between(xs, ref[a:b + 1], step="mid", color="#cccccc", lw=0)
            ax.step(xs, values[a:b + 1], where="mid", color=col, lw=0.9)
            clipped = values[a:b + 1] > ymax
            if clipped.any():
                ax.plot(xs[clipped], np.full(clipped.sum(), ymax * 0.985), "^", color=col, ms=3.5)
            ax.set_ylim(0, ymax)
            ax.set_xlim(a - 0.5, b + 0.5)
            ax.tick_params(labelsize=8)
            if r == 0:
                ax.set_title(name, fontsize=12)
            if c == 0:
                ax.set_ylabel(label, fontsize=11, color=col if col != "k" else "#222")
            if r < len(est) - 1:
                ax.set_xticklabels([])
            rel = float(np.sqrt(np.mean((values[a:b + 1] - ref[a:b + 1]) ** 2)) / max(ref[a:b + 1].mean(), 1e-300))
            ax.text(0.98, 0.95, f"RMS error {100 * rel:.0f} %", transform=ax.transAxes, ha="right", va="top",
                    fontsize=9, color="#333", bbox=dict(fc="white", ec="none", alpha=0.8, pad=1))
    fig.text(0.105, cell.get_position(fig).y0 - 0.012,
             f"grey: the reference; ▲: above the axis.  Pixels of each plate, {d['spp_shown']} spp.  "
             "RMS error relative to the plate's mean.", fontsize=9.5, color="#555", va="top")


def _relative_errors(ax2, res, runs, plate_px):
    """Each estimator's relative error of one sample, per lit plate pixel, log scale."""
    P = res["data"]["pixels"]
    hb, hp = res["hi"]["balance"], res["hi"]["power"]
    x = np.arange(P)
    rv = res["rv"]
    floor = 0.02
    missed = {"bsdf": hb.unweighted[0] == 0, "light": hb.unweighted[1] == 0,
              "balance": hb.image == 0, "power": hp.image == 0}
    for key, col, lw, lab, ls in (("bsdf", BSDF_COLOR, 1.1, "BSDF sampling alone", "-"),
                                  ("light", LIGHT_COLOR, 1.1, "light sampling alone", "-"),
                                  ("balance", "k", 1.7, "MIS, balance", "-"),
                                  ("power", "#1b7837", 1.3, "MIS, power", "--")):
        # a pixel that no sample of the technique reached has an unknown (huge) error, not 0
        y = np.where(plate_px & ~missed[key], np.maximum(np.sqrt(rv[key]), floor), np.nan)
        ax2.plot(x, y, color=col, lw=lw, label=lab, drawstyle="steps-mid", ls=ls)
    ax2.set_yscale("log")
    ax2.set_ylim(floor * 0.8, 3000)
    ax2.set_xlim(-0.5, P - 0.5)
    ax2.set_ylabel("relative error of one sample\n(std / pixel value)")
    ax2.legend(loc="upper right", fontsize=10, framealpha=0.95, ncol=4, bbox_to_anchor=(1.0, 0.93))
    ax2.text(0.0, 1.07, f"per pixel (lit plate pixels only): MIS follows the better technique.  At the "
             f"bottom (≤ {floor:g}): no variance at all: every BSDF sample from the sharp lobe lands on the "
             "large light.", transform=ax2.transAxes, fontsize=10.5)
    pix = res["pix"]
    for a, b, name, _ in runs:
        if a > 0:
            ax2.axvline(a - 0.5, color="#bbb", lw=0.6, ls=":", zorder=0)
    label_surfaces(ax2, [r for r in runs if r[2].startswith("plate")], y=1.0, fontsize=10, min_width=20)
    for i in range(pix.shape[0]):
        for j in range(pix.shape[1]):
            if pix[i, j] >= 0:
                ax2.text(pix[i, j], 60, ["S", "M", "L", "XL"][j] if pix.shape[1] == 4 else str(j),
                         ha="center", fontsize=9, color="#555")


def _bsdf_weights(ax3, res, runs, plate_px):
    """The per-pixel weight of BSDF sampling, balance and power heuristic."""
    P = res["data"]["pixels"]
    hb, hp = res["hi"]["balance"], res["hi"]["power"]
    x = np.arange(P)
    w = np.where(plate_px, hb.weights[0], np.nan)
    wp = np.where(plate_px, hp.weights[0], np.nan)
    ax3.plot(x, w, color=BSDF_COLOR, lw=1.5, label="balance: p_BSDF / (p_BSDF + p_light)", drawstyle="steps-mid")
    ax3.plot(x, wp, color=BSDF_COLOR, lw=1.0, ls="--", label="power: p_BSDF² / (p_BSDF² + p_light²)",
             drawstyle="steps-mid")
    ax3.set_ylim(-0.03, 1.03)
    ax3.set_ylabel("weight of BSDF sampling\n(light sampling: 1 − it)")
    ax3.set_xlabel("pixel    (highlights S, M, L, XL: the four lights, by size)")
    ax3.legend(loc="upper center", fontsize=10, framealpha=0.95, ncol=2)
    ax3.set_title("per-pixel MIS weights: BSDF sampling takes the sharp plates and the large lights, light "
                  "sampling the rough plates and the small lights", loc="left", fontsize=10.5)
    ax3.set_xlim(-0.5, P - 0.5)
    for a, b, name, _ in runs:
        if a > 0:
            ax3.axvline(a - 0.5, color="#bbb", lw=0.6, ls=":", zorder=0)
    ax3.grid(axis="y", alpha=0.3)


def grid_figure(scene, res):
    import matplotlib.colors as mcolors
    d = res["data"]
    plates, lights = plates_and_lights(scene)
    n_p, n_l = len(plates), len(lights)
    share = np.full((n_p, n_l), np.nan)
    cell = {(c["plate"], c["light"]): c for c in d["cells"]}
    fig = pyplot_figure((13, 8.8))
    ax = fig.add_axes([0.2, 0.1, 0.62, 0.72])
    cmap = mcolors.LinearSegmentedColormap.from_list("wl", [LIGHT_COLOR, "#f7f7f7", BSDF_COLOR])
    for i, pl in enumerate(plates):
        for j, li in enumerate(lights):
            c = cell[(pl.name, li.name)]
            if "bsdf_share_balance" in c:
                share[i, j] = c["bsdf_share_balance"]
    ax.imshow(share, cmap=cmap, vmin=0, vmax=1, aspect="auto")
    for i, pl in enumerate(plates):
        for j, li in enumerate(lights):
            c = cell[(pl.name, li.name)]
            if "bsdf_share_balance" not in c:
                ax.text(j, i, "not visible", ha="center", va="center", fontsize=10, color="#777")
                continue
            rb, rl, rm = (math.sqrt(c[f"relative_variance_{k}"]) for k in ("bsdf", "light", "balance"))
            rp = math.sqrt(c["relative_variance_power"])
            fmt = lambda v: "—" if not np.isfinite(v) else ("< 0.01" if v < 0.01 else (f"{v:.2g}" if v < 100 else f"{v:.0f}"))
            ax.text(j, i - 0.2, f"BSDF share {100 * c['bsdf_share_balance']:.0f} %", ha="center", va="center",
                    fontsize=11, fontweight="bold")
            ax.text(j, i + 0.12, f"error: BSDF {fmt(rb)}   light {fmt(rl)}", ha="center", va="center", fontsize=9.5)
            ax.text(j, i + 0.32, f"MIS balance {fmt(rm)}   power {fmt(rp)}", ha="center", va="center",
                    fontsize=9.5)
    ax.set_xticks(range(n_l))
    ax.set_xticklabels([f"light {np.hypot(*(li.points[1] - li.points[0])):.3g}" for li in lights], fontsize=11)
    ax.set_yticks(range(n_p))
    ax.set_yticklabels([f"plate e = {_pow10(scene.materials[p.materials[0]].exponent)}" for p in plates],
                       fontsize=11)
    ax.set_xlabel("light size (smaller → larger; equal power)", fontsize=11)
    ax.set_ylabel("plate (sharper ↑)", fontsize=11)
    ax.tick_params(length=0)
    for k in range(1, n_l):
        ax.axvline(k - 0.5, color="white", lw=3)
    for k in range(1, n_p):
        ax.axhline(k - 0.5, color="white", lw=3)
    fig.suptitle("Which technique wins where: Veach's 4 × 4 picture", x=0.02, ha="left", fontsize=16,
                 fontweight="bold")
    fig.text(0.02, 0.9, "Each cell: the highlight of one light on one plate (3 pixels around the light's mirror "
             "image).  Colour and bold number: the share of the\nbalance-heuristic image carried by BSDF sampling "
             "(blue = BSDF sampling, red = light sampling).  'error': relative standard deviation of one\nsample "
             f"(std / value; from {d['spp_weights']} spp) of each technique alone and of the two MIS combinations.",
             fontsize=10.5, color="#444", va="top")
    fig.text(0.84, 0.46, "BSDF sampling wins\nat the top right:\na narrow lobe, a large\nlight "
             "(a light sample\nrarely falls in the lobe).\n\nLight sampling wins\nat the bottom left: a\n"
             "small light, a wide lobe\n(a BSDF sample rarely\nhits the light).\n\nMIS is never far from\nthe better of the two,\nand often better than\n"
             "both.  Where one is\nnearly perfect (top\nright), the power\nheuristic stays closer\n"
             "to it than balance.", fontsize=10.5, va="center")
    return fig


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Write ``veach_mis.png`` and ``veach_mis_grid.png``; return {"files", "data"}."""
    import matplotlib.pyplot as plt
    from .. import load_scene

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = load_scene(SCENE)
    res = compute(scene, quick, seed)
    files = []
    for name, make in (("veach_mis.png", main_figure), ("veach_mis_grid.png", grid_figure)):
        fig = make(scene, res)
        p = out / name
        fig.savefig(p, facecolor="white")
        plt.close(fig)
        files.append(str(p))
    return {"files": files, "data": res["data"]}
