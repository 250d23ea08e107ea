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
# # Lesson 6 — The limits of local path sampling
#
# *"Bidirectional path tracing is much more robust than path tracing, light tracing
# or VPL rendering.  However, it still struggles with the specular-diffuse-specular
# paths: the caustics at the pool bottom."*
#
# The built-in `pool`: a diffuse pool (D) full of water whose wavy surface is a
# dielectric (S), a pinhole camera (E) looking into it, and a small lamp (L) above.
# The caustics on the bottom, seen through the water, are paths
#
# $$ x_0\, x_1\, x_2\, x_3\, x_4 = L\; S\; D\; S\; E \qquad (k = 4). $$
#
# Every bidirectional technique builds a path from two sub-paths and **one
# connection edge** $x_{s-1} x_s$, and a connection needs both of its end points to
# be non-delta: a delta BSDF (mirror, glass) scatters into one direction only, which a
# given edge misses with probability 1.  Sampling *through* a delta vertex is no
# problem — a sub-path just follows the reflection or refraction.

# %%
import math
from dataclasses import replace

import numpy as np

from flatland import PointLight, load_scene, render_techniques
from flatland import lessons as lc
from flatland.figures.sds import caustic_pixels

plt = lc.pyplot()
pool = load_scene("pool")

fig, ax = plt.subplots(figsize=(6.4, 4.2))
lc.draw_scene(ax, pool, ray_length=1.6)
ax.set_title("pool: tiles and ground (grey), water (cyan), lamp (gold), camera (red)")
lc.show(fig, "pool")

# %% [markdown]
# ### Exercise 6.1 — `can_sample(s, delta, point_light, pinhole)`
#
# Decide whether technique `s` can produce a path $x_0 \dots x_k$ at all, from its
# flags alone: `delta[i]` (a numpy bool array, $i = 0 \dots k$) is True where $x_i$ is
# a delta vertex; `point_light` is True if $x_0$ is a point light, `pinhole` if $x_k$ is
# a pinhole.  The end points do not scatter ($x_0$ emits, $x_k$ receives), so
# `delta[0]` and `delta[k]` are always False, even for a light on a mirror.
#
# Technique $s$ takes $x_0 \dots x_{s-1}$ from a light sub-path and the other $t = k+1-s$
# vertices from a camera sub-path.  With $s = 0$ there is no light vertex: the camera
# sub-path must end on the light by chance; with $t = 0$ there is no camera vertex: the
# light sub-path must end on the lens by chance.  A point light has no area and a
# pinhole no aperture; both emit or receive in every direction.  Decide, for each
# technique, whether the event it relies on has a nonzero probability.

# %% tags=["exercise"]
def can_sample(s, delta, point_light, pinhole):
    """Whether technique s can sample a path with these delta flags."""
    k = len(delta) - 1
    if s == 0:
        return not point_light          # hit the light by chance: needs an area light
    if s == k + 1:
        return not pinhole              # hit the lens by chance: needs an aperture
    return not delta[s - 1] and not delta[s]


# %%
lc.check_can_sample(can_sample)

# %% [markdown]
# ## Which techniques can sample L S D S E?

# %%
k = 4
paths = {"L S D S E": np.array([False, True, False, True, False]),
         "L D D D E": np.array([False, False, False, False, False])}
configs = [("point light, pinhole", True, True), ("small lamp, pinhole", False, True),
           ("point light, thin lens", True, False), ("small lamp, thin lens", False, False)]
fig, axes = plt.subplots(1, 2, figsize=(10, 2.6), sharey=True)
fig.subplots_adjust(wspace=0.04)
for ax, (name, delta) in zip(axes, paths.items()):
    grid = np.array([[can_sample(s, delta, pl, ph) for s in range(k + 2)] for _, pl, ph in configs])
    ax.imshow(grid, cmap="RdYlGn", vmin=-0.3, vmax=1.3, aspect="auto")
    for (i, s), ok in np.ndenumerate(grid):
        ax.text(s, i, "yes" if ok else "—", ha="center", va="center", fontsize=8)
    ax.set_xticks(range(k + 2), [f"s={s}\nt={k + 1 - s}" for s in range(k + 2)], fontsize=7)
    ax.set_yticks(range(len(configs)), [c[0] for c in configs], fontsize=8)
    ax.set_title(name)
