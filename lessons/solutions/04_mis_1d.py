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
# # Lesson 4 — Multiple importance sampling in one dimension
#
# *"We have a complex multimodal integrand f(x) and no single PDF that is
# proportional to the integrand in the entire domain.  But we do have two
# distributions, each a good match under different conditions."*
# [Veach & Guibas 1995]
#
# Before paths, one dimension.  `flatland.integrators.mis1d.Problem` is the course's first MIS
# slide: on $[0, 1]$, $f$ is a broad bump plus a narrow spike; technique $a$ (a
# truncated normal) matches the bump, technique $b$ (a truncated Cauchy) the spike.
# Each alone has **outliers**: a sample of $a$ that lands in the spike divides a large
# $f$ by a tiny $p_a$.  MIS combines them with weights $w_i(x)$ that sum to one,
#
# $$ F = \sum_i \frac{1}{n_i} \sum_{j=1}^{n_i} w_i(X_{ij})\, \frac{f(X_{ij})}{p_i(X_{ij})},
#    \qquad \sum_i w_i(x) = 1 \text{ wherever } f(x) \neq 0, $$
#
# with $n_i$ samples from technique $i$.  Any such weights give an unbiased estimator;
# good weights kill the outliers.

# %%
import numpy as np

from flatland import lessons as lc
from flatland.integrators import mis1d

plt = lc.pyplot()
pr = mis1d.Problem()
I = pr.exact_integral()
print(f"I = ∫ f = {I:.6f}")

# %%
x = np.linspace(0, 1, 2001)
fig, ax = plt.subplots(figsize=(6.4, 3.4))
ax.semilogy(x, pr.f(x), "k", lw=2, label="f (bump + spike)")
ax.semilogy(x, pr.p_a(x), label="p_a: truncated normal (the bump)")
ax.semilogy(x, pr.p_b(x), label="p_b: truncated Cauchy (the spike)")
ax.set_ylim(1e-3, 1e2)
ax.set_xlabel("x")
ax.set_title("The integrand and two sampling techniques")
ax.legend(fontsize=8)
lc.show(fig, "problem")

# %% [markdown]
# ## The heuristics
#
# A sample at $x$ drawn by technique $i$ could have been drawn by any technique $j$
# with $p_j(x) > 0$, and technique $j$ draws $n_j$ samples.  Veach's **balance
# heuristic** is the choice of weights under which a sample's weighted contribution
# $\frac{1}{n_i} w_i(x) f(x)/p_i(x)$ is the same whichever technique drew it: $f(x)$
# divided by the density of all the samples together — as the slide's one-sample
# mixture estimator divides by the mixture density $(p_a + p_b)/2$.  Derive the weights
# from that (they sum to 1, and $w_i = 0$ where $p_i = 0$).
#
# The **power heuristic** sharpens the weights toward the technique with the larger
# $n_j p_j$: it raises each technique's $n_j p_j$ to a power $\beta$ ($\beta = 2$
# usually) and then shares the weight as the balance heuristic does ($\beta = 1$ is the
# balance heuristic).

# %% [markdown]
# ### Exercise 4.1 — `balance_heuristic(i, pdfs, counts)`
#
# `pdfs[j]` is $p_j(x)$ for every technique $j$ (a numpy array of float64; some may be
# 0), `counts[j]` is $n_j$ (a numpy array of integers).  Return the balance heuristic's
# $w_i(x)$.  Where every pdf is 0 no technique can sample $x$: return 0 there (a
# convention, as in flatland's kernels).  The caller passes the same arrays for every
# $i$: do not change them.

# %% tags=["exercise"]
def balance_heuristic(i, pdfs, counts):
    """Technique i's weight under the balance heuristic, with the sample counts."""
    q = counts * pdfs                 # a new array: the caller's pdfs are unchanged
    total = q.sum()                   # n_i p_i / Σ_j n_j p_j: f / (the density of all samples)
    return q[i] / total if total > 0 else 0.0


# %%
lc.check_balance_heuristic(balance_heuristic)

# %% [markdown]
# ### Exercise 4.2 — `power_heuristic(i, pdfs, counts, beta=2.0)`
#
# Return the power heuristic's $w_i(x)$ with the exponent `beta`, under the same rules
# as 4.1.  Path densities are products of many factors: they can be as large as
# $10^{170}$ or as small as $10^{-170}$, and at one and the same $x$ one technique's
# density can be $10^{10}$ and another's $10^{-170}$.  The weights are ordinary numbers
# between 0 and 1 whatever the densities; yours must be too, although
# $(10^{170})^2$ is beyond the largest float64 and $(10^{-170})^2$ below the smallest.

