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
# # Lesson 7 — Vertex merging: the way out for the pool's caustic
#
# *"The vertex connection and merging algorithm reformulates photon mapping in the path
# integral framework, which enables a robust combination of photon mapping and BPT
# using multiple importance sampling."*
#
# Lesson 6 ended in the dark: under a point light and a pinhole, no bidirectional
# technique samples the caustic on the pool's bottom, $L\,S\,D\,S\,E$.  Every
# connection edge touches a delta vertex, and neither end can be hit.  **Vertex
# merging** gives up exactness to get it back: a light sub-path that lands *near* the
# camera sub-path's vertex on the bottom is treated as if it had landed *on* it.
#
# Let the camera sub-path reach $z = x_i$ on a diffuse surface, and let a light
# sub-path $y_0 \dots y_{i-1}$ sample its next vertex $y_i$ with area density
# $p_\to(y_i)$ (per metre of surface).  Merging keeps $y_i$ if it lies within a
# distance $r$ of $z$ **along the surface**, and estimates
#
# $$ \langle I \rangle = \beta^C(z)\; f_s(y_{i-1} \to z \to x_{i+1})\; \beta^L(y_i)\; K(y_i - z), $$
#
# with $\beta^L(y_i) = \beta^L_{i-1} f_s\, G(y_{i-1} \leftrightarrow y_i) / p_\to(y_i)$
# the light sub-path's throughput (its flux) on arrival, $\beta^C$ the camera
# sub-path's and $K$ a kernel that is zero beyond $r$.  Average over $y_i$:
#
# $$ E\langle I \rangle = \int K(y - z)\, \beta^L_{i-1} f_s\, G(y_{i-1} \leftrightarrow y)\, f_s\, \beta^C
#    \, d\ell(y) \;\longrightarrow\; \Big[\int K\, d\ell\Big] \cdot
#    \beta^L_{i-1} f_s\, G(y_{i-1} \leftrightarrow z)\, f_s\, \beta^C \qquad (r \to 0), $$
#
# which is the connection $y_{i-1} \leftrightarrow z$ that could not be made, *if* the
# kernel integrates to 1 over the surface.  The uniform kernel is a constant on the
# part of the surface within $r$ of $z$.  In 3D that part is a disc.  In flatland a
# surface is a curve: what is it here, and what is its measure?
#
# An **iteration** traces $N_L$ light sub-paths, and every camera vertex of the
# iteration merges with the vertices of all of them: each light sub-path had its chance
# to land near $z$, and the estimate is their average.

# %%
import math

import numpy as np

from flatland import compile_scene, load_scene
from flatland import lessons as lc
from flatland.reference.mis import PathPdfs
from flatland.technique import Technique

plt = lc.pyplot()

# %% [markdown]
# ### Exercise 7.1 — `merge_estimate(z, n_z, w_z, albedo, specular, beta_camera, ys, w_ys, betas, radius, n_light)`
#
# The camera sub-path has reached `z` (unit normal `n_z`; `w_z` is the unit direction
# from `z` back toward the previous camera vertex) with throughput
# $\beta^C$ = `beta_camera`.  The surface at `z` is Lambertian with albedo `albedo`,
# or, if `specular` is True, a mirror or glass.  `ys` [M, 2] are the light vertices of
# the iteration's `n_light` $= N_L$ light sub-paths that lie on `z`'s segment (a
# straight line, so the distance along the surface is $\|y - z\|$), `w_ys` [M, 2] the
# unit directions from each back toward *its* previous light vertex, `betas` [M] their
# throughputs $\beta^L$.  Return the merging estimate with the uniform kernel of radius
# `radius` $= r$, normalised as above.
#
# The conventions (`docs/conventions.md`): a Lambertian surface scatters from both sides,
# $f_s = \rho/2$ when the two directions are on the same side, 0 across.  At a specular
# `z`, ask what a delta BSDF can do with a light vertex that arrived beside `z`.  There may be
# no light vertex at all (M = 0).  The lesson passes the same light vertices to every
# pixel: do not change the arrays.

# %% tags=["exercise"]
def merge_estimate(z, n_z, w_z, albedo, specular, beta_camera, ys, w_ys, betas, radius, n_light):
    """The merging estimate at z from the light vertices ys, with a uniform kernel of radius r."""
    # your code here
    raise NotImplementedError("Exercise 7.1: write merge_estimate — the merging estimate at z from the light vertices within the radius along the surface, a uniform kernel normalised over the surface and over the iteration's N_L light sub-paths")


# %%
lc.check_merge_estimate(merge_estimate)