axes[1].tick_params(labelleft=False)
lc.show(fig, "which_techniques")
for _, pl, ph in configs:
    able = [s for s in range(k + 2) if can_sample(s, paths["L S D S E"], pl, ph)]
    print(f"L S D S E, {_:24s}: techniques {able if able else 'none — the caustic renders black'}")

# %% [markdown]
# With a point light and a pinhole, **no technique** samples the caustic: it is not
# noisy, it is missing (every estimate is exactly zero).  A lamp of finite size leaves
# $s = 0$ alone: a camera path refracted by the water, bounced off the bottom and
# refracted again has to *hit* the lamp by chance.  A thin lens leaves $t = 0$ alone.
#
# ## The renders
#
# Every technique of length 4, for the lamp as it is (0.02 wide), for a point light of
# the same power at the same place, and for that point light seen through a thin lens.
# Marked: the *caustic pixels*, through which every length-4 path is L S D S E —
# `flatland.figures.sds.caustic_pixels` finds them by casting rays: through the pixel,
# into the water, refracted onto the bottom, and reflected off the water into the
# empty sky (a reflection that met a wall would add L D D S E paths, which
# connections do sample).  That mark is a lower bound: in the other lit pixels of the
# pool, too, nearly all the radiance comes from $s = 0$, that is from paths no
# connection samples; the second band marks those where $s = 0$ gives at least 90 %.
# The three renders share one logarithmic axis (a 0 is not drawn), so that you can
# compare them: with the point light the caustic pixels are exactly 0 and the others
# hundreds of times darker than with the lamp (the printout says how much); the thin
# lens brings the caustic back through $t = 0$ alone.

# %%
lamp = next(sh for sh in pool.shapes if sh.name == "lamp")
lamp_mat = pool.materials[lamp.materials[0]]
centre = lamp.points.mean(axis=0)
width0 = float(np.hypot(*(lamp.points[1] - lamp.points[0])))
power = 2 * lamp_mat.emission * width0                       # one side: Φ = 2 Le ℓ


def with_lamp(width, scene=pool):
    """The pool with its lamp resized to ``width``, at constant power."""
    half = np.array([width / 2, 0.0])
    mat = replace(lamp_mat, emission=power / (2 * width))
    shapes = [replace(sh, points=np.array([centre - half, centre + half])) if sh.name == "lamp" else sh
              for sh in scene.shapes]
    return replace(scene, shapes=shapes, materials={**scene.materials, lamp_mat.name: mat},
                   name=f"lamp {width:g} wide")


point = replace(pool, shapes=[sh for sh in pool.shapes if sh.name != "lamp"],
                lights=[PointLight(tuple(centre), intensity=power / (2 * math.pi))], name="point light")
lens = point.with_camera(type="thin_lens", aperture=0.05, focus_distance=1.4)
lens = replace(lens, name="point light, thin lens")

caustic = caustic_pixels(pool)["caustic"]
cam = pool.camera
print(f"{caustic.sum()} caustic pixels of {cam.pixels}")

renders = {scene.name: render_techniques(scene, k, spp=256, seed=1) for scene in (pool, point, lens)}
base = renders[pool.name]
with np.errstate(invalid="ignore", divide="ignore"):
    share0 = np.where(base.image > 0, base.weighted[0] / base.image, 0.0)
lit0 = ~caustic & (share0 >= 0.9) & (base.image > 0)   # lit (almost) only by s = 0 in the pool
print(f"pool, unmarked pixels: {base.weighted[0][~caustic].sum() / base.image[~caustic].sum():.1%} of "
      f"their radiance from s = 0; {lit0.sum()} of them get ≥ 90 % from s = 0")
