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
# # Lesson 2 — Path tracing and light tracing
#
# *"Path tracing, light tracing, bidirectional path tracing: algorithms = different
# path sampling techniques."*  A path $x_0 \dots x_k$ can be built from either end.
# Flatland names a **technique** by $s$, the number of vertices taken from a light
# sub-path; the other $t = k + 1 - s$ come from a camera sub-path, and the two are
# joined by the connection edge $x_{s-1} x_s$:
#
# | technique | what it does | needs |
# |---|---|---|
# | $s = 0$ | path tracing: the camera sub-path *hits* an emitter | an area light |
# | $s = 1$ | path tracing with next-event estimation: connect to a point on a light | |
# | $t = 1$ ($s = k$) | light tracing: connect a light sub-path vertex to the camera, *splat* into the pixel it lands in | |
# | $t = 0$ | the light sub-path hits the lens | a thin lens |
#
# This lesson writes the two connections that are not "hit by chance" — next event
# toward a point light, and the light-tracing splat — and uses each in a twenty-line
# renderer, checked against the **exact** image of the scene (nested quadrature,
# `flatland.reference.quadrature`).

# %%
import math

import numpy as np

from flatland import lessons as lc
from flatland import render_techniques
from flatland.reference import scenes as ref_scenes
from flatland.reference.quadrature import quadrature_image

plt = lc.pyplot()

# %% [markdown]
# ## The scenes
#
# `point_light_floor`: a point light of intensity $I = 1$ W·rad⁻¹ at height 1 over a
# diffuse floor ($\rho = 0.8$), seen by a pinhole camera (red) that does not see the
# light.  Every path of length $k = 2$ is light → floor → camera (L D E).
# `light_two_walls`: a one-sided segment lamp over two walls, one shadowing the
# other; the camera sees the lamp itself ($k = 1$) and the lit floor ($k = 2$).

# %%
floor = ref_scenes.point_light_floor(pixels=24)
walls = ref_scenes.light_two_walls(pixels=32)
fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
lc.draw_scene(axes[0], floor, ray_length=3.2)
axes[0].set_xlim(-3, 3)
axes[0].set_title("point_light_floor")
lc.draw_scene(axes[1], walls, ray_length=4.0)
axes[1].set_title("light_two_walls")
lc.show(fig, "scenes")

# %% [markdown]
# ## 1. Next-event estimation toward a point light ($s = 1$)
#
# The camera's end of $f_j$ is its **importance** $W_e^{(j)}$, the counterpart of the
# light's $L_e$: how much pixel $j$ responds to radiance arriving along a ray
# (section 2 writes it out).  A camera ray through pixel $j$, its direction sampled
# uniformly in $u$ on the image line, has a density that cancels the camera's factors
# $W_e \cos\theta$ exactly, so each ray starts with the weight 1.  It hits the floor
# at $x$.  A camera sub-path cannot hit a point light ($s = 0$ is impossible), so the
# path is completed by **connecting** $x$ to the light.
#
# A point light of **intensity** $I$ (W·rad⁻¹) radiates $I$ watts per radian in
# every direction, its power $2\pi I$ in all.  The irradiance $E(x)$ (W·m⁻¹) is the
# power that crosses $x$'s segment per unit length there; the radiance that $x$
# reflects toward the camera is $f_s \cdot E$, and the estimate of the pixel is its
# mean over the camera rays.  (In 3D you may know $E = I\cos\theta / r^2$; flatland
# is not 3D, and lesson 1 says how a plane angle meets a segment.)

# %% [markdown]
# ### Exercise 2.1 — `next_event_point_light(x, n_x, f_x, light_pos, intensity)`
#
# Return the radiance reflected toward the camera by the point `x` (unit normal
# `n_x`, BSDF value `f_x` for this pair of directions) lit by a point light at
# `light_pos` of intensity `intensity`.  Visibility is 1 and the camera sees `x` from
# the lit side; `n_x` is the front normal and may point away from the light.  Derive
# $E$ first: the light's flux through a short piece $d\ell$ of $x$'s segment is $I$
# times the angle that piece subtends from the light.  The check also tries a
# grazing light and tiny and huge distances, and checks that your function leaves its
# arguments unchanged.

# %% tags=["exercise"]
def next_event_point_light(x, n_x, f_x, light_pos, intensity):
    """The radiance x reflects toward the camera, lit by a point light (visibility 1)."""
    d = light_pos - x
    r = math.hypot(d[0], d[1])
    return f_x * intensity * abs(n_x @ d) / r / r


# %%
lc.check_next_event_point_light(next_event_point_light)

# %% [markdown]
# A path tracer with next-event estimation for the floor, in numpy and your function:

