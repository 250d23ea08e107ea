# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Lesson 5 — Every bidirectional technique, and bidirectional path tracing
#
# *"Use all of the above sampling techniques; combine using multiple importance
# sampling."*  A path $x_0 \dots x_k$ of length $k$ can be sampled by $k + 2$
# techniques, $s = 0 \dots k+1$: $s$ vertices from a light sub-path, $t = k + 1 - s$
# from a camera sub-path, one connection edge $x_{s-1} x_s$ between them.  Each
# importance-samples a different subset of the factors of $f_j$; none samples them
# all — in particular, none samples the factors on its own connection edge.
#
# **The path density of technique $s$.**  Write $p_\to(x_i)$ for the area density of
# sampling $x_i$ from $x_{i-1}$ by a walk that started at the light ($p_\to(x_0)$: the
# light's position density), and $p_\leftarrow(x_i)$ for sampling it from $x_{i+1}$ by a
# walk that started at the camera ($p_\leftarrow(x_k)$: the camera's).  Then
#
# $$ p_s(\bar x) = \prod_{i<s} p_\to(x_i) \cdot \prod_{i \ge s} p_\leftarrow(x_i): $$
#
# neighbouring techniques differ in one vertex, the one that changes sides.  Every
# MIS weight follows from the $2(k+1)$ numbers $p_\to, p_\leftarrow$ of the path
# (pbrt's and SmallVCM's bookkeeping; `flatland/kernels/mis.py` does it in logarithms).

# %%
import math
from dataclasses import replace

import numpy as np

from flatland import compile_scene, load_scene, render_techniques
from flatland import lessons as lc
from flatland.integrators.bpt import render_bpt
from flatland.kernels.diagnostics import sample_technique_paths
from flatland.kernels.mis import BALANCE
from flatland.reference.contribution import measurement_contribution
from flatland.reference.mis import PathPdfs
from flatland.technique import Technique

plt = lc.pyplot()

# %% [markdown]
# ## 1. Every technique of length 3 in the Cornell box
#
# `render_techniques` runs all techniques on the same sub-paths and returns each
# one's own image (`unweighted`), its MIS weight per pixel (`weights`) and the
# combined image (`image` = Σ of the weighted ones).

# %%
cornell = load_scene("cornell").with_camera(pixels=96)
k = 3
r = render_techniques(cornell, k, spp=256, seed=1)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
for s in r.s:
    if r.can_sample[s]:
        axes[0].plot(r.unweighted[s], lw=0.9, label=f"s = {s}, t = {r.t[s]}")
        axes[1].plot(r.weights[s], lw=0.9, label=f"s = {s}, t = {r.t[s]}")
axes[0].plot(r.image, "k", lw=1.8, label="MIS combination")
axes[0].set_ylim(0, 2.5 * r.image.max())
axes[0].set_title(f"Each technique's own estimate, length {k}")
axes[1].set_title("Balance-heuristic weight per pixel")
for ax in axes:
    ax.set_xlabel("pixel")
    ax.legend(fontsize=7)
lc.show(fig, "techniques")
for s in r.s:
    err = math.sqrt((r.unweighted_stderr[s] ** 2).sum()) / max(r.unweighted[s].sum(), 1e-300)
    print(f"s = {s}, t = {r.t[s]}: {'can' if r.can_sample[s] else 'cannot'} sample, "
          f"mean {r.unweighted[s].mean():.4f}, relative standard error {err:.3f}")
print(f"combined: mean {r.image.mean():.4f}, relative standard error "
      f"{math.sqrt((r.image_stderr ** 2).sum()) / r.image.sum():.4f}")

# %% [markdown]
# ## 2. The MIS weight from $p_\to$ and $p_\leftarrow$
#
# ### Exercise 5.1 — `mis_weight(s, p_fwd, p_rev, can_sample, counts, beta=1.0)`
#
# Technique `s` sampled the path $x_0 \dots x_k$.  `p_fwd[i]` $= p_\to(x_i)$ and
# `p_rev[i]` $= p_\leftarrow(x_i)$ for $i = 0 \dots k$; `can_sample[s']` says whether
# technique $s'$ can produce the path at all (lesson 6: a connection at a delta
# vertex cannot, although its "density" is finite); `counts[s']` is $n_{s'}$, the
# samples technique $s'$ takes per pixel sample ($P$ for $t \le 1$, which land
# anywhere in the image, 1 otherwise).  Return the weight of technique $s$ under
# lesson 4's heuristics ($\beta = 1$: balance, $\beta = 2$: power), shared among the
# techniques that can sample the path, each taking its own number of samples.
#
# The densities $p_{s'}$ are products of $k + 1$ factors, and the check gives you
# paths whose factors are as large as $10^{200}$ or as small as $10^{-200}$ (the same
# paths rescaled vertex by vertex: the weights do not change), where those products
# over- or underflow a float.  Their ratios to $p_s$ stay finite: find what $p_{s+1}/p_s$ is, and build the
# ratios one technique at a time, outward from $s$ — every density of technique $s$ is
# positive (it sampled the path), so nothing divides by zero.  A technique that cannot
# sample the path may lie between two that can (L D S D E: $s = 2, 3$ connect at the
# mirror).  Leave the input arrays unchanged.