# %% [markdown]
# ## 1. A known flux on a segment
#
# A point light of intensity $I$ at height $h$ above a floor ($y = 0$, $-1 \le x \le 1$,
# albedo $\rho$).  In the plane the irradiance falls off with one power of the distance
# (`docs/conventions.md`): at the floor point $x$, with $\cos\theta = h / d$ and
# $d = \sqrt{h^2 + x^2}$,
#
# $$ E(x) = \frac{I \cos\theta}{d} = \frac{I h}{h^2 + x^2}, \qquad
#    L_o(x) = \frac{\rho}{2} E(x). $$
#
# The light sub-paths are one edge long: a direction uniform in angle
# ($p_\sigma = 1/2\pi$), so each carries $\beta^L = I / p_\sigma = 2\pi I$, and lands on
# the floor or misses it.  A camera looking at $z$ directly has $\beta^C = 1$
# (`docs/conventions.md`, "Importance").  Your `merge_estimate` then estimates
# $L_o(z)$.

# %%
I, h, rho = 1.0, 0.5, 0.6
light = np.array([0.0, h])
n_floor = np.array([0.0, 1.0])
w_camera = np.array([0.0, 1.0])                 # the camera looks down at the floor


def trace_photons(rng, n_light):
    """The floor vertices of n_light light sub-paths from the point light: positions,
    directions back toward the light, throughputs 2πI."""
    theta = rng.uniform(0, 2 * math.pi, n_light)
    down = np.sin(theta) < 0
    x = h * np.cos(theta[down]) / -np.sin(theta[down])
    keep = np.abs(x) <= 1.0
    ys = np.stack([x[keep], np.zeros(keep.sum())], axis=1)
    w = light - ys
    w /= np.hypot(w[:, 0], w[:, 1])[:, None]
    return ys, w, np.full(len(ys), 2 * math.pi * I)


def L_exact(x):
    return rho / 2 * I * h / (h * h + x * x)


def merged(x, photons, radius, n_light):
    ys, w, b = photons
    return merge_estimate(np.array([x, 0.0]), n_floor, w_camera, rho, False, 1.0, ys, w, b, radius, n_light)


rng = np.random.default_rng(7)
n_light = 2000
photons = trace_photons(rng, n_light)
xs = np.linspace(-1, 1, 401)
fig, ax = plt.subplots(figsize=(7, 3.6))
for radius in (0.01, 0.05, 0.3):
    ax.plot(xs, [merged(x, photons, radius, n_light) for x in xs], lw=0.9, label=f"merged, r = {radius:g}")
ax.plot(xs, L_exact(xs), "k", lw=1.6, label="exact (ρ/2) E(x)")
ax.set_xlabel("x on the floor")
ax.set_ylabel("L_o")
ax.set_title(f"Density estimation of a point light's irradiance, N_L = {n_light}")
ax.legend(fontsize=8)
lc.show(fig, "floor")
print(f"{len(photons[0])} of the {n_light} light sub-paths landed on the floor")

# %% [markdown]
# A small radius gives a noisy estimate, a large one a smooth estimate that is too low
# at the peak and too high in the tails: the kernel spreads the light over $2r$.  Near
# the ends of the floor the interval $|y - z| < r$ reaches past the segment, where no
# light vertex can be, and the estimate drops toward half the right value: a kernel
# that meets a corner or the end of a surface needs care (flatland's merging says what
# it does there: it merges only light vertices on `z`'s own segment and clips the
# interval to the segment, dividing by the clipped length — `docs/vertex_merging.md`).
#
# **Bias and variance, exactly.**  At $z = (x, 0)$ a light vertex lands within $r$ with
# probability $q = \Phi_r / (2\pi I)$, where $\Phi_r = \int_{x-r}^{x+r} E = I\,[\arctan\frac{x+r}{h} - \arctan\frac{x-r}{h}]$
# is the flux the interval receives.  Each light sub-path adds $X = \beta^L \frac{\rho}{2} / (2r)$
# with probability $q$, else 0, and the estimate is the mean of $N_L$ of them:
#
# $$ E\langle L \rangle = \frac{\rho}{2}\frac{\Phi_r}{2r}, \qquad
#    \mathrm{Var}\langle L \rangle = \frac{1}{N_L}\Big[\Big(\frac{\rho}{2}\Big)^2 \frac{2\pi I\, \Phi_r}{(2r)^2}
#    - E\langle L\rangle^2\Big]. $$
#
# For small $r$: bias $\approx \frac{\rho}{2} E''(x)\, r^2 / 6$ (the kernel averages a
# curved $E$) and variance $\approx (\rho/2)^2\, 2\pi I\, E(x) / (2r N_L)$.  Bias falls
# like $r^2$, variance grows like $1/r$: the radius is the speed-for-accuracy knob.
# Measure both with your estimator, at $x = 0$, over 1000 independent iterations.