# %%
rng = np.random.default_rng(2)
cam = floor.camera
P = cam.pixels
c = np.asarray(cam.position)
light = floor.lights[0]
f_floor = floor.materials["floor"].albedo / 2          # Lambertian: ρ/2 in the plane
n_floor = np.array([0.0, 1.0])


def floor_hit(o, w):
    """Where the ray o + t w meets the floor y = 0 (the whole view is floor)."""
    return o + (-o[1] / w[1]) * w


spp = 128
pt, pt_err = np.zeros(P), np.zeros(P)
for j in range(P):
    values = []
    for u in -cam.tan_half + (j + rng.uniform(size=spp)) * cam.pixel_width:
        w = cam.direction + u * cam.right
        w /= math.hypot(*w)
        x = floor_hit(c, w)
        values.append(next_event_point_light(x, n_floor, f_floor, np.asarray(light.position),
                                             light.intensity))
    pt[j], pt_err[j] = np.mean(values), np.std(values, ddof=1) / math.sqrt(spp)

exact = quadrature_image(floor, 2)
print("path tracer (s = 1) vs quadrature, mean over pixels:",
      f"{pt.mean():.5f} ± {math.sqrt((pt_err ** 2).sum()) / P:.5f} vs {exact.mean():.5f}")

# %% [markdown]
# ## 2. Light tracing ($t = 1$)
#
# Now start at the light.  A light sub-path of one vertex on the floor, $y$, carries
# the throughput $\beta = I / (p_{\text{light}}\, p_\sigma) = 2\pi I$ (one light,
# directions uniform, $p_\sigma = 1/(2\pi)$).  It is connected to the pinhole $c$ and
# lands in the pixel that the direction $c \to y$ passes through.  The factors of
# $f_j$ on the connection are $f_s(y)$, $G(y \leftrightarrow c)$ and the camera's
# **importance**
#
# $$ W_e(\theta) = \frac{1}{\Delta u \cos^3\theta}
#    \qquad\text{(in 3D: } \cos^4\text{)}, $$
#
# because the pixel value is the mean radiance over the pixel's width $\Delta u$ on
# the image line at unit distance, and $du = d\theta / \cos^2\theta$.  The camera has
# no surface: in $G$ its cosine is $\cos\theta$, the angle from the view direction.
# Every light path may land in any pixel, so the image is the sum of the splats
# divided by the **number of light paths** $N$ (not by the samples of one pixel).

# %% [markdown]
# ### Exercise 2.2 — `light_tracing_contribution(y, n_y, f_y, beta, camera)`
#
# Return `(pixel, value)`: the pixel the connection $y \to c$ lands in, and the
# factors of $f_j / p$ on the connection, $\beta\, f_y\, G(y \leftrightarrow c)\, W_e$.  `camera` is a `flatland.Camera`:
# `camera.position` ($c$), `camera.direction` ($d$), `camera.right` ($r$, $d$ turned
# clockwise), `camera.tan_half` ($\tan(\varphi/2)$), `camera.pixel_width` ($\Delta u$)
# and `camera.pixels` ($P$).  Pixel $j$ covers
# $u \in [-\tan(\varphi/2) + j\Delta u,\; -\tan(\varphi/2) + (j+1)\Delta u)$ with
# $u = (\omega \cdot r)/(\omega \cdot d)$; pixel 0 is the leftmost.  Return
# `(-1, 0.0)` when $y$ is behind the camera or outside its field of view (the view is
# $-\tan(\varphi/2) \le u < \tan(\varphi/2)$; a point just left of it is in no pixel).
# Visibility is 1.  The check tries points just outside each edge of the view and
# just either side of pixel edges.

# %% tags=["exercise"]
def light_tracing_contribution(y, n_y, f_y, beta, camera):
    """(pixel, value) of a light sub-path vertex y connected to the pinhole, (−1, 0.0) outside the view."""
    c = np.asarray(camera.position)
    d = y - c
    r = math.hypot(d[0], d[1])
    w = d / r                                           # from the camera toward y
    cos_c = w @ camera.direction
    if cos_c <= 0:                                      # behind the camera
        return -1, 0.0
    u = (w @ camera.right) / cos_c                      # where it crosses the image line
    j = math.floor((u + camera.tan_half) / camera.pixel_width)
    if not 0 <= j < camera.pixels:
        return -1, 0.0
    W_e = 1.0 / (camera.pixel_width * cos_c ** 3)
    G = abs(n_y @ w) * cos_c / r
    return j, beta * f_y * G * W_e


# %%
lc.check_light_tracing_contribution(light_tracing_contribution)

# %% [markdown]
# A light tracer for the floor: light paths from the point light, one bounce, splat.

