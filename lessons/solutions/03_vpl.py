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
# # Lesson 3 — VPL rendering as a path sampling technique
#
# *Instant radiosity [Keller 1997]: 1. distribute VPLs, 2. accumulate VPL
# contributions.*  Seen through the path integral:
#
# 1. **distribute VPLs** = sample light sub-paths $y_0 y_1 \dots$; every vertex $y_i$
#    is a virtual point light whose "power" is the sub-path's throughput $\beta_i$;
# 2. **camera ray** = sample a camera sub-path $z_0 z_1$ (the pinhole and the point
#    $x = z_1$ it sees);
# 3. **VPL contribution** = the sub-path **connection** $y_i \leftrightarrow x$.
#
# So VPL rendering is one bidirectional technique: $s = i + 1$, $t = 2$, path length
# $k = i + 2$.  The estimator is the usual $f_j/p$: the sub-paths' throughputs times
# the factors of $f_j$ on the connection edge,
#
# $$ c = f_s(y_{i-1} \to y_i \to x)\; G(y_i \leftrightarrow x)\; f_s(y_i \to x \to z_0), $$
#
# and **nothing on that edge is importance sampled**.  $c$ diverges as
# $\|y_i - x\| \to 0$ ($G \propto 1/r$) and is huge for spiky BSDFs.  *Clamping*
# replaces $c$ by $\min(c, c_{\max})$: bounded contributions, at the price of energy.

# %%
import math

import numpy as np

from flatland import lessons as lc
from flatland import load_scene, render_techniques
from flatland.integrators.bpt import render_bpt
from flatland.integrators.vpl import render_vpl
from flatland.reference.furnace import furnace_value

plt = lc.pyplot()

# %% [markdown]
# ### Exercise 3.1 — `vpl_contribution(y, n_y, power, albedo_y, x, n_x, albedo_x, clamp)`
#
# A VPL at `y` (unit normal `n_y`, power $\beta$ = `power`) on a Lambertian surface of
# albedo $\rho_y$ lights the point `x` (normal `n_x`, Lambertian, albedo $\rho_x$) that
# the camera sees.  Return what it adds to the estimate at `x`: its power times the
# connection factor $c$ of the edge $y \leftrightarrow x$ (the factors of $f_j$ on that
# edge, above), with $c$ clamped at `clamp` $= c_{\max}$ (which may be `inf`).
#
# The conventions (`docs/conventions.md`): flatland's Lambertian BSDF in the plane is
# $f = \rho/2$; every surface scatters from both sides, and the VPL was lit from the
# side that faces `x`; visibility is 1.  Lesson 1's `geometry_term` is in the next cell.
# The lesson passes the same arrays for every pixel: do not change them.
#
# *Clamp the connection factor $c$, not $\beta c$*: $c$ is a property of the
# geometry and the materials (m⁻¹·rad⁻²), while $\beta$ shrinks as more VPLs share the
# light's power — a threshold on $\beta c$ would change with the number of VPLs.

# %%
def geometry_term(x, nx, y, ny):
    """G(x ↔ y) = |cos θ_x| |cos θ_y| / ‖x − y‖ (lesson 1, exercise 1.1)."""
    d = y - x
    r = math.hypot(d[0], d[1])
    w = d / r
    return abs(nx @ w) * abs(ny @ w) / r


# %% tags=["exercise"]
def vpl_contribution(y, n_y, power, albedo_y, x, n_x, albedo_x, clamp):
    """What the VPL at y adds at x: its power times the connection factor, clamped at clamp."""
    c = (albedo_y / 2) * geometry_term(y, n_y, x, n_x) * (albedo_x / 2)
    return power * min(c, clamp)


# %%
lc.check_vpl_contribution(vpl_contribution)

# %% [markdown]
# ## 1. The singularity
#
# A VPL on the floor a distance $a$ from a corner, and a point on the wall a distance
# $a$ above it: as $a \to 0$, $r = a\sqrt2$ and $G = 1/(2r)$ grows without bound.
# Clamping cuts it off — the clamped part is energy the image never gets back.

# %%
a = np.geomspace(1.0, 1e-4, 60)
corner = np.array([1.0, -1.0])
n_floor, n_wall = np.array([0.0, 1.0]), np.array([-1.0, 0.0])
fig, ax = plt.subplots(figsize=(6.4, 3.6))
for clamp, style in ((math.inf, "k-"), (10.0, "--"), (1.0, "--"), (0.1, "--")):
    c = [vpl_contribution(corner + [-ai, 0.0], n_floor, 1.0, 0.5, corner + [0.0, ai], n_wall, 0.5, clamp)
         for ai in a]
    ax.loglog(a * math.sqrt(2), c, style, label="no clamping" if math.isinf(clamp) else f"clamp {clamp:g}")
ax.set_xlabel("‖y − x‖ (VPL to the shaded point, both near a corner)")
ax.set_ylabel("contribution of a VPL of power 1")
ax.set_title("c = f G f diverges like 1/r")
ax.legend(fontsize=8)
lc.show(fig, "singularity")