# %%
def expected(x, radius):
    flux = I * (math.atan((x + radius) / h) - math.atan((x - radius) / h))
    mean = rho / 2 * flux / (2 * radius)
    var = ((rho / 2) ** 2 * 2 * math.pi * I * flux / (2 * radius) ** 2 - mean ** 2) / n_light_bv
    return mean, var


n_light_bv, n_iter = 1000, 1000
radii = np.geomspace(0.004, 0.5, 16)
rng = np.random.default_rng(8)
runs = np.array([[merged(0.0, ph, r, n_light_bv) for r in radii]
                 for ph in (trace_photons(rng, n_light_bv) for _ in range(n_iter))])
bias = runs.mean(axis=0) - L_exact(0.0)
bias_err = runs.std(axis=0, ddof=1) / math.sqrt(n_iter)
var = runs.var(axis=0, ddof=1)
exact = np.array([expected(0.0, r) for r in radii])
bias_exact, var_exact = exact[:, 0] - L_exact(0.0), exact[:, 1]
rmse_exact = np.sqrt(bias_exact ** 2 + var_exact)
best = radii[np.argmin(rmse_exact)]
for r, b, be, e, v, ve in zip(radii, bias, bias_err, bias_exact, var, var_exact):
    print(f"r = {r:6.4f}: bias {b:+.4f} ± {be:.4f} (exact {e:+.4f}), variance {v:.3e} (exact {ve:.3e})")

fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
axes[0].errorbar(radii, bias, 2 * bias_err, fmt="o", ms=3, label="measured (±2σ)")
axes[0].plot(radii, bias_exact, "k", lw=1, label="exact")
axes[0].plot(radii, -rho / 2 * 2 * I / h ** 3 * radii ** 2 / 6, "k:", lw=1, label="(ρ/2) E''(0) r²/6")
axes[0].axhline(0, color="0.6", lw=0.6)
axes[0].set_xscale("log")
axes[0].set_ylim(1.3 * bias_exact.min(), 0.05)
axes[0].set_title("bias ∝ r²")
axes[1].loglog(radii, var, "o", ms=3, label="measured")
axes[1].loglog(radii, var_exact, "k", lw=1, label="exact")
axes[1].loglog(radii, (rho / 2) ** 2 * 2 * math.pi * I * (I / h) / (2 * radii * n_light_bv), "k:", lw=1,
               label="(ρ/2)² 2πI E(0) / (2r N_L)")
axes[1].set_title("variance ∝ 1/r")
axes[2].loglog(radii, np.sqrt(bias ** 2 + var), "o", ms=3, label="measured")
axes[2].loglog(radii, rmse_exact, "k", lw=1, label="exact")
axes[2].axvline(best, color="0.5", ls=":", label=f"best r ≈ {best:.3f}")
axes[2].set_title("RMSE: the trade-off")
for ax in axes:
    ax.set_xlabel("radius r")
    ax.legend(fontsize=7)
fig.suptitle(f"Merging at x = 0, one iteration of N_L = {n_light_bv} light sub-paths "
             f"({n_iter} independent iterations)", fontsize=10)
fig.tight_layout(rect=(0, 0, 1, 0.94))
lc.show(fig, "bias_variance")

# %% [markdown]
# With more light sub-paths the variance term shrinks and the best radius with it:
# minimising $b^2 r^4 + c/(r N_L)$ gives $r_\text{best} \propto N_L^{-1/5}$ and an error
# that falls like $N_L^{-2/5}$ — slower than Monte Carlo's $N^{-1/2}$: merging is
# biased, only *consistent* if $r$ shrinks.
#
# **Progressive radius reduction.**  Run iterations $1, 2, \dots$ and average their
# estimates, shrinking the radius from one to the next so that the variance still
# falls and the bias vanishes.  Knaus and Zwicker let each iteration's variance grow by
# $(i+1)/(i+\alpha)$; a single iteration's variance is inversely proportional to the
# kernel's measure — an area $\propto r^2$ in 3D, whence their
# $r_{i+1}^2 = r_i^2 (i+\alpha)/(i+1)$.  In the plane the measure is the length $2r$:
#
# $$ r_{i+1} = r_i\, \frac{i + \alpha}{i + 1}, \qquad r_i \propto i^{\alpha - 1}. $$
#
# The average of $n$ iterations then has variance $\propto n^{-\alpha}$ and bias
# $\propto r_n^2 \propto n^{2(\alpha-1)}$; its squared error
# $\propto n^{-\alpha} + n^{4(\alpha - 1)}$ is smallest for $\alpha = 4/5$ (in 3D, where
# the bias goes as $r^2 \propto n^{\alpha-1}$, the same argument gives Knaus and
# Zwicker's 2/3): RMSE $\propto n^{-2/5}$.

