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
# # Lesson 1 — The path integral in flatland
#
# *Křivánek, "Bidirectional path sampling techniques": "Algorithms = different path
# sampling techniques."*  Before we sample anything, this lesson sets up **what** is
# integrated, in the plane: the path integral, its measure, the geometry term, and the
# two ways of writing a sampling density (per radian, per metre).
#
# A pixel's value is an integral over light transport paths
# $\bar x = x_0 x_1 \dots x_k$ ($x_0$ on a light, $x_k$ at the camera; $k$ edges):
#
# $$ I_j = \sum_{k \ge 1} \int f_j(x_0 \dots x_k)\; d\ell(x_0) \cdots d\ell(x_k), $$
#
# where $d\ell$ is arc length on the segments — flatland's "area" measure — and the
# **measurement contribution** is
#
# $$ f_j(\bar x) = L_e(x_0 \to x_1)\, G(x_0 \leftrightarrow x_1)
#    \prod_{i=1}^{k-1} f_s(x_{i-1} \to x_i \to x_{i+1})\, G(x_i \leftrightarrow x_{i+1})
#    \cdot W_e^{(j)}(x_{k-1} \to x_k). $$
#
# Every algorithm of this course estimates $I_j$ with the same estimator,
# $\langle I_j \rangle = f_j(\bar x) / p(\bar x)$; they differ only in how they sample
# $\bar x$, i.e. in $p(\bar x)$, the density of the whole path per unit of
# $d\ell(x_0) \cdots d\ell(x_k)$.
#
# **How to work.**  Cells tagged `exercise` hold a function for you to write.  Until
# you do, running the lesson stops there with a `NotImplementedError` that says what
# to write.  The cell after each exercise checks your function against flatland's on
# random inputs, and tells you what is wrong when something is (a missing cosine, a
# power of distance too many, …).  Solutions are in `lessons/solutions/`.

# %%
import math

import numpy as np

from flatland import lessons as lc

plt = lc.pyplot()          # Agg when run as a script: figures go to lessons/figures/

# %% [markdown]
# ## 1. The geometry term in the plane
#
# In the plane, a short piece $d\ell$ of a segment at distance $r$, tilted by
# $\theta_y$ from the line of sight, subtends the plane angle
#
# $$ d\theta = \frac{|\cos\theta_y|\, d\ell}{r} $$
#
# (an arc of a circle of radius $r$ is $r$ times its angle).  Radiance $L$ leaving $x$
# is measured per unit of *projected* angle, $|\cos\theta_x|\,d\theta$, where
# $\theta_x$ is the tilt of the direction $x \to y$ from $x$'s normal.  The
# **geometry term** $G(x \leftrightarrow y)$ is the factor that turns "per unit
# projected angle at $x$" into "per unit length $d\ell(y)$ at $y$": the power that
# $x$'s piece $d\ell(x)$ sends into the piece $d\ell(y)$ is
# $L\, G(x \leftrightarrow y)\, d\ell(x)\, d\ell(y)$, times a visibility
# $V(x, y) \in \{0, 1\}$.  It is symmetric in $x$ and $y$.
#
# In 3D a patch subtends the solid angle $\cos\theta_y\, dA / r^2$, and the 3D
# geometry term follows from it; flatland's follows from the plane angle above.
# Flatland's surfaces are two-sided, and a segment's normal is its *front* normal,
# which may point away from the other point: a tilt is a tilt on either side
# (`docs/conventions.md`, "The geometry term and changes of measure").

# %% [markdown]
# ### Exercise 1.1 — `geometry_term(x, nx, y, ny)`
#
# Return $G(x \leftrightarrow y)$ for points `x`, `y` (numpy arrays of two numbers)
# with unit normals `nx`, `ny`.  Take $V = 1$ (nothing in between).  Derive it from
# the two facts above: the projected angle at $x$, and the plane angle that $d\ell(y)$
# subtends from $x$.  The check also tries grazing edges and tiny and huge distances,
# and it checks that your function leaves its arguments unchanged.

# %% tags=["exercise"]
def geometry_term(x, nx, y, ny):
    """The geometry term G(x ↔ y) in the plane, visibility 1.

    x, y: points (numpy arrays of 2); nx, ny: unit normals at x and y.
    """
    d = y - x
    r = math.hypot(d[0], d[1])
    w = d / r                                   # unit direction x → y
    return abs(nx @ w) * abs(ny @ w) / r


# %%
lc.check_geometry_term(geometry_term)

# %% [markdown]
# **What one power of distance means.**  Seen from a point $x$ at height $h$ above a
# floor (its normal facing the floor), the integral of $G$ over the floor is the
# projected angle the floor subtends:
#
# $$ \int_{-L}^{L} G(x \leftrightarrow y)\, d\ell(y) = \int |\cos\theta_x|\, d\theta
#    = \frac{2L}{\sqrt{L^2 + h^2}} \;\xrightarrow{L\to\infty}\; 2, $$
#
# the 2D counterpart of the $\pi$ of $\int \cos\theta\, d\omega$ in 3D, and the
# reason why a Lambertian BRDF is $\rho/2$ in flatland.  Your `geometry_term`, by
# the midpoint rule:

# %%
h = 1.0
x, nx = np.array([0.0, h]), np.array([0.0, -1.0])
n_floor = np.array([0.0, 1.0])
for L in (1.0, 10.0, 100.0):
    ys = np.linspace(-L, L, 4001)
    mid, dl = 0.5 * (ys[1:] + ys[:-1]), ys[1] - ys[0]
    integral = sum(geometry_term(x, nx, np.array([u, 0.0]), n_floor) for u in mid) * dl
    print(f"L = {L:5g}:  ∫ G dℓ = {integral:.5f}   exact 2L/√(L²+h²) = {2 * L / math.hypot(L, h):.5f}")

# %% [markdown]
# Along the floor, $G = h^2 / r^3$ in 2D against $h^2 / r^4$ in 3D: both cosines
# fall off like $h/r$, and the distance adds one power in the plane, two in space.

# %%
fig, ax = plt.subplots(figsize=(6.4, 3.6))
us = np.linspace(0.0, 6.0, 301)
for h, color in ((0.5, "tab:blue"), (1.0, "tab:orange"), (2.0, "tab:green")):
    x = np.array([0.0, h])
    G = [geometry_term(x, nx, np.array([u, 0.0]), n_floor) for u in us]
    r = np.hypot(us, h)
    ax.semilogy(us, G, color=color, label=f"2D, h = {h:g}:  h²/r³")
    ax.semilogy(us, h * h / r ** 4, color=color, ls=":", label=f"3D, h = {h:g}:  h²/r⁴")
ax.set_xlabel("position y on the floor (x stands at height h above 0)")
ax.set_ylabel("G(x ↔ y)")
ax.set_title("The geometry term along a floor")
ax.legend(fontsize=8, ncol=2)
lc.show(fig, "geometry_term")

# %% [markdown]
# ## 2. Densities per radian and per metre
#
# A sampler that picks a **direction** at $x$ has a density $p_\sigma(\omega)$ in
# plane angle (rad⁻¹).  The ray hits the first surface at $y$; the same event, seen
# as a choice of the **point** $y$, has a density per unit length (m⁻¹), $p_A(y)$.
# It is one event, so it has one probability: the directions $d\theta$ around
# $\omega$ and the piece $d\ell$ of $y$'s segment that they reach carry the same,
# $p_A(y)\, d\ell = p_\sigma(\omega)\, d\theta$.  How long that piece is, you found
# in section 1.
#
# The path density $p(\bar x)$ in $f_j / p$ is a product of such per-vertex area
# densities, one for each $x_i$.

# %% [markdown]
# ### Exercise 1.2 — `angle_to_area(pdf_angle, cos_y, dist)`
#
# Convert a direction density `pdf_angle` (rad⁻¹) at x into the density (m⁻¹) of the
# point y the ray hits: `cos_y` is the cosine at y between its normal and the ray
# (signed: it is measured against y's front normal, and a ray may hit the back side),
# `dist` is ‖x − y‖.  The check also tries grazing rays ($\cos\theta_y = 0$) and tiny
# and huge distances.

# %% tags=["exercise"]
def angle_to_area(pdf_angle, cos_y, dist):
    """The density per metre (m⁻¹) of the point y hit by a ray sampled with pdf_angle (rad⁻¹)."""
    return pdf_angle * abs(cos_y) / dist


# %%
lc.check_angle_to_area(angle_to_area)

# %% [markdown]
# Written with the *projected*-angle density $p^\perp = p_\sigma / |\cos\theta_x|$,
# your conversion is the course's "digression" slide,
# $p_A(y) = p^\perp(x \to y)\, G(x \leftrightarrow y)$ (for $V = 1$): sampling a
# direction and shooting a ray importance-samples the geometry term of that edge —
# which a *connection* between two given points never does (lessons 3 and 5).
#
# **Check it on samples.**  Flatland's diffuse surfaces sample cosine-distributed
# directions, $\theta = \arcsin(2u - 1)$ with $p_\sigma(\theta) = \cos\theta / 2$
# (`flatland.kernels.sampling.sample_cosine`).  From $x$ at height $h$, facing down,
# the rays land on the floor; the histogram of the landing points, per metre,
# must follow your `angle_to_area`.

# %%
rng = np.random.default_rng(1)
h = 1.0
theta = np.arcsin(2 * rng.uniform(size=200_000) - 1)       # angle from the normal (0, −1)
landing = h * np.tan(theta)                                 # where the ray meets y = 0
edges = np.linspace(-4, 4, 81)
counts, _ = np.histogram(landing, bins=edges)
density = counts / (len(theta) * np.diff(edges))            # samples per metre
grid = np.linspace(-4, 4, 401)
r = np.hypot(grid, h)
cos_theta = h / r                                           # at x, and at the floor point too
p_area = [angle_to_area(0.5 * c, c, d) for c, d in zip(cos_theta, r)]