# %% tags=["exercise"]
def power_heuristic(i, pdfs, counts, beta=2.0):
    """Technique i's weight under the power heuristic with exponent beta, with the sample counts."""
    q = counts * pdfs
    top = q.max()
    if not top > 0:
        return 0.0                  # no technique can sample x
    q = q / top                     # the weights are unchanged, the largest term is 1: no overflow
    t = q ** beta
    return t[i] / t.sum()


# %%
lc.check_power_heuristic(power_heuristic)

# %% [markdown]
# ## The weights
#
# With one sample from each technique, your weights should be `mis1d`'s
# (`balance_weights`, `power_weights`).  Giving $b$ four samples for every one of $a$
# moves the balance toward $b$.

# %%
def weights_of(heuristic, xs, counts, **kw):
    """w_a(x) for every x, from your heuristic (technique a is 0, b is 1)."""
    pdfs = np.stack([pr.p_a(xs), pr.p_b(xs)], axis=1)
    return np.array([heuristic(0, p, counts, **kw) if p.any() else 0.0 for p in pdfs])


one_each = np.array([1, 1])
wa_balance = weights_of(balance_heuristic, x, one_each)
wa_power = weights_of(power_heuristic, x, one_each)
print("balance weights equal mis1d.balance_weights:",
      np.allclose(wa_balance, mis1d.balance_weights(pr.p_a(x), pr.p_b(x))[0]))
print("power weights equal mis1d.power_weights:   ",
      np.allclose(wa_power, mis1d.power_weights(pr.p_a(x), pr.p_b(x), 2.0)[0]))

fig, ax = plt.subplots(figsize=(6.4, 3.2))
ax.plot(x, wa_balance, label="w_a, balance, n_a = n_b = 1")
ax.plot(x, wa_power, label="w_a, power β = 2, n_a = n_b = 1")
ax.plot(x, weights_of(balance_heuristic, x, np.array([1, 4])), "--", label="w_a, balance, n_a = 1, n_b = 4")
ax.plot(x, pr.f(x) / pr.f(x).max(), "k:", lw=1, label="f (scaled)")
ax.set_xlabel("x")
ax.set_ylabel("weight of technique a")
ax.legend(fontsize=8)
lc.show(fig, "weights")

# %% [markdown]
# ## Outliers, and how MIS suppresses them
#
# What a sample at $x$ contributes: $f/p_a$ is huge in the spike, where $p_a$ is
# tiny; $f/p_b$ is large over the bump.  The weighted contributions $w_i f / p_i$ are
# bounded everywhere: under the balance heuristic both equal $f / (p_a + p_b)$.

# %%
fig, ax = plt.subplots(figsize=(6.4, 3.4))
ax.semilogy(x, pr.f(x) / pr.p_a(x), label="f / p_a")
ax.semilogy(x, pr.f(x) / pr.p_b(x), label="f / p_b")
ax.semilogy(x, wa_balance * pr.f(x) / pr.p_a(x), "k--", label="w_a f / p_a = w_b f / p_b (balance)")
ax.axhline(I, color="0.5", lw=0.8, ls=":", label="I")
ax.set_xlabel("where the sample lands")
ax.set_ylabel("its contribution")
ax.legend(fontsize=8)
lc.show(fig, "contributions")

# %% [markdown]
# ## Variances
#
# The multi-sample estimator with your weights, $n_a = n_b = 1$, run many times: its
# spread should be `mis1d.exact_variance` (computed by quadrature).  The
# per-estimate variances of the single techniques and of the one-sample (mixture)
# estimator are there for comparison — note the multi-sample estimators use
# $n_a + n_b$ samples (two for $n = (1, 1)$, five for $(4, 1)$ and $(1, 4)$).

# %%
def mis_estimates(heuristic, counts, n_estimates, rng, **kw):
    """n_estimates independent values of F (the multi-sample estimator) with your weights."""
    counts = np.asarray(counts)
    total = np.zeros(n_estimates)
    for i, (sample, p) in enumerate(((pr.sample_a, pr.p_a), (pr.sample_b, pr.p_b))):
        xs = sample(rng, n_estimates * counts[i])
        pdfs = np.stack([pr.p_a(xs), pr.p_b(xs)], axis=1)
        w = np.array([heuristic(i, q, counts, **kw) for q in pdfs])
        total += (w * pr.f(xs) / pdfs[:, i]).reshape(n_estimates, counts[i]).sum(axis=1) / counts[i]
    return total