# %%
def progressive(rng, n_iter, r1, alpha, n_light):
    """The running average of n_iter iterations at x = 0, the radius shrinking by the 2D rule
    (alpha = 1: a fixed radius)."""
    radius, total, out = r1, 0.0, []
    for i in range(1, n_iter + 1):
        total += merged(0.0, trace_photons(rng, n_light), radius, n_light)
        out.append(total / i)
        radius *= (i + alpha) / (i + 1)
    return np.array(out)


n_runs, n_iters, n_light_pr = 32, 1024, 200
settings = [("fixed r = 0.25", 0.25, 1.0), ("fixed r = 0.03", 0.03, 1.0),
            ("progressive, r₁ = 0.25, α = 4/5", 0.25, 0.8), ("progressive, r₁ = 0.25, α = 2/3", 0.25, 2 / 3)]
rng = np.random.default_rng(9)
it = np.arange(1, n_iters + 1)
fig, ax = plt.subplots(figsize=(6.6, 4))
for label, r1, alpha in settings:
    err = np.array([progressive(rng, n_iters, r1, alpha, n_light_pr) for _ in range(n_runs)]) - L_exact(0.0)
    rmse = np.sqrt((err ** 2).mean(axis=0))
    ax.loglog(it, rmse, lw=1.2, label=label)
    print(f"{label:34s}: RMSE after 16 iterations {rmse[15]:.4f}, after {n_iters}: {rmse[-1]:.4f}")
    if alpha == 0.8:
        ax.loglog(it[8:], rmse[8] * (it[8:] / it[8]) ** -0.4, "k:", lw=1, label="∝ n^(−2/5)")
ax.set_xlabel("iterations n (equal time per iteration)")
ax.set_ylabel(f"RMSE at x = 0 ({n_runs} runs)")
ax.set_title(f"Fixed against progressive radius, N_L = {n_light_pr} per iteration")
ax.legend(fontsize=7)
lc.show(fig, "progressive")

# %% [markdown]
# A fixed radius converges — to the wrong answer: its error stops at the bias.  The
# progressive radius keeps falling, about like $n^{-2/5}$.  A fixed small radius is
# noisy at first and still variance-limited after 1024 iterations; wait long enough and
# it too flattens out, at its own, smaller, bias.  Which fixed radius is best depends on
# how long you will wait — the progressive one does not ask.
#
# ## 2. The merging technique's density
#
# To combine merging with the connections by MIS, merging must be a *technique*: a way of
# sampling a path $\bar x = x_0 \dots x_k$, with a density.  Merging at $x_i$
# ($1 \le i \le k-1$): the light sub-path samples $x_0 \dots x_{i-1}$, the camera
# sub-path samples $x_k \dots x_i$ — together, exactly what connection $s = i$ samples —
# and then the light sub-path's next vertex must land within $r$ of $x_i$ along the
# surface, which for a small $r$ has probability (the interval's length) $\times$
# (the density $p_\to(x_i)$ with which the light walk samples points there).

# %% [markdown]
# ### Exercise 7.2 — `merging_pdf(i, p_fwd, p_rev, delta, radius)`
#
# `p_fwd[j]` $= p_\to(x_j)$ and `p_rev[j]` $= p_\leftarrow(x_j)$ for $j = 0 \dots k$
# (lesson 5), `delta[j]` True where $x_j$ is specular.  Return the density with which
# merging at $x_i$ with radius $r$ samples the path, for one light sub-path and one
# camera sub-path (no $N_L$ here).  A specular $x_i$ cannot be merged at (exercise 7.1):
# its density is 0.  Leave the arrays unchanged.

# %% tags=["exercise"]
def merging_pdf(i, p_fwd, p_rev, delta, radius):
    """The density with which merging at x_i samples the path (radius r; one light, one camera sub-path)."""
    # your code here
    raise NotImplementedError("Exercise 7.2: write merging_pdf — the density with which merging at x_i samples the path (radius r, one light and one camera sub-path; 0 at a specular x_i)")


# %%
lc.check_merging_pdf(merging_pdf)