# %% tags=["exercise"]
def mis_weight(s, p_fwd, p_rev, can_sample, counts, beta=1.0):
    """The MIS weight of technique s (lesson 4's heuristic, exponent β) for a path it sampled."""
    k = len(p_fwd) - 1
    ratio = np.zeros(k + 2)                 # p_{s'} / p_s
    ratio[s] = 1.0
    for sp in range(s + 1, k + 2):          # x_{sp−1} moves to the light side
        ratio[sp] = ratio[sp - 1] * p_fwd[sp - 1] / p_rev[sp - 1]
    for sp in range(s - 1, -1, -1):         # x_{sp} moves to the camera side
        ratio[sp] = ratio[sp + 1] * p_rev[sp] / p_fwd[sp]
    terms = np.where(can_sample, (counts * ratio / counts[s]) ** beta, 0.0)
    return terms[s] / terms.sum()


# %%
lc.check_mis_weight(mis_weight)

# %% [markdown]
# ## 3. "Low MIS weight: singularity cancelled"
#
# First, your weights on the engine's own paths: take the paths that technique
# $s = 2$ samples in the Cornell box, compute your weight from their densities
# (`flatland.reference.mis.PathPdfs` computes $p_\to, p_\leftarrow$ of a path from
# scratch), and compare with the weight the renderer used.

# %%
small = cornell.with_camera(pixels=32)
sd = compile_scene(small)
P = sd.cam_pixels
counts = np.array([Technique(k, q).sample_count(P) for q in range(k + 2)])   # n_s: P if t ≤ 1
diff, n_paths = 0.0, 0
for pixel in range(0, P, 2):
    pos, seg, value, weight, light, _, _ = sample_technique_paths(sd, k, pixel, 11, 64, BALANCE, 2.0)
    for i in np.nonzero(value[:, 2])[0]:
        path = PathPdfs(sd, pos[i, 2], seg[i, 2], light[i, 2])
        can = np.array([path.can_sample(q) for q in range(k + 2)])
        diff = max(diff, abs(mis_weight(2, path.fwd, path.rev, can, counts, 1.0) - weight[i, 2]))
        n_paths += 1
print(f"{n_paths} paths of technique s = 2: largest |your weight − the engine's| = {diff:.2e}")

# %% [markdown]
# Technique $s = 2$, $t = 2$ of length 3 is the VPL connection of lesson 3: its own
# estimate $f/p_2$ diverges as the connection edge $x_1 x_2$ shrinks.  Build such
# paths by hand in the furnace, whose camera looks into a corner: $x_0$ in the middle
# of the floor (every wall is a lamp there), $x_1$ on the ceiling and $x_2$ on the
# right wall, both a distance $d$ from the corner, $x_3$ the pinhole.  As
# $d \to 0$, watch every technique's weight, and technique 2's contributions.
# (`flatland.reference.contribution.measurement_contribution` evaluates $f_j(\bar x)$.)

# %%
furnace = load_scene("furnace").with_camera(pixels=32)
sdf = compile_scene(furnace)
floor_seg, right_seg, ceiling_seg = 0, 1, 2           # the room's segments, counter-clockwise
lamp = int(sdf.seg_light[floor_seg])
counts_f = np.array([Technique(k, q).sample_count(sdf.cam_pixels) for q in range(k + 2)])
sweep = []
for d in np.geomspace(0.6, 1e-4, 50):
    pos = np.array([[0.0, -1.0], [1.0 - d, 1.0], [1.0, 1.0 - d], furnace.camera.position])
    seg = np.array([floor_seg, ceiling_seg, right_seg, -1])
    path = PathPdfs(sdf, pos, seg, lamp)
    can = np.array([path.can_sample(q) for q in range(k + 2)])
    w = [mis_weight(q, path.fwd, path.rev, can, counts_f, 1.0) if can[q] else 0.0 for q in range(k + 2)]
    f, _ = measurement_contribution(sdf, pos, seg, lamp)
    sweep.append((d * math.sqrt(2), *w, f / path.technique_pdf(2)))
sweep = np.array(sweep)
r_edge, weights, unweighted = sweep[:, 0], sweep[:, 1:k + 3], sweep[:, -1]

fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
for q in range(k + 2):
    if weights[:, q].any():
        axes[0].loglog(r_edge, weights[:, q], label=f"w_{q} (s = {q}, t = {k + 1 - q})")