# %%
N = 30_000
lt, lt_sq = np.zeros(P), np.zeros(P)
lp = np.asarray(light.position)
beta = 2 * math.pi * light.intensity                    # I / (p_light · p_σ), p_σ = 1/(2π)
for phi in rng.uniform(0, 2 * math.pi, N):
    w = np.array([math.cos(phi), math.sin(phi)])
    if w[1] >= 0:
        continue                                        # upward: escapes
    y = floor_hit(lp, w)
    if abs(y[0]) > 20:
        continue                                        # beyond the floor's ends
    j, value = light_tracing_contribution(y, n_floor, f_floor, beta, cam)
    if j >= 0:
        lt[j] += value
        lt_sq[j] += value * value
lt_mean = lt / N
lt_err = np.sqrt(np.maximum(lt_sq / N - lt_mean ** 2, 0) / (N - 1))
print("light tracer (t = 1) vs quadrature, mean over pixels:",
      f"{lt_mean.mean():.5f} ± {math.sqrt((lt_err ** 2).sum()) / P:.5f} vs {exact.mean():.5f}")

fig, ax = plt.subplots(figsize=(6.4, 3.6))
px = np.arange(P)
ax.plot(px, exact, "k-", lw=2, label="exact (quadrature)")
ax.errorbar(px - 0.12, pt, pt_err, fmt="o", ms=3, label=f"path tracing, s = 1 ({spp} rays / pixel)")
ax.errorbar(px + 0.12, lt_mean, lt_err, fmt="s", ms=3, label=f"light tracing, t = 1 ({N} light paths)")
ax.set_xlabel("pixel")
ax.set_ylabel("length-2 radiance (W·m⁻¹·rad⁻¹)")
ax.set_title("point_light_floor, L D E: your two connections")
ax.legend(fontsize=8)
lc.show(fig, "floor_pt_lt")

# %% [markdown]
# ## 3. The same techniques in flatland's engine
#
# `render_techniques(scene, length, spp)` runs **every** technique of one path length
# on the same sub-paths and returns each one's own (unweighted) estimate — here for
# `light_two_walls`, which has an area light, so $s = 0$ works too.  $t = 0$ needs a
# lens and is exactly zero with a pinhole (`can_sample` False).  Note `samples`:
# light tracing spends $P \cdot$ spp light paths on the whole image.

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
for ax, k in zip(axes, (1, 2)):
    r = render_techniques(walls, k, spp=256, seed=1)
    ref = quadrature_image(walls, k)
    ax.plot(ref, "k-", lw=2, label="exact (quadrature)")
    for s in r.s:
        if not r.can_sample[s]:
            print(f"k = {k}, s = {s} (t = {r.t[s]}): cannot sample this scene, image ≡ 0")
            continue
        rel = math.sqrt((r.unweighted_stderr[s] ** 2).sum()) / max(r.unweighted[s].sum(), 1e-300)
        print(f"k = {k}, s = {s} (t = {r.t[s]}): mean {r.unweighted[s].mean():.5f} "
              f"(exact {ref.mean():.5f}), relative standard error {rel:.3f}, {r.samples[s]} samples per pixel")
        ax.errorbar(np.arange(len(ref)) + 0.15 * (s - 1), r.unweighted[s], r.unweighted_stderr[s],
                    fmt="o", ms=3, label=f"s = {s}, t = {r.t[s]}")
    ax.set_title(f"light_two_walls, length k = {k}")
    ax.set_xlabel("pixel")
    ax.legend(fontsize=8)
axes[0].set_ylabel("radiance (W·m⁻¹·rad⁻¹)")
lc.show(fig, "walls_techniques")

# %% [markdown]
# All of them converge to the same image — each technique is an unbiased estimator
# of its own — but with very different noise: $s = 0$ waits to hit the lamp by chance;
# at $k = 2$, $s = 1$ (next event) aims at the lamp from the wall the camera sees, and
# light tracing ($t = 1$) shines from the lamp onto that wall and connects to the camera
# (at $k = 1$ the path has no wall vertex: $s = 1$ *is* light tracing).  Compare their
# error bars pixel by pixel: here next event wins almost everywhere, and where a
# technique loses it can lose by a lot — which is what lessons 4 and 5 exploit.
#
# ## Summary
#
# * Next-event estimation connects a camera sub-path to the light:
#   $E = I|\cos\theta|/r$ for a point light in 2D.
# * Light tracing connects a light sub-path to the camera: $W_e = 1/(\Delta u\cos^3\theta)$
#   in 2D, the splat lands in the pixel the connection passes through, and the image
#   is divided by the number of light paths.
# * Point lights cannot be hit ($s = 0$), pinholes cannot be hit ($t = 0$); both can be
#   connected to.