# %% [markdown]
# ## 2. A VPL renderer in the furnace
#
# The furnace is a closed square room whose walls are Lambertian ($\rho = 0.5$) and
# emit $L_e = 1$: its length-$k$ image is exactly $L_e \rho^{k-1}$ in every pixel
# (`flatland.reference.furnace`).  The room is convex, so every wall point sees
# every other: no visibility tests.  We render $k = 3$: light → VPL → $x$ → camera.
#
# * A light sub-path starts at a uniform point of the perimeter ($p_A = 1/8$) and
#   leaves into the room with a cosine-distributed direction ($p_\sigma = \cos/2$);
#   the VPL is where it hits the wall, with power
#   $\beta_1 = L_e |\cos\theta_0| / (p_A\, p_\sigma) = 16 L_e$.
# * Each camera ray finds $x$; the pixel's estimate is the mean over camera rays of
#   $\frac1n \sum_{\text{VPLs}}$ `vpl_contribution(…)`.
#
# The camera looks into a corner.

# %%
furnace = load_scene("furnace").with_camera(pixels=48)
cam = furnace.camera
rho, Le = furnace.materials["wall"].albedo, furnace.materials["wall"].emission
rng = np.random.default_rng(3)


def hit_room(o, w):
    """Exit point of the ray o + t w from the square [−1, 1]², and the wall's normal."""
    tx = (math.copysign(1.0, w[0]) - o[0]) / w[0] if w[0] != 0 else math.inf
    ty = (math.copysign(1.0, w[1]) - o[1]) / w[1] if w[1] != 0 else math.inf
    if tx < ty:
        return o + tx * w, np.array([math.copysign(1.0, w[0]), 0.0])
    return o + ty * w, np.array([0.0, math.copysign(1.0, w[1])])


def perimeter_point(u):
    """A point at arc length 8u along the square's boundary, and its outward normal."""
    side, t = divmod(8.0 * u, 2.0)
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    normals = [(0, -1), (1, 0), (0, 1), (-1, 0)]
    a, b = np.array(corners[int(side)], float), np.array(corners[(int(side) + 1) % 4], float)
    return a + (t / 2.0) * (b - a), np.array(normals[int(side)], float)


n_vpl = 128
vpls = []
for u0, u1 in rng.uniform(size=(n_vpl, 2)):
    y0, n0 = perimeter_point(u0)
    s = 2 * u1 - 1                                   # sin θ, θ = asin(2u − 1) from the inner normal
    inner, tangent = -n0, np.array([-n0[1], n0[0]])
    w = math.sqrt(1 - s * s) * inner + s * tangent
    y1, n1 = hit_room(y0 + 1e-9 * inner, w)
    vpls.append((y1, n1, 2 * Le * 8.0))              # β_1 = Le |cos| / (p_A p_σ) = 16 Le

spp = 2
clamps = (math.inf, 0.1, 0.03)
images = {cl: np.zeros(cam.pixels) for cl in clamps}
c0 = np.asarray(cam.position)
for j in range(cam.pixels):
    for u in -cam.tan_half + (j + rng.uniform(size=spp)) * cam.pixel_width:
        w = cam.direction + u * cam.right
        x, nx = hit_room(c0, w / math.hypot(*w))
        for cl in clamps:
            images[cl][j] += sum(vpl_contribution(y, ny, beta, rho, x, nx, rho, cl)
                                 for y, ny, beta in vpls) / (n_vpl * spp)

exact = furnace_value(rho, Le, 3)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), gridspec_kw={"width_ratios": [1, 2.2]})
lc.draw_scene(axes[0], furnace, ray_length=2.0)
for y, _, _ in vpls:
    axes[0].plot(*y, "o", color="k", ms=2.5, zorder=5)
axes[0].set_title(f"{n_vpl} VPLs (black dots)")
for cl in clamps:
    label = "no clamping" if math.isinf(cl) else f"clamp {cl:g}"
    axes[1].plot(images[cl], label=f"{label}: mean {images[cl].mean():.3f}")
    print(f"{label:12s} image mean {images[cl].mean():.4f}  (exact {exact})")
axes[1].axhline(exact, color="k", lw=1, ls=":", label=f"exact Le ρ² = {exact}")
axes[1].set_xlabel("pixel (the room's corner is in the middle)")
axes[1].set_ylabel("length-3 radiance")
axes[1].set_title("Your VPL renderer in the furnace")
axes[1].legend(fontsize=8)
lc.show(fig, "furnace_vpl")

