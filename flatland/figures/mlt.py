"""Metropolis light transport: what a chain does, what it finds, and why it needs a seed.

The course's last slide: global path sampling (MLT) explores a path once it holds one,
but "the Markov chain of path mutations needs to be initialized with some path, and
this path has to be generated somehow – and we're back to local path sampling".  Mostly
in the pool under a small lamp (k = 4: the caustic on the bottom, L S D S E, which
only s = 0 samples, rarely):

``mlt_chain.png``        one multiplexed chain: its successive paths over the scene (a
                         run of small steps wiggling a caustic path; the paths after
                         large steps, jumping), the bottom vertex x₂ against the step,
                         and the technique s of a Cornell-box chain against the step;
``mlt_equal_time.png``   MLT (both forms) and BPT at equal time: RMSE over the caustic
                         pixels against seconds, against a long BPT reference, and the
                         strips; and the pool under a point light, where no technique
                         and therefore no bootstrap finds a caustic path: MLT says so;
``mlt_startup_bias.png`` start-up bias (in Veach's scene, k = 2): many short chains
                         started from the first path the bootstrap met, without the
                         resampling that the bootstrap weights allow, against chains
                         started properly: the highlights' share of the image against
                         the chain length.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .. import load_scene
from ..integrators.bpt import render_techniques
from ..integrators.mlt import render_mlt
from ..scene import compile_scene
from . import draw as dr
from .gallery import jsonable
from .page import BACKGROUND, INK, font, mpl_figure, mpl_image, paragraph
from .sds import caustic_pixels, with_point_light
from .strips import Strip, strip_figure

K = 4
#: one paragraph per file, for the gallery
CAPTIONS = {
    "mlt_chain.png":
        "**A Markov chain of paths.** One multiplexed primary-sample-space MLT chain in the pool "
        "under a small lamp (k = 4): the paths it visits during its most active stretch of small "
        "steps wiggle around a caustic path (camera → water → bottom → water → lamp), and the "
        "paths after accepted large steps jump elsewhere (dashed); the vertex on the bottom "
        "against the step shows both. The chain stays in s = 0, the only technique that samples "
        "the caustic; a chain in the Cornell box moves between techniques (its technique "
        "against the step, below).",
    "mlt_equal_time.png":
        "**MLT against BPT at equal time.** RMSE over the pool's caustic pixels against seconds "
        "for BPT, PSSMLT over every technique and multiplexed MLT, against a long BPT reference, "
        "with the strips at the largest budget. BPT has the lower RMSE here (as measured when the gallery was made): "
        "the lamp is small, but s = 0 finds it often enough, while a chain crosses between "
        "the caustic's bright spots only by an accepted large step (about one in a thousand "
        "in the multiplexed form), so the chains' images are unbiased but lumpy; the numbers "
        "are in index.json. Below: the pool under a point light seen by a "
        "pinhole through the water, where no technique samples L S D S E — the bootstrap finds "
        "no path, and MLT says so instead of rendering black silently (the course: the chain "
        "\u201cneeds to be initialized with some path\u201d).",
    "mlt_startup_bias.png":
        "**Start-up bias.** Veach's scene (k = 2), where narrow highlights on the glossy plates "
        "carry much of the image: the share of the brightest pixels in the image of many short "
        "PSSMLT chains, against the chain length. Chains started from a bootstrap point chosen "
        "in proportion to its contribution (and weighted by the bootstrap mean) are unbiased at "
        "every length; chains started from the first point that found a path (no bootstrap "
        "weights) begin in a typical, dim path and miss the highlights until they have run long "
        "enough to find them.",
}
WINDOW = 150   # steps of the chain drawn over the scene


def _path(row, k):
    """x_0 … x_k of a traced proposal (kernels/mlt.py ``_record``), technique s = row[2]."""
    nL, nC, s = int(row[0]), int(row[1]), int(row[2])
    kv = (row.shape[0] - 6) // 4
    L = row[6:6 + 2 * kv].reshape(kv, 2)
    C = row[6 + 2 * kv:6 + 4 * kv].reshape(kv, 2)
    t = k + 1 - s
    if nL < s or nC < t:
        return None
    return np.vstack([L[:s], C[:t][::-1]])


def chain_states(trace, k):
    """The chain's path after every step (None before its first acceptance), its technique,
    and whether the step was an accepted large step."""
    paths, techs, jumps = [], [], []
    cur, cur_s = None, -1
    for row in trace:
        jump = False
        if row[4] > 0:
            cur, cur_s = _path(row, k), int(row[2])
            jump = row[3] > 0
        paths.append(cur)
        techs.append(cur_s)
        jumps.append(jump)
    return paths, np.array(techs), np.array(jumps)


def chain_figure(scene, trace, k, seed, cornell_trace) -> Image.Image:
    paths, techs, jumps = chain_states(trace, k)
    _, ctechs, _ = chain_states(cornell_trace, k)
    n = len(paths)
    # the window of WINDOW steps with the most accepted small steps (the chain moving)
    moved = np.array([m > 0 and paths[m] is not None and not jumps[m] and paths[m] is not paths[m - 1]
                      for m in range(n)], dtype=float)
    counts = np.convolve(moved, np.ones(WINDOW), mode="valid") if n >= WINDOW else moved.sum(keepdims=True)
    a = int(np.argmax(counts))
    best = (a, min(n, a + WINDOW))
    W = 1400
    canvas, tf = dr.draw_scene(scene, size=(W // 2, 560))
    d = ImageDraw.Draw(canvas)
    a, b = best
    sel = list(range(a, b))
    seen = set()
    for i, m in enumerate(sel):
        p = paths[m]
        key = p.tobytes()
        if key in seen:
            continue
        seen.add(key)
        frac = i / max(1, len(sel) - 1)
        col = (int(34 + 190 * frac), int(102 - 40 * frac), int(196 - 150 * frac))
        d.line([tuple(q) for q in tf.canvas(p)], fill=col, width=int(tf.px(1.2)))
    jumped = [m for m in range(n) if jumps[m]][:6]
    for m in jumped:
        pts = tf.canvas(paths[m])
        for q0, q1 in zip(pts[:-1], pts[1:]):
            dr._dashed(d, q0, q1, (120, 120, 120), int(tf.px(1.0)), tf.px(5), tf.px(4))
    left = dr.finish(canvas, tf)
    # time series: the bottom vertex x_2 and the technique
    fig = mpl_figure((W // 2, 560))
    ax1 = fig.add_subplot(2, 1, 1)
    x2 = np.array([p[2, 0] if p is not None else np.nan for p in paths])
    steps = np.arange(n)
    ax1.plot(steps, x2, color="#2266c4", lw=0.8)
    jj = np.flatnonzero(jumps)
    ax1.plot(jj, x2[jj], "o", ms=3, color="#e07012", label="after an accepted large step")
    ax1.axvspan(a, b, color="#f0d890", alpha=0.6, lw=0, label="the paths drawn left")
    ax1.set_ylabel("x of vertex x₂")
    ax1.legend(fontsize=8, loc="upper right")
    ax1.set_title("small steps wiggle, large steps jump", fontsize=10)
    ax2 = fig.add_subplot(2, 1, 2)
    csteps = np.arange(len(ctechs))
    ax2.step(csteps, ctechs, where="post", color="#333333", lw=0.6)
    ax2.set_ylim(-0.5, k + 1.5)
    ax2.set_yticks(range(k + 2))
    ax2.set_ylabel("technique s")
    ax2.set_xlabel("step of the chain (Cornell box)")
    share = np.bincount(ctechs[ctechs >= 0], minlength=k + 2) / max(1, (ctechs >= 0).sum())
    ax2.set_title("Cornell box chain's technique s; time shares " +
                  " ".join(f"{x:.2f}" for x in share), fontsize=9)
    fig.tight_layout()
    right = mpl_image(fig)
    page = Image.new("RGB", (W, 560 + 110), BACKGROUND)
    dd = ImageDraw.Draw(page)
    dd.text((16, 10), f"One multiplexed MLT chain in the pool, k = {k} (seed {seed})", font=font(20, True),
            fill=INK)
    paragraph(dd, (16, 40), f"Left: the chain's paths during the {WINDOW} consecutive steps in which it "
              "moved most (blue → red as the chain goes on; a rejected step repeats a state, drawn "
              "once) and, dashed, the paths reached by its first accepted large steps. Right: where "
              "the path meets the bottom, step by step (in the pool the chain stays in s = 0, the "
              "one technique that samples the caustic); and the technique of a chain in the Cornell "
              "box, which moves between techniques.", font(14), W - 32)
    page.paste(left, (0, 110))
    page.paste(right, (W // 2, 110))
    return page


def _rmse(img, ref, mask):
    return float(np.sqrt(np.mean((img[mask] - ref[mask]) ** 2)))


def equal_time(scene, quick, seed):
    """RMSE over the caustic pixels against seconds for BPT, PSSMLT and multiplexed MLT."""
    sd = compile_scene(scene)
    caustic = caustic_pixels(scene)["caustic"]
    P = scene.camera.pixels
    # warm the kernels (not timed)
    render_techniques(scene, K, spp=1, seed=seed, compiled=sd)
    for mux in (False, True):
        render_mlt(scene, K, 50, chains=2, bootstrap=10, compiled=sd, multiplexed=mux)
    t0 = time.perf_counter()
    ref = render_techniques(scene, K, spp=1000 if quick else 40_000, seed=seed + 1000, compiled=sd)
    ref_seconds = time.perf_counter() - t0
    budgets = [0.25, 0.5, 1.0] if quick else [0.5, 1.0, 2.0, 4.0, 8.0]
    # rates from one short run each
    t0 = time.perf_counter()
    render_techniques(scene, K, spp=64, seed=seed, compiled=sd)
    bpt_rate = 64 * P / (time.perf_counter() - t0)
    rates = {}
    for mux in (False, True):
        t0 = time.perf_counter()
        render_mlt(scene, K, 4000, chains=8, bootstrap=1000, compiled=sd, multiplexed=mux, seed=seed)
        rates[mux] = 8 * 4400 / (time.perf_counter() - t0)
    rows = {"BPT": [], "PSSMLT": [], "multiplexed MLT": []}
    images = {}
    for T in budgets:
        spp = max(1, int(T * bpt_rate / P))
        t0 = time.perf_counter()
        b = render_techniques(scene, K, spp=spp, seed=seed + 1, compiled=sd)
        rows["BPT"].append((time.perf_counter() - t0, _rmse(b.image, ref.image, caustic)))
        images["BPT"] = b.image
        for mux, name in ((False, "PSSMLT"), (True, "multiplexed MLT")):
            chains = 16
            total = T * rates[mux] / chains
            boot = max(200, int(total / 11))
            muts = max(100, int(total - boot))
            t0 = time.perf_counter()
            r = render_mlt(scene, K, muts, chains=chains, bootstrap=boot, seed=seed + 2,
                           compiled=sd, multiplexed=mux)
            rows[name].append((time.perf_counter() - t0, _rmse(r.image, ref.image, caustic)))
            images[name] = r.image
    return dict(rows=rows, images=images, reference=ref.image, reference_seconds=ref_seconds,
                reference_spp=ref.spp, caustic=caustic, budgets=budgets,
                reference_stderr_caustic=float(np.sqrt(np.mean(ref.image_stderr[caustic] ** 2))))


def no_seed(seed):
    """The pool under a point light seen through the water: BPT's and MLT's k = 4 images."""
    sc = with_point_light(load_scene("pool")).with_camera(fov=16.0, pixels=32)
    b = render_techniques(sc, K, spp=256, seed=seed)
    r = render_mlt(sc, K, 100, chains=2, bootstrap=20_000, seed=seed)
    return dict(bpt_max=float(b.image.max()), found_path=r.found_path, warning=r.warning,
                mlt_max=float(r.image.max()))


def equal_time_figure(et, ns) -> Image.Image:
    fig = mpl_figure((700, 460))
    ax = fig.add_subplot(1, 1, 1)
    colors = {"BPT": "#333333", "PSSMLT": "#2266c4", "multiplexed MLT": "#e07012"}
    for name, pts in et["rows"].items():
        pts = np.array(pts)
        ax.loglog(pts[:, 0], pts[:, 1], "o-", color=colors[name], label=name)
    ax.axhline(et["reference_stderr_caustic"], color="#999999", ls=":", lw=1,
               label="the reference's own standard error")
    from matplotlib.ticker import NullFormatter
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("seconds (all threads)")
    ax.set_ylabel("RMSE over the caustic pixels")
    ax.set_title(f"pool under a small lamp, k = {K}: equal time", fontsize=11)
    ax.legend(fontsize=9)
    fig.tight_layout()
    plot = mpl_image(fig)
    caustic = et["caustic"]
    strips = [Strip(f"reference (BPT, {et['reference_spp']} spp)", et["reference"],
                    f"{et['reference_seconds']:.0f} s")]
    last = et["budgets"][-1]
    for name in ("BPT", "PSSMLT", "multiplexed MLT"):
        rm = et["rows"][name][-1]
        strips.append(Strip(f"{name}, {rm[0]:.1f} s", et["images"][name], f"caustic RMSE {rm[1]:.3g}"))
    white = float(np.percentile(et["reference"][caustic], 90)) if caustic.any() else None
    sf = strip_figure(strips, f"the strips at ≈ {last:g} s (caustic pixels lie where the reference is bright)",
                      white=white, width=700)
    W = 700 + max(sf.width, 700)
    page = Image.new("RGB", (W, 460 + 150 + max(sf.height - 460, 0)), BACKGROUND)
    page.paste(plot, (0, 0))
    page.paste(sf, (700, 0))
    d = ImageDraw.Draw(page)
    y = max(460, sf.height) + 10
    d.text((16, y), "Pool under a point light, pinhole seeing the bottom through the water (k = 4):",
           font=font(15, True), fill=INK)
    text = (f"BPT's image is exactly zero (max {ns['bpt_max']:.3g}): no technique samples L S D S E. "
            f"MLT's bootstrap found {'a path' if ns['found_path'] else 'no path'}, and it says so: "
            f"\u201c{ns['warning']}\u201d")
    paragraph(d, (16, y + 26), text, font(13), W - 32)
    return page


#: start-up bias: Veach's scene, where a few narrow highlights carry much of the image
BIAS_SCENE, BIAS_LENGTH = "veach_mis", 2


def startup_bias(quick, seed):
    """The highlights' share of the image from many short PSSMLT chains, both starts,
    against the chain length.

    The highlights are the brightest 10 % of the reference's pixels.  Every chain's image
    sums to its b̂ exactly (each step deposits g/C, Σ_j g_j = C), so the share
    Σ_highlights I / Σ_j I is free of b̂'s noise and shows where the chains spend their
    time: a start-up bias moves it."""
    scene = load_scene(BIAS_SCENE).with_camera(pixels=64)
    sd = compile_scene(scene)
    k = BIAS_LENGTH
    ref = render_techniques(scene, k, spp=500 if quick else 4000, seed=seed + 77, compiled=sd)
    bright = ref.image >= np.percentile(ref.image, 90)
    ref_share = ref.image[bright].sum() / ref.image.sum()
    lengths = [1, 10, 100] if quick else [1, 10, 100, 1000, 10_000]
    chains = 64 if quick else 256
    out = {"scene": BIAS_SCENE, "length": k, "lengths": lengths, "chains": chains,
           "reference_share": float(ref_share)}
    for start in ("resampled", "first"):
        rel, err = [], []
        for M in lengths:
            r = render_mlt(scene, k, M, chains=chains, bootstrap=300, seed=seed + M, start=start,
                           compiled=sd)
            x = r.chain_images[:, bright].sum(axis=1)
            y = r.chain_images.sum(axis=1)
            share = x.sum() / y.sum()
            se = np.std(x - share * y, ddof=1) / np.sqrt(chains) / y.mean()
            rel.append(float(share / ref_share - 1))
            err.append(float(se / ref_share))
        out[start] = {"relative_error": rel, "stderr": err}
    return out


def startup_figure(sb) -> Image.Image:
    fig = mpl_figure((760, 470))
    ax = fig.add_subplot(1, 1, 1)
    L = np.array(sb["lengths"], float)
    for start, col, lab, dx in (("resampled", "#2266c4", "start chosen ∝ contribution (unbiased)", 0.95),
                                ("first", "#e07012", "start = the first path the bootstrap met", 1.05)):
        r = np.array(sb[start]["relative_error"])
        e = np.array(sb[start]["stderr"])
        ax.errorbar(L * dx, r, yerr=2 * e, fmt="o-", color=col, capsize=3, label=lab)
    ax.axhline(0, color="#999999", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("mutations per chain")
    ax.set_ylabel("relative error of the highlights' share (±2σ)")
    ax.set_title(f"{sb['scene']}, k = {sb['length']}, PSSMLT, {sb['chains']} chains: the brightest "
                 "10 % of pixels' share of the image", fontsize=10)
    ax.legend(fontsize=9)
    fig.tight_layout()
    return mpl_image(fig)


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Draw the three figures; returns {"files": [...], "data": {...}}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    scene = load_scene("pool")
    n_trace = 6000 if quick else 20_000
    r = render_mlt(scene, K, n_trace, chains=2, bootstrap=5000, seed=seed, multiplexed=True,
                   trace=n_trace)
    if quick:
        scene = scene.with_camera(pixels=64)
    rc = render_mlt(load_scene("cornell"), K, 3000, chains=2, bootstrap=5000, seed=seed,
                    multiplexed=True, trace=3000)
    p = out / "mlt_chain.png"
    chain_figure(scene, r.trace, K, seed, rc.trace).save(p)
    files.append(str(p))
    et = equal_time(scene, quick, seed)
    ns = no_seed(seed)
    p = out / "mlt_equal_time.png"
    equal_time_figure(et, ns).save(p)
    files.append(str(p))
    sb = startup_bias(quick, seed)
    p = out / "mlt_startup_bias.png"
    startup_figure(sb).save(p)
    files.append(str(p))
    data = {"chain": {"acceptance": r.acceptance, "technique_share": r.technique_share,
                      "cornell_technique_share": rc.technique_share},
            "equal_time": {k: v for k, v in et.items() if k not in ("images", "reference", "caustic")},
            "no_seed_path": ns, "startup_bias": sb}
    return {"files": files, "data": jsonable(data)}