px = np.arange(cam.pixels)
fig, axes = plt.subplots(3, 1, figsize=(11, 7.2), sharex=True, sharey=True)
fig.subplots_adjust(right=0.74, hspace=0.3)
for ax, (name, r) in zip(axes, renders.items()):
    ax.fill_between(px, 1e-6, 1e3, where=caustic, color="tab:cyan", alpha=0.2, step="mid", lw=0,
                    label="caustic pixels: L S D S E only")
    ax.fill_between(px, 1e-6, 1e3, where=lit0, color="tab:olive", alpha=0.15, step="mid", lw=0,
                    label="other pixels ≥ 90 % from s = 0\nin the pool (the caustic too)")
    for s in r.s:
        if r.can_sample[s] and r.weighted[s].any():
            ax.plot(px, r.weighted[s], lw=0.9, label=f"s = {s}, t = {r.t[s]} (weighted)")
    ax.plot(px, r.image, "k", lw=1.4, label="combined")
    inside, outside = r.image[caustic], r.image[~caustic]
    by = [int(s) for s in r.s if r.weighted[s][caustic].any()]
    print(f"{name:24s}: caustic pixels' mean {inside.mean():.4g}, {(inside == 0).mean():.0%} of them "
          f"exactly 0, techniques contributing there: {by or 'none'}; other pixels' mean "
          f"{outside.mean():.4g} ({base.image[~caustic].mean() / max(outside.mean(), 1e-300):.3g}× "
          "darker than the pool's)")
    ax.set_yscale("log")
    ax.set_title(name, fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.02))
axes[0].set_ylim(1e-5, 5)
axes[1].set_ylabel("radiance, length 4 (log; 0 not drawn)")
axes[-1].set_xlabel("pixel")
lc.show(fig, "renders")

# %% [markdown]
# ## A shrinking light
#
# At constant power, a lamp of width $\ell$ has radiance $\propto 1/\ell$ and is hit
# with probability $\propto \ell$: technique $s = 0$'s samples are rarer and larger,
# and its variance per sample grows like $1/\ell$ — "the smaller the source, the
# lower the probability of hitting it, and the higher the estimator variance".

# %%
small = pool.with_camera(pixels=64)
mask = caustic_pixels(small)["caustic"]
widths = np.array([0.08, 0.04, 0.02, 0.01, 0.005, 0.0025])
rel_var = []
for wdt in widths:
    spp = int(128 * 0.04 / wdt)               # more samples for smaller lamps: as many hits
    r = render_techniques(with_lamp(wdt, small), k, spp=spp, seed=2)
    m, e = r.image[mask], r.image_stderr[mask]
    # the variance of one sample's estimate of the caustic pixels' mean, relative to it
    rel_var.append(spp * (e ** 2).sum() / m.sum() ** 2)
    print(f"lamp {wdt:6.4f} wide, {spp:4d} spp: caustic mean {m.mean():.3f}, relative variance "
          f"per sample {rel_var[-1]:.3g}, techniques: {[int(s) for s in r.s if r.weighted[s][mask].any()]}")
rel_var = np.array(rel_var)
slope = np.polyfit(np.log(widths), np.log(rel_var), 1)[0]
fig, ax = plt.subplots(figsize=(5.4, 3.6))
ax.loglog(widths, rel_var, "o-", label=f"s = 0, the only technique (slope {slope:.2f})")
ax.loglog(widths, rel_var[2] * widths[2] / widths, "k:", label="∝ 1/ℓ")
ax.set_xticks(widths, [f"{w:g}" for w in widths], fontsize=8)
ax.minorticks_off()
ax.set_xlabel("lamp width ℓ (constant power)")
ax.set_ylabel("relative variance per sample")
ax.set_ylim(0.5 * rel_var.min(), 2 * rel_var.max())
ax.set_title("L S D S E: the caustic under a shrinking lamp")
ax.legend(fontsize=8)
lc.show(fig, "shrinking_light")

# %% [markdown]
# In the limit — a point light and a pinhole — local path sampling cannot sample
# these paths at all.  The alternatives the course ends with:
#
# * **global** path sampling, Metropolis light transport (its initial path still comes
#   from local sampling);
# * leaving the path integral: density estimation, **photon mapping**;
# * unifying the two: **vertex connection and merging**, which writes photon mapping
#   as a path sampling technique and combines it with BPT by MIS.
#
# ## Summary
#
# * A technique fails on a path exactly when its connection edge touches a delta
#   vertex, or when it would have to hit a point light or a pinhole.
# * L S D S E leaves at most $s = 0$ (an area light) and $t = 0$ (a lens); with a point
#   light and a pinhole, nothing: the caustic is black, not noisy.
# * As the light shrinks, the variance of the one remaining technique grows like $1/\ell$.