# %% [markdown]
# Merging at $x_i$ relative to connection $s = i$ is the chance $2r\, p_\to(x_i)$ that a
# light vertex lands near $x_i$.  Check it on the floor of section 1: a path
# light → floor point $x_1$ → camera $x_2$, merged at $x_1$.  From the point light,
# $p_\to(x_1) = p_\sigma \cos\theta / d = \frac{1}{2\pi} \frac{h}{h^2 + x^2}$; the
# camera's densities ($p_\leftarrow$) are the same for both techniques and cancel.  The
# exact chance is $\int p_\to$ over the interval, which $2r\,p_\to(x_1)$ approximates for
# a small $r$ — the same small-$r$ limit as the kernel's bias.

# %%
rng = np.random.default_rng(10)
n_traced = 2_000_000
ys, _, _ = trace_photons(rng, n_traced)
print(f"{'x':>5s} {'r':>6s} {'fraction landed within r':>27s} {'exact ∫ p→':>11s} {'merging_pdf / p_(s=1)':>22s}")
for x, radius in ((0.0, 0.01), (0.0, 0.05), (0.6, 0.02)):
    d = math.hypot(x, h)
    p_fwd = np.array([1.0, (1 / (2 * math.pi)) * (h / d) / d, 0.0])     # light position, x_1, pinhole
    p_rev = np.array([0.0, 1.7, 1.0])                                     # any camera densities
    connection = p_fwd[0] * p_rev[1] * p_rev[2]                           # p_(s=1)
    ratio = merging_pdf(1, p_fwd, p_rev, np.zeros(3, bool), radius) / connection
    hits = np.sum(np.abs(ys[:, 0] - x) < radius)                         # of all the light sub-paths
    exact_fraction = (math.atan((x + radius) / h) - math.atan((x - radius) / h)) / (2 * math.pi)
    print(f"{x:5.2f} {radius:6.3f} {hits / n_traced:18.5f} ± {math.sqrt(hits) / n_traced:.5f} "
          f"{exact_fraction:11.5f} {ratio:22.5f}")

# %% [markdown]
# ## 3. VCM: connections and merging under one MIS
#
# Every merging technique is now a technique like the connections, with a density and a
# sample count: one camera sub-path meets all $N_L$ light sub-paths of the iteration,
# so merging at $x_i$ takes $N_L$ samples where a connection ($t \ge 2$) takes one.  In
# the balance heuristic merging enters with
#
# $$ n_{M,i}\, p_{M,i} = N_L \cdot p_{M,i}, $$
#
# and relative to connection $s = i$ that is $\eta\, p_\to(x_i)$ with $\eta = 2r \cdot N_L$
# (SmallVCM's `mMisVmWeightFactor` $= \pi r^2 N_L$ is the 3D $\eta$).  The connections
# keep lesson 5's counts: $P$ for light tracing ($t \le 1$), 1 otherwise.  (flatland's VCM
# traces one light sub-path per pixel in an iteration, $N_L = P$, so light tracing's
# $P$ is $N_L$ too; the exercise takes the two as separate inputs.)

# %% [markdown]
# ### Exercise 7.3 — `vcm_weight(kind, index, p_fwd, p_rev, delta, can_sample, counts, radius, n_light)`
#
# Return the balance-heuristic weight of one technique for a path $x_0 \dots x_k$ it
# sampled: `kind` is `"connect"` (`index` $= s$) or `"merge"` (`index` $= i$, the merged
# vertex).  The competitors are every connection $s'$ with `can_sample[s']` (taking
# `counts[s']` samples, as in lesson 5) and every merging at a non-specular $x_{i'}$,
# $1 \le i' \le k-1$ (taking `n_light` $= N_L$ samples, radius $r$).
#
# The check also gives you each path in units $10^{120}$ times smaller and larger:
# every density times $c$, the radius divided by $c$ — the weights do not change, but
# products of $k+1$ densities overflow.  Lesson 5's ratios, built outward one vertex at
# a time, never overflow; build them from connection $s$ = `index` (for a merge at $x_i$,
# connection $s = i$): all of its densities are positive, whether or not it can sample
# the path — in the pool, none can.  Leave the arrays unchanged.

# %% tags=["exercise"]
def vcm_weight(kind, index, p_fwd, p_rev, delta, can_sample, counts, radius, n_light):
    """The balance-heuristic weight of a connection or a merging technique under VCM."""
    # your code here
    raise NotImplementedError("Exercise 7.3: write vcm_weight — the balance-heuristic weight of a connection or a merging technique among all of them, merging taking N_L samples")


# %%
lc.check_vcm_weight(vcm_weight)

