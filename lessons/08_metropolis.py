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
# # Lesson 8 — Metropolis light transport in primary sample space
#
# *"The Markov chain of path mutations needs to be initialized with some path, and
# this path has to be generated somehow – and we're back to local path sampling."*
#
# Every estimator so far draws **independent** samples: a pixel sample is a vector of
# uniform numbers $u \in [0, 1)^d$ (the *primary sample*), the walks of
# `flatland/kernels/subpath.py` turn it into sub-paths, and the techniques and MIS
# turn those into a contribution $C(u) \ge 0$ whose mean is the image's total,
# $b = \int C(u)\,du$.  Metropolis light transport (Kelemen et al. 2002) keeps the
# walks and changes only where $u$ comes from: a **Markov chain** $u_0, u_1, \dots$
# whose states are distributed as $C(u)/b$, so that bright paths are visited often,
# and a chain that holds a caustic path explores its neighbours.
#
# A step proposes $u'$ from a density $q(u \to u')$ and accepts it with probability
#
# $$ a(u \to u') = \min\!\left(1,\ \frac{C(u')\, q(u' \to u)}{C(u)\, q(u \to u')}\right)
#    \qquad \text{(Metropolis–Hastings)}, $$
#
# which makes the chain satisfy *detailed balance*, $C(u)\,q(u\to u')\,a(u\to u') =
# C(u')\,q(u'\to u)\,a(u'\to u)$, so $C/b$ is left invariant.  The factor
# $q(u'\to u)/q(u\to u')$ is the *Hastings factor*: flatland's own steps — a large
# step (every number fresh) and a small one (each number moved by $\pm\Delta$ on the
# circle) — are symmetric, and it cancels; many useful proposals are not.
#
# The chain gives the *shape* of the image; its scale $b$ comes from a **bootstrap**:
# $N$ independent points, $\hat b = \frac1N \sum_i C(u_i)$ — and the chain's first
# state is one of them, picked in proportion to $C$: local path sampling again.

# %%
import numpy as np

from flatland import lessons as lc
from flatland import load_scene
from flatland.integrators.bpt import render_techniques
from flatland.integrators.mlt import render_mlt

plt = lc.pyplot()

# %% [markdown]
# ### Exercise 8.1 — `acceptance(c_current, c_proposed, q_forward, q_reverse)`
#
# Return the Metropolis–Hastings acceptance probability of a move from $u$ (contribution
# `c_current` $= C(u)$) to $u'$ (`c_proposed` $= C(u')$), where `q_forward` $= q(u\to u')$
# is the density with which $u'$ was proposed and `q_reverse` $= q(u'\to u)$ the density
# of proposing the way back.  The chain can sit in a state of zero contribution (before
# it has found a path): from there, accept every proposal.  Ratios can be as extreme as
# $10^{\pm 600}$.

# %% tags=["exercise"]
def acceptance(c_current, c_proposed, q_forward, q_reverse):
    """The probability of accepting the move u → u', in [0, 1]."""
    # your code here
    raise NotImplementedError("Exercise 8.1: write acceptance — the Metropolis–Hastings probability min(1, C(u′) q(u′→u) / (C(u) q(u→u′))) of accepting the move, 1 from a state of zero contribution")


# %%
lc.check_acceptance(acceptance)

# %% [markdown]
# ## A chain in one dimension, with a proposal that is not symmetric
#
# A target on $[0, 1)$ with a dark gap and a bright spike, and an *independence*
# proposal that ignores the current state and draws $u'$ with density $p(u') = 2u'$
# ($u' = \sqrt{\xi}$): $q(u \to u') = p(u')$, $q(u' \to u) = p(u)$.  With the Hastings
# factor the chain's histogram follows the target; treated as symmetric it follows
# target × proposal.

# %%
def target(u):
    return np.where(u < 0.3, 1.0, np.where(u < 0.45, 0.0, 1.0)) + 6.0 * np.exp(-((u - 0.8) / 0.03) ** 2)


def run_chain(accept, n_steps, rng):
    u = 0.9
    states = np.empty(n_steps)
    for i in range(n_steps):
        v = np.sqrt(rng.uniform())
        if rng.uniform() < accept(float(target(u)), float(target(v)), 2 * v, 2 * u):
            u = v
        states[i] = u
    return states