fig, ax = plt.subplots(figsize=(6.4, 3.4))
ax.stairs(density, edges, color="0.6", fill=True, label="landing points of cosine-sampled rays")
ax.plot(grid, p_area, color="tab:red", label="angle_to_area(cos θ / 2, cos θ_y, r) = h²/(2r³)")
ax.set_xlabel("position on the floor")
ax.set_ylabel("density (m⁻¹)")
ax.set_title("One sample, two densities: per radian at x, per metre at y")
ax.legend(fontsize=8, loc="upper right")
lc.show(fig, "angle_to_area")
inside = np.abs(landing) < 4
print(f"fraction landing in [−4, 4]: sampled {inside.mean():.4f}, "
      f"∫ p_A dℓ = {np.sum(np.diff(grid) * 0.5 * (np.add(p_area[1:], p_area[:-1]))):.4f}, "
      f"exact sin(atan 4) = {4 / math.hypot(4, h):.4f}")

# %% [markdown]
# **The same integral in two measures.**  The irradiance that a segment lamp of
# radiance $L_e$ gives at $x$ is an integral over the lamp (per metre) or over
# directions (per radian):
#
# $$ E(x) = \int_{\text{lamp}} L_e\, G(x \leftrightarrow y)\, d\ell(y) = \int L_e\, |\cos\theta_x|\, d\theta
#    = L_e (\sin\theta_2 - \sin\theta_1). $$
#
# Estimator A samples a point $y$ uniformly on the lamp ($p_A = 1/\ell$) and returns
# $L_e G / p_A$; estimator B samples a cosine-distributed direction and returns
# $L_e |\cos\theta_x| / p_\sigma = 2 L_e$ if the ray hits the lamp, else 0.  Written
# per metre, B's density is `angle_to_area(p_σ, cos θ_y, r)`, and
# $L_e G / p_A$ with that $p_A$ is again $2 L_e$: the change of measure is exact.

# %%
Le = 3.0
a, b = np.array([-0.4, 1.0]), np.array([0.9, 1.6])          # the lamp, from a to b
n_lamp = np.array([(b - a)[1], -(b - a)[0]]) / math.hypot(*(b - a))
x, nx = np.array([0.0, 0.0]), np.array([0.0, 1.0])
exact = Le * abs(math.sin(math.atan2(b[0], b[1])) - math.sin(math.atan2(a[0], a[1])))
N = 4000
ell = math.hypot(*(b - a))
A = np.array([Le * geometry_term(x, nx, y, n_lamp) * ell
              for y in a + rng.uniform(size=(N, 1)) * (b - a)])
th = np.arcsin(2 * rng.uniform(size=N) - 1)                 # from the normal (0, 1)
hit_lo, hit_hi = sorted((math.atan2(a[0], a[1]), math.atan2(b[0], b[1])))
B = np.where((th > hit_lo) & (th < hit_hi), 2 * Le, 0.0)
for name, est in (("A: points on the lamp (per metre)", A), ("B: directions at x (per radian)", B)):
    print(f"{name:36s} E = {est.mean():.4f} ± {est.std(ddof=1) / math.sqrt(N):.4f}")
print(f"{'exact':36s} E = {exact:.4f}")
# B's hits, written per metre: the estimate is the same number
t = th[(th > hit_lo) & (th < hit_hi)][0]
w = np.array([math.sin(t), math.cos(t)])
e = b - a
dist = ((a - x)[0] * e[1] - (a - x)[1] * e[0]) / (w[0] * e[1] - w[1] * e[0])   # ray meets the lamp
y = x + dist * w
p_A = angle_to_area(math.cos(t) / 2, float(n_lamp @ -w), dist)
print(f"one hit of B: Le·G/p_A = {Le * geometry_term(x, nx, y, n_lamp) / p_A:.6f} = 2 Le = {2 * Le:g}")

# %% [markdown]
# ## Summary
#
# * A pixel is an integral over paths, $\int f_j\, d\ell(x_0)\cdots d\ell(x_k)$, and every
#   algorithm is the estimator $f_j(\bar x)/p(\bar x)$ with its own way of sampling $\bar x$.
# * In the plane $G = V|\cos\theta_x||\cos\theta_y|/\|x-y\|$: one power of distance.
#   $\int G\, d\ell = 2$ over a half-plane, which is why $f_{\text{Lambert}} = \rho/2$.
# * A direction density becomes a density per metre by $|\cos\theta_y|/\|x-y\|$;
#   sampling a direction importance-samples $G$.
#
# Next: lesson 2 samples whole paths — from the camera (path tracing) and from the
# light (light tracing).