# %% [markdown]
# ## 4. "Low MIS weight: singularity cancelled", with merging
#
# Lesson 5's paths in the furnace: $x_0$ on the floor, $x_1$ on the ceiling and $x_2$ on
# the right wall, both a distance $d$ from the corner, $x_3$ the pinhole.  Connection
# $s = 2$ joins $x_1$ to $x_2$, and its weight fell like the edge length.  Now the two
# merging techniques compete too, at $x_1$ and at $x_2$, with $N_L = P$ light sub-paths
# per iteration (one per pixel, as flatland counts light tracing).

# %%
furnace = load_scene("furnace").with_camera(pixels=32)
sdf = compile_scene(furnace)
P, k = sdf.cam_pixels, 3
floor_seg, right_seg, ceiling_seg = 0, 1, 2
lamp = int(sdf.seg_light[floor_seg])
counts = np.array([Technique(k, q).sample_count(P) for q in range(k + 2)])   # n_s: P if t ≤ 1
n_light_furnace = Technique.merge(k, 1).sample_count(P)                        # N_L = P


def furnace_path(d):
    pos = np.array([[0.0, -1.0], [1.0 - d, 1.0], [1.0, 1.0 - d], furnace.camera.position])
    return PathPdfs(sdf, pos, np.array([floor_seg, ceiling_seg, right_seg, -1]), lamp)


def all_weights(path, radius, n_light):
    """[connections s = 0 … k+1, merging at x_1 … x_{k−1}]: your weights of one path."""
    can = np.array([path.can_sample(q) for q in range(k + 2)])
    args = (path.fwd, path.rev, path.delta, can, counts, radius, n_light)
    conn = [vcm_weight("connect", q, *args) if can[q] else 0.0 for q in range(k + 2)]
    return np.array(conn + [vcm_weight("merge", i, *args) for i in range(1, k)])


edges = np.geomspace(0.6, 1e-4, 40)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
labels = [Technique(k, q).label for q in range(k + 2)] + [Technique.merge(k, i).label for i in range(1, k)]
for ax, radius in zip(axes, (0.002, 0.05)):
    w = np.array([all_weights(furnace_path(d), radius, n_light_furnace) for d in edges])
    for j, label in enumerate(labels):
        if w[:, j].any():
            ax.loglog(edges * math.sqrt(2), w[:, j], ls="--" if "merge" in label else "-", label=label)
    ax.set_xlabel("connection length ‖x₁ − x₂‖")
    ax.set_title(f"VCM weights, r = {radius:g}, N_L = P = {n_light_furnace}")
    sums = w.sum(axis=1)
    print(f"r = {radius}: weights sum to 1 within {np.abs(sums - 1).max():.1e}; at the shortest edge "
          + ", ".join(f"{lab} {v:.3f}" for lab, v in zip(labels, w[-1]) if v > 0))
axes[0].set_ylabel("your vcm_weight")
axes[0].set_ylim(1e-5, 1.5)
axes[1].legend(fontsize=7, loc="lower left")
lc.show(fig, "vcm_weights")

# %% [markdown]
# The connection's weight still falls like the edge; merging's does not move at all.
# Write merging at $x_2$ relative to connection $s = 3$ instead of $s = 2$:
# $\eta\, p_\to(x_2)\, p_{s=2} = \eta\, p_\leftarrow(x_2)\, p_{s=3}$.  Its light sub-path
# shot $x_2$ from $x_1$ along the short edge (importance-sampling its $G$, as $s = 3$
# does), and the camera sub-path reached $x_2$ from the pinhole: no connection, so no
# singularity.  It takes a constant share, and how large a share is set by
# $\eta = 2r N_L$: how much MIS trusts merging, which for a larger $r$ is less noisy
# and more biased.  In the furnace, where the connections are good, merging takes
# little — unless the radius is large.
#
# **The pool.**  Under a point light and a pinhole, $L\,S\,D\,S\,E$ has no connection
# that can sample it (lesson 6: every `can_sample` is False) and one non-specular inner
# vertex, the bottom $x_2$.  Whatever the densities and the radius, merging there
# carries the whole path:

# %%
pool_delta = np.array([False, True, False, True, False])          # L S D S E
can = np.array([Technique(4, q).can_sample(pool_delta, True, True) for q in range(6)])   # point light, pinhole
print("connections that can sample it:", [Technique(4, q).label for q in range(6) if can[q]] or "none",
      "— merging:", [t.label for t in (Technique.merge(4, i) for i in (1, 2, 3))
                     if t.can_sample(pool_delta, True, True)])