axes[0].set_xlabel("connection length ‖x₁ − x₂‖")
axes[0].set_ylabel("your mis_weight")
axes[0].set_title("High MIS weight … low MIS weight")
axes[0].legend(fontsize=7)
axes[1].loglog(r_edge, unweighted, color="tab:red", label="technique 2 alone: f / p₂")
axes[1].loglog(r_edge, weights[:, 2] * unweighted, "k", label="weighted: w₂ f / p₂")
axes[1].set_xlabel("connection length ‖x₁ − x₂‖")
axes[1].set_title("Singularity cancelled")
axes[1].legend(fontsize=8)
lc.show(fig, "singularity_cancelled")

# %% [markdown]
# Where the edge is short, every other technique samples it by shooting a ray along
# it, and so importance-samples its $G$: $s = 0$ and $s = 1$ sample $x_1$ from $x_2$
# (the camera sub-path, $p_\leftarrow(x_1)$), $s = 3$ samples $x_2$ from $x_1$ (the
# light sub-path, $p_\to(x_2)$); $t = 0$ cannot sample the path (a pinhole).  Their
# weights hardly change as $r \to 0$: $s = 0$ has the largest, about 0.5 (every wall
# of the furnace emits, so a camera sub-path that bounces off $x_1$ hits a lamp
# wherever it goes), then $s = 1$ (about 0.35) and $s = 3$ (about 0.15).
# The weight of $s = 2$ falls like $r$, its own estimate grows like $1/r$, and the
# weighted contribution stays bounded.
#
# ## 4. Bidirectional path tracing against path tracing
#
# *"The usual description of BPT — two sub-paths, every vertex of one connected to
# every vertex of the other — is an implementation detail: reuse buys speed, MIS buys
# robustness."*  `render_bpt` does that for all lengths at once; with
# `techniques="pt"` it is a path tracer with next-event estimation (s ≤ 1, MIS
# between the two).  Compare them at equal **time**: efficiency is
# 1 / (variance per sample × time per sample).
#
# Two scenes: the Cornell box as it is, and the same box with its lamp turned to face
# the ceiling, so that the room is lit only indirectly (like the lamp in Veach's
# "BPT, 25 samples per pixel / PT, 56 samples per pixel" figure).

# %%
lamp_up = replace(cornell, name="cornell, lamp facing the ceiling",
                  shapes=[replace(sh, points=sh.points[::-1].copy()) if sh.name == "ceiling light" else sh
                          for sh in cornell.shapes])
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for ax, scene in zip(axes, (cornell, lamp_up)):
    scene = scene.with_camera(pixels=64)
    render_bpt(scene, 1, 6, spp=2, seed=0)                     # warm up
    out = {}
    for name, tech in (("BPT", None), ("PT", "pt")):
        run = render_bpt(scene, 1, 6, spp=128, seed=1, techniques=tech)
        var = float(np.mean(run.image_stderr ** 2) * 128)        # per sample
        out[name] = (run, var, run.seconds / 128)
        print(f"{scene.name:34s} {name}: variance per sample {var:.4g}, "
              f"{1e3 * run.seconds / 128:.2f} ms per sample, efficiency {1 / (var * run.seconds / 128):.3g}")
    bpt_run, _, bpt_time = out["BPT"]
    pt_spp = max(1, round(128 * bpt_time / out["PT"][2]))        # PT spp in BPT's time
    pt_run = render_bpt(scene, 1, 6, spp=pt_spp, seed=3, techniques="pt")
    px = np.arange(scene.camera.pixels)
    for run, label, color in ((pt_run, f"PT, {pt_spp} spp", "tab:red"), (bpt_run, "BPT, 128 spp", "k")):
        ax.plot(px, run.image, color=color, lw=1, label=label)
        ax.fill_between(px, run.image - 2 * run.image_stderr, run.image + 2 * run.image_stderr,
                        color=color, alpha=0.2)
    ax.set_title(f"{scene.name}: equal time (±2 s.e.)", fontsize=10)
    ax.set_xlabel("pixel")
    ax.legend(fontsize=8)
axes[0].set_ylabel("radiance, lengths 1–6")
lc.show(fig, "bpt_vs_pt")

# %% [markdown]
# In the Cornell box as it is, a path tracer with next-event estimation is hard to
# beat: every visible surface sees the lamp, so $s = 1$ is an excellent technique,
# and BPT pays for techniques it barely needs.  With the lamp facing the ceiling,
# next-event estimation finds the lamp from almost nowhere, while light sub-paths
# light the ceiling and connect from there: BPT's variance per sample is an order of
# magnitude lower.  Robustness, not speed, is what the combination buys.
#
# ## Summary
#
# * Technique $s$ samples a path with density $\prod_{i<s} p_\to(x_i) \prod_{i\ge s} p_\leftarrow(x_i)$;
#   neighbours differ by the ratio $p_\to(x_s)/p_\leftarrow(x_s)$.
# * MIS weights follow from those ratios, the sample counts ($P$ for light tracing)
#   and which techniques can sample the path at all.
# * The weights suppress each technique where it is bad — the connection technique at
#   short edges — and BPT is robust where a single technique fails.