rng = np.random.default_rng(8)
good = run_chain(acceptance, 60_000, rng)
symmetric = run_chain(lambda c, cp, qf, qr: acceptance(c, cp, 1.0, 1.0), 60_000, rng)
grid = np.linspace(0, 1, 2001)
norm = np.trapezoid(target(grid), grid)
fig, ax = plt.subplots(figsize=(7.5, 3.4))
bins = np.linspace(0, 1, 81)
ax.hist(good, bins, density=True, alpha=0.55, label="with the Hastings factor")
ax.hist(symmetric, bins, density=True, histtype="step", lw=1.4, label="proposal treated as symmetric")
ax.plot(grid, target(grid) / norm, "k", lw=1.2, label="target C(u) / b")
ax.set_xlabel("u")
ax.legend(fontsize=8)
ax.set_title("Metropolis–Hastings with the independence proposal p(u') = 2u'")
lc.show(fig, "chain_1d")
for name, st in (("Hastings", good), ("symmetric", symmetric)):
    print(f"{name:10s}: share of time in the spike (0.7 … 0.9) {np.mean((st > 0.7) & (st < 0.9)):.3f}; "
          f"exact {np.trapezoid(target(grid) * ((grid > 0.7) & (grid < 0.9)), grid) / norm:.3f}")

# %% [markdown]
# ### Exercise 8.2 — `normalization(c_bootstrap)`
#
# The chain's states are distributed as $C(u)/b$; each one deposits $\hat b\, g_j(u) / C(u)$
# into pixel $j$ (where $g_j$ is its contribution to that pixel, $\sum_j g_j = C$).  Write the
# bootstrap estimate $\hat b$ from the contributions `c_bootstrap` (a numpy array) of $N$
# independent uniform points — zeros for the points that found no path.

# %% tags=["exercise"]
def normalization(c_bootstrap):
    """b̂, the bootstrap estimate of ∫ C(u) du."""
    # your code here
    raise NotImplementedError("Exercise 8.2: write normalization — the bootstrap estimate b̂ of ∫ C(u) du from the contributions of N independent points, zeros included")


# %%
lc.check_normalization(normalization)

# %% [markdown]
# ## MLT in flatland: the same chain over the bidirectional estimator
#
# `render_mlt` runs independent chains over the primary samples of the BPT walks
# (`flatland/kernels/mlt.py`: its `acceptance` is your exercise with a symmetric
# proposal, its bootstrap your normalization).  Each chain's image is unbiased (its
# start is resampled from the bootstrap in proportion to $C$); their spread gives the
# standard error.  In the pool under a small lamp ($k = 4$) the caustic on the bottom
# is L S D S E, which only $s = 0$ samples, by hitting the 2 cm lamp by chance.

# %%
pool = load_scene("pool").with_camera(pixels=64)
bpt = render_techniques(pool, 4, spp=2000, seed=8)
mlt = render_mlt(pool, 4, mutations=20_000, chains=16, seed=8)
print(f"pool, k = 4: BPT mean {bpt.image.mean():.4f}; MLT mean {mlt.image.mean():.4f} "
      f"± {mlt.chain_images.mean(axis=1).std(ddof=1) / 4:.4f} (16 chains), acceptance "
      f"{mlt.acceptance:.3f} (large steps {mlt.acceptance_large:.4f}, small {mlt.acceptance_small:.3f})")
fig, ax = plt.subplots(figsize=(8, 3.2))
ax.plot(bpt.image, lw=1, label=f"BPT, 2000 spp, {bpt.seconds:.1f} s")
ax.plot(mlt.image, lw=1, label=f"PSSMLT, 16 × 20 000 mutations, {mlt.seconds:.1f} s")
ax.set_xlabel("pixel")
ax.set_ylabel("radiance, k = 4")
ax.legend(fontsize=8)
lc.show(fig, "pool")

# %% [markdown]
# ## Summary
#
# * MLT samples the primary sample space with a Markov chain whose stationary density
#   is $C(u)/b$; the walks, the techniques and the MIS weights stay what they were.
# * The acceptance is $\min(1, C(u')q(u'\to u) / (C(u)q(u\to u')))$: without the Hastings
#   factor an asymmetric proposal samples target × proposal, without the target ratio
#   the chain samples nothing of $C$.
# * The chain knows the image only up to scale: $\hat b$, the mean of $C$ over
#   independent points (zeros included), and the chain's first path, come from local
#   path sampling — where it finds nothing (a point light and a pinhole seeing a
#   caustic), MLT finds nothing either.