P_pool = 128
counts_pool = np.array([Technique(4, q).sample_count(P_pool) for q in range(6)])
rng = np.random.default_rng(11)
for radius in (0.001, 0.1):
    pf, pr = np.exp(rng.normal(0, 2, 5)), np.exp(rng.normal(0, 2, 5))     # any densities
    w_merge = vcm_weight("merge", 2, pf, pr, pool_delta, can, counts_pool, radius,
                         Technique.merge(4, 2).sample_count(P_pool))
    print(f"L S D S E, point light, pinhole, r = {radius}: weight of merging at the bottom = {w_merge}")

# %% [markdown]
# ## 5. The pool's caustic, merged
#
# Back to lesson 6's pool, with its lamp replaced by a point light: every technique of
# BPT is exactly zero on the caustic pixels.  Merge instead, with your `merge_estimate`,
# at the bottom vertex $x_2$: flatland's own sub-path samplers
# (`flatland.kernels.subpath`) trace $N_L$ light sub-paths per iteration from the
# point light ($y_0$) through the water ($y_1$, a delta vertex) to the bottom ($y_2$),
# and one camera sub-path per pixel sample through the water ($z_1$) to the bottom
# ($z_2$); a camera vertex on the bottom merges with the light vertices on the bottom.
# The light sub-paths that went elsewhere (up into the sky, onto the ground) are still
# counted in $N_L$.
#
# **An independent reference.**  A round lamp of radius $a$ and radiance $L_e$ has the
# intensity $2a\,L_e$ in every direction — the width it shows — exactly like a point
# light of intensity $I = 2a L_e$, and its caustic tends to the point light's as
# $a \to 0$.  With a lamp of finite size the technique $s = 0$ samples the caustic
# (lesson 6), so `render_techniques` gives the reference (a 32-gon stands in for the
# circle: its mean width is its perimeter over $\pi$).

# %%
from dataclasses import replace

from flatland import Material, PointLight, Shape, render_techniques
from flatland.figures.sds import caustic_pixels
from flatland.kernels.rng import seed_stream
from flatland.kernels.subpath import (F_BETA, F_NX, F_NY, F_PX, F_PY, F_WX, F_WY, I_DELTA, I_SEG, NL,
                                      camera_subpath, light_subpath, new_subpath)

pool = load_scene("pool").with_camera(pixels=64)
centre = next(sh for sh in pool.shapes if sh.name == "lamp").points.mean(axis=0)
others = [sh for sh in pool.shapes if sh.name != "lamp"]
Le, a, sides = 50.0, 0.01, 32
phi = 2 * math.pi * np.arange(sides) / sides
bulb = Shape(centre + a * np.stack([np.cos(phi), np.sin(phi)], axis=1), ("bulb",), closed=True, name="bulb")
I_pool = Le * sides * 2 * a * math.sin(math.pi / sides) / math.pi        # Le × mean width
round_lamp = replace(pool, shapes=others + [bulb], name="round lamp",
                     materials={**pool.materials, "bulb": Material("bulb", "diffuse", albedo=0.0, emission=Le,
                                                                  emission_side="front")})
point = replace(pool, shapes=others, lights=[PointLight(tuple(centre), intensity=I_pool)], name="point light")
caustic = caustic_pixels(pool)["caustic"]
reference = render_techniques(round_lamp, 4, spp=4096, seed=12)
print(f"round lamp, a = {a}: intensity {I_pool:.4f} W/rad; techniques that can sample the caustic: "
      f"{[int(s) for s in reference.s if reference.can_sample[s] and reference.unweighted[s][caustic].any()]}")

sd = compile_scene(point)
bottom = next(i for i in range(len(sd.seg_len)) if sd.seg_a[i, 1] == sd.seg_b[i, 1] == -0.8)
tiles = pool.materials["tiles"].albedo
vf, vi = new_subpath(3)
lf, li = np.zeros((3, NL)), np.zeros(3, dtype=np.int64)
stream = np.zeros(1, dtype=np.uint64)


def bottom_vertex(n_vertices):
    """(position, normal, direction back, throughput) of vertex 2 if the sub-path went through the
    water (vertex 1, a delta) onto the bottom, else None."""
    if n_vertices == 3 and vi[1, I_DELTA] and vi[2, I_SEG] == bottom:
        return (vf[2, [F_PX, F_PY]].copy(), vf[2, [F_NX, F_NY]].copy(), vf[2, [F_WX, F_WY]].copy(),
                float(vf[2, F_BETA]))
    return None