# %% [markdown]
# The exact image is flat, $L_e \rho^2 = 0.25$ in every pixel.  Unclamped, the estimate
# is unbiased, but lumpy: the **same** VPLs serve every pixel, so the error is
# correlated from pixel to pixel — a VPL that happens to lie close to the corner makes
# the spike (about 0.42) just beside it, and the corner pixel itself dips (to about
# 0.15).  Near the corner much of the light comes from the few VPLs close by: usually
# too few of them (a dip), now and then one very close (a spike).  The VPL "splotches"
# are the same thing as path tracing's noise, variance, only correlated.
#
# Clamping at 0.1 cuts the spike down to a bump (about 0.30) and leaves the dip: its
# mean happens to come out at 0.250, because the energy it removed was an excess of
# this VPL set — clamping removed energy, and a right mean is no proof of an unbiased
# image.  Clamping at 0.03 also cuts the contributions of VPLs at ordinary distances
# from the corner: the image is too dark over about ten pixels on either side of it, and
# the mean (0.237) is 5 % low.  That is the bias, and it lives where VPLs are close to
# the shaded points.

# %% [markdown]
# ## 3. Clamping in the Cornell box: the bias as the threshold falls
#
# `flatland.integrators.vpl.render_vpl` is the same algorithm in the engine (any scene,
# visibility, lengths 2 … 4 here), with independent *replicas* of the whole VPL set
# to get honest standard errors.  The reference is bidirectional path tracing of the
# same lengths.

# %%
cornell = load_scene("cornell").with_camera(pixels=64)
thresholds = [math.inf, 10.0, 3.0, 2.0, 1.4, 1.0, 0.7, 0.5, 0.3]
vpl = render_vpl(cornell, 2, 4, n_paths=256, spp=4, seed=1, replicas=8, clamps=thresholds)
bpt = render_bpt(cornell, 2, 4, spp=2048, seed=2)
ref_mean = bpt.image.mean()
ref_err = math.sqrt((bpt.image_stderr ** 2).sum()) / len(bpt.image)
print(f"bidirectional reference, lengths 2–4: image mean {ref_mean:.4f} ± {ref_err:.4f}")
rel, rel_err = [], []
for cl in thresholds:
    per_replica = vpl.replica_images[:, vpl.index(cl), 2:5].sum(axis=1).mean(axis=1)
    rel.append(per_replica.mean() / ref_mean)
    rel_err.append(per_replica.std(ddof=1) / math.sqrt(len(per_replica)) / ref_mean)
    print(f"clamp {cl:>6g}: image mean {per_replica.mean():.4f}, {100 * rel[-1]:.1f} % of the reference")

# the connection technique s = 2, t = 2 of length 3 is what VPLs estimate at k = 3
tech = render_techniques(cornell, 3, spp=1024, seed=4)
v3 = vpl.replica_images[:, 0, 3].mean(axis=1)
print(f"k = 3: unclamped VPLs {v3.mean():.4f} ± {v3.std(ddof=1) / math.sqrt(len(v3)):.4f}, "
      f"technique s = 2, t = 2: {tech.unweighted[2].mean():.4f} ± "
      f"{math.sqrt((tech.unweighted_stderr[2] ** 2).sum()) / cornell.camera.pixels:.4f}")

fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
axes[0].plot(bpt.image, "k-", lw=2, label="BPT reference")
for cl in (math.inf, 2.0, 1.0, 0.5):
    axes[0].plot(vpl.image(cl), lw=1, label="no clamping" if math.isinf(cl) else f"clamp {cl:g}")
axes[0].set_xlabel("pixel")
axes[0].set_ylabel("radiance, lengths 2–4")
axes[0].set_title("Cornell box: VPL images")
axes[0].legend(fontsize=7)
finite = [cl if math.isfinite(cl) else 30.0 for cl in thresholds]
axes[1].errorbar(finite, rel, rel_err, fmt="o-")
axes[1].axhline(1.0, color="k", lw=1, ls=":")
axes[1].set_xscale("log")
axes[1].set_xlabel("clamping threshold c_max (rightmost point: none)")
axes[1].set_ylabel("image mean / reference")
axes[1].set_title("Clamping only removes energy")
lc.show(fig, "cornell_clamping")

# %% [markdown]
# The first energy to go is where the connection factor is largest: the VPLs *on the
# lamp* ($y_0$, whose factor is $L_e\, G\, f$ with $L_e = 8$) seen from the surfaces
# nearest to it, and VPLs close to the shaded point in corners.  Above $c_{\max} \approx 3$
# nothing is lost here — and nothing is gained either: the threshold that removes the
# splotches of a given scene has to be found by hand, and it is a bias.

# %% [markdown]
# ## Summary
#
# * VPL rendering is the bidirectional technique $(s, t = 2)$: the VPLs are light
#   sub-path vertices, their contribution is the connection.
# * The connection edge is not importance sampled: $f\,G\,f$ diverges as the VPL
#   approaches the shaded point, and the splotches are its (correlated) variance.
# * Clamping trades that variance for bias: it only ever removes energy, most where
#   VPLs are close (corners) or BSDFs spiky.
#
# Lesson 4 shows the cure in one dimension: combine techniques with multiple
# importance sampling.