def exact_mis_variance(heuristic, counts, **kw):
    """Var F = Σ_i (1/n_i) [∫ w_i² f²/p_i − (∫ w_i f)²], by mis1d's quadrature nodes."""
    nodes, wq = pr.nodes()
    pdfs = np.stack([pr.p_a(nodes), pr.p_b(nodes)], axis=1)
    var = 0.0
    for i in range(2):
        w = np.array([heuristic(i, q, counts, **kw) if q.any() else 0.0 for q in pdfs])
        ok = pdfs[:, i] > 0
        second = np.sum((wq * w ** 2 * pr.f(nodes) ** 2)[ok] / pdfs[ok, i])
        first = np.sum(wq * w * pr.f(nodes))
        var += (second - first ** 2) / counts[i]
    return var


rng = np.random.default_rng(4)
n_est = 20_000
print(f"{'estimator':44s} {'mean':>9s} {'Var (runs)':>11s} {'Var (exact)':>11s}")
for name in ("a", "b", "one_sample"):
    y = mis1d.primary_estimates(pr, name, rng, n_est)
    print(f"{name + ' (mis1d)':44s} {y.mean():9.5f} {y.var(ddof=1):11.5f} {mis1d.exact_variance(pr, name):11.5f}")
ignoring_counts = lambda i, p, n: p[i] / p.sum()          # noqa: E731 — a partition of unity too
for label, h, counts, kw, ref in (
        ("balance, n = (1, 1)", balance_heuristic, (1, 1), {}, mis1d.exact_variance(pr, "balance")),
        ("power β = 2, n = (1, 1)", power_heuristic, (1, 1), {"beta": 2.0}, mis1d.exact_variance(pr, "power")),
        ("balance, n = (4, 1)", balance_heuristic, (4, 1), {}, None),
        ("balance ignoring the counts, n = (4, 1)", ignoring_counts, (4, 1), {}, None),
        ("balance, n = (1, 4)", balance_heuristic, (1, 4), {}, None),
        ("balance ignoring the counts, n = (1, 4)", ignoring_counts, (1, 4), {}, None)):
    y = mis_estimates(h, counts, n_est, rng, **kw)
    exact = ref if ref is not None else exact_mis_variance(h, np.array(counts), **kw)
    print(f"{label:44s} {y.mean():9.5f} {y.var(ddof=1):11.5f} {exact:11.5f}")
print(f"Veach's bound for n = (1, 4): Var(balance) ≤ Var(any weights) + (1 − 1/5) I² = … + {0.8 * I * I:.3f}")

# %% [markdown]
# Every estimator is unbiased (its expected value is $I$), but the single techniques'
# variances are three orders of magnitude larger: their outliers are so rare that 20 000
# runs mostly miss them, so those runs' mean falls short of $I$ (by several per cent
# here) and their variance falls short of the exact one — the mean and the variance
# both live in the tail, and a sample without its outliers underestimates both.  One sample from each,
# combined by the balance heuristic, beats the one-sample mixture even per sample
# (`mis1d` proves $\mathrm{Var}(\text{balance}) \le \mathrm{Var}(\text{one-sample})/2$);
# the power heuristic is a little better still here, as Veach predicts when each
# technique is much better than the other wherever it matters.
#
# **Sample counts.**  Weights that ignore the counts are still a partition of unity,
# so still unbiased.  Are the counts worth it?  Veach's theorem 9.2 guarantees that the
# balance heuristic *with* counts is within $(1/\min_i n_i - 1/\sum_i n_i)\, I^2$ of the
# best possible weights — a guarantee, not a promise to be best.  Here the counts help
# when the extra samples go to $a$, and hurt when they go to $b$: four times the weight
# for $b$ is also four times the weight of $b$'s heavy tails over the bump, where $b$ is
# the bad technique.  Flatland's weights use the counts (lesson 5: light tracing takes
# $P$ samples per pixel sample), as the theory does.
#
# ## Summary
#
# * MIS: weighted contributions $w_i f/p_i$ with $\sum_i w_i = 1$; unbiased for any
#   such weights.
# * Balance heuristic: every sample's $f$ divided by the density of everything that was
#   sampled, each technique counted once per sample it takes.  Power heuristic: the
#   same shares raised to $\beta$, sharper; computed so that no density over- or
#   underflows.
# * Next (lesson 5): the techniques are the bidirectional ones, $x$ is a whole path,
#   and $p_i$ is the density with which technique $s$ samples it.