n_light, n_iter, spp, P = 20_000, 8, 4, pool.camera.pixels
radii_pool = (0.003, 0.01, 0.03)
images = {r: np.zeros((n_iter, P)) for r in radii_pool}
for it in range(n_iter):
    found = []
    for p in range(n_light):
        seed_stream(stream, 13, it, p)
        v = bottom_vertex(light_subpath(sd, stream, 3, vf, vi, lf, li))
        if v is not None:
            found.append(v)
    ys = np.array([v[0] for v in found]).reshape(-1, 2)
    w_ys = np.array([v[2] for v in found]).reshape(-1, 2)
    betas = np.array([v[3] for v in found])
    for j in range(P):
        for i in range(spp):
            seed_stream(stream, 13, it, (1 << 40) | (j << 20) | i)
            v = bottom_vertex(camera_subpath(sd, j, stream, 3, vf, vi, lf, li))
            if v is None:
                continue
            z, n_z, w_z, beta_c = v
            for r in radii_pool:
                images[r][it, j] += merge_estimate(z, n_z, w_z, tiles, False, beta_c, ys, w_ys, betas,
                                                   r, n_light) / spp
print(f"{len(ys)} of the {n_light} light sub-paths of the last iteration reached the bottom through the water")

px = np.arange(P)
ref_mean = reference.image[caustic].mean()
ref_err = math.sqrt((reference.image_stderr[caustic] ** 2).sum()) / caustic.sum()
print(f"caustic pixels' mean: round lamp (s = 0, 4096 spp) {ref_mean:.4f} ± {ref_err:.4f}")
fig, ax = plt.subplots(figsize=(10, 3.8))
ax.fill_between(px, 0, 1.05 * reference.image.max(), where=caustic, color="tab:cyan", alpha=0.15,
                step="mid", lw=0, label="caustic pixels (L S D S E only)")
ax.fill_between(px, reference.image - 2 * reference.image_stderr, reference.image + 2 * reference.image_stderr,
                color="k", alpha=0.2, step="mid", lw=0)
ax.step(px, reference.image, "k", where="mid", lw=1.2, label=f"round lamp a = {a}, s = 0 (±2σ)")
for r in radii_pool:
    img = images[r]
    mean, err = img.mean(axis=0), img.std(axis=0, ddof=1) / math.sqrt(n_iter)
    m, e = mean[caustic].mean(), math.sqrt((err[caustic] ** 2).sum()) / caustic.sum()
    print(f"point light, merged at the bottom, r = {r:5.3f}: {m:.4f} ± {e:.4f} "
          f"({(m - ref_mean) / math.hypot(e, ref_err):+.1f}σ from the round lamp)")
    ax.step(px, mean, where="mid", lw=1, label=f"point light, merged, r = {r:g}")
ax.set_xlabel("pixel")
ax.set_ylabel("radiance, length 4")
ax.set_title("The pool under a point light: BPT gives 0 on the caustic, merging gives it back")
ax.legend(fontsize=7, loc="upper right")
lc.show(fig, "pool_caustic")

# %% [markdown]
# The caustic is back.  With the small radii the merged caustic agrees with the round
# lamp within the errors; the largest radius blurs the bright lines over $2r = 0.06$ of
# the bottom, and the mean of the caustic pixels drops (the light spread out of them is
# not all spread back in).  Outside the caustic pixels the round lamp's image holds other
# length-4 paths as well (on the left, the ground: lit by the lamp directly, seen without
# water), which merging at the bottom does not estimate; under VCM the connections
# would.  And on the caustic this merging technique carries the path alone, with weight
# 1 (section 4).
#
# ## Summary
#
# * Merging in the plane: light vertices within $r$ of $z$ **along the surface** — an
#   interval of length $2r$, not a disc of area $\pi r^2$ — averaged over the $N_L$
#   light sub-paths of the iteration: $\frac{1}{2r\,N_L} \sum \beta^C f_s\, \beta^L$,
#   at non-specular vertices only, with no extra cosine (it is in the density of the
#   light vertices).
# * It is biased: bias $\propto r^2$, variance $\propto 1/(r N_L)$.  A fixed radius
#   converges to its bias; the 2D progressive rule $r_{i+1} = r_i (i+\alpha)/(i+1)$
#   ($\alpha = 4/5$) makes it consistent.
# * As a technique, merging at $x_i$ has density $2r\, p_\to(x_i)\, p_{s=i}$ and sample
#   count $N_L$: relative to connection $s = i$ it weighs $\eta\, p_\to(x_i)$ with
#   $\eta = 2r N_L$.  Under VCM it takes weight from the connections where they are
#   weak, and all of it where none can sample the path: the pool's caustic.
# * Under a point light and a pinhole the pool's caustic, zero for every connection, comes
#   back by merging at the bottom, and agrees with an independent reference (a round lamp
#   of the same intensity, $I = 2aL_e$) within its errors at small radii.
