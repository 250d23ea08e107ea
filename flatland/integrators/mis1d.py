"""Multiple importance sampling in one dimension: the course's first MIS slide.

The integrand f on [0, 1] has two features that no single pdf matches:

    f(x) = A exp(−(x − μ₁)² / 2σ₁²)   a broad bump
         + B exp(−(x − μ₂)² / 2σ₂²)   a narrow spike

and two sampling techniques, each good at one of them:

* p_a, a normal N(μ₁, s_a²) truncated to [0, 1]: a good match for the bump, but its
  Gaussian tails are thin where the spike is.  A sample that lands in the spike
  divides a large f by a tiny p_a: a rare, huge *outlier*.
* p_b, a Cauchy (Lorentzian) density of half-width γ centred on the spike, truncated to
  [0, 1]: a good match for the spike, with heavy but low tails over the bump.

The estimators of I = ∫ f (Y is one primary estimate; all are unbiased):

* ``a``, ``b``: one sample from one technique, Y = f(X)/p(X).
* ``one_sample``: pick a or b with probability 1/2, then sample it; the estimator is
  Y = f(X) / ((p_a(X) + p_b(X)) / 2), i.e. sampling the mixture (slide 15).  It is the
  one-sample balance heuristic.
* ``balance``, ``power``: the multi-sample estimator with one sample from each,
  Y = w_a(X_a) f(X_a)/p_a(X_a) + w_b(X_b) f(X_b)/p_b(X_b), with the balance weights
  w_i = p_i / (p_a + p_b) or the power heuristic w_i = p_i^β / (p_a^β + p_b^β).

Exact variances, by quadrature (:func:`exact_variance`):

* one technique or the mixture: Var Y = ∫ f²/p − I²;
* multi-sample (X_a, X_b independent): Var Y = Σ_i [∫ w_i² f²/p_i − (∫ w_i f)²].

What is guaranteed (for any f, p_a, p_b; n_a = n_b = 1):

1. Var(balance) ≤ Var(one_sample) / 2: one sample from each technique is the mixture
   stratified by technique, and the difference is exactly (μ_a − μ_b)²/8 with
   μ_i = E_i[f/q], q = (p_a + p_b)/2 (:func:`stratification_gap`).  The one-sample
   estimator uses one sample, the multi-sample ones two: compare per sample.
2. Veach's theorem 9.2: Var(balance) ≤ Var(any other weighting) + (1/min n_i − 1/Σ n_i) I²
   = Var(other) + I²/2.  The weights (1, 0) are "p_a alone" (the b sample wasted), so
   Var(balance) ≤ Var(a) + I²/2, and likewise for b and for the power heuristic.

What is not guaranteed, but expected when each technique is much better than the
other wherever it matters (as here): Var(power) ≲ Var(balance) (Veach, sec. 9.2.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ESTIMATORS = ("a", "b", "one_sample", "balance", "power")

#: samples of X behind one primary estimate Y
SAMPLES_PER_ESTIMATE = {"a": 1, "b": 1, "one_sample": 1, "balance": 2, "power": 2}


def balance_weights(pa, pb):
    """w_a, w_b = p_a/(p_a + p_b), p_b/(p_a + p_b) (0, 0 where both are 0)."""
    pa, pb = np.asarray(pa, float), np.asarray(pb, float)
    s = pa + pb
    with np.errstate(invalid="ignore", divide="ignore"):
        wa = np.where(s > 0, pa / np.where(s > 0, s, 1), 0.0)
    return wa, np.where(s > 0, 1.0 - wa, 0.0)


def power_weights(pa, pb, beta: float = 2.0):
    """w_i = p_i^β / (p_a^β + p_b^β), computed from the ratio (no overflow)."""
    pa, pb = np.asarray(pa, float), np.asarray(pb, float)
    big = np.maximum(pa, pb)
    with np.errstate(invalid="ignore", divide="ignore"):
        ra = np.where(big > 0, pa / np.where(big > 0, big, 1), 0.0) ** beta
        rb = np.where(big > 0, pb / np.where(big > 0, big, 1), 0.0) ** beta
        s = ra + rb
        wa = np.where(s > 0, ra / np.where(s > 0, s, 1), 0.0)
    return wa, np.where(s > 0, 1.0 - wa, 0.0)


def _phi(z):
    """The standard normal cdf (vectorised via math.erf)."""
    return 0.5 * (1.0 + np.vectorize(math.erf)(np.asarray(z, float) / math.sqrt(2.0)))


@dataclass(frozen=True)
class Problem:
    """The integrand, the two pdfs, their samplers and exact integrals."""

    A: float = 1.0          # bump height
    mu1: float = 0.35       # bump centre
    sigma1: float = 0.12    # bump width
    B: float = 5.0          # spike height
    mu2: float = 0.8        # spike centre
    sigma2: float = 0.008   # spike width
    mu_a: float = 0.35      # p_a: normal, truncated to [0, 1]
    s_a: float = 0.15
    mu_b: float = 0.8       # p_b: Cauchy, truncated to [0, 1]
    gamma_b: float = 0.01
    beta: float = 2.0       # the power heuristic's exponent

    # --- the integrand ---------------------------------------------------------------
    def f(self, x):
        x = np.asarray(x, float)
        return (self.A * np.exp(-0.5 * ((x - self.mu1) / self.sigma1) ** 2)
                + self.B * np.exp(-0.5 * ((x - self.mu2) / self.sigma2) ** 2))

    def exact_integral(self) -> float:
        """I = ∫₀¹ f in closed form (Gaussians truncated to [0, 1], via erf)."""
        def part(h, mu, s):
            return h * s * math.sqrt(2 * math.pi) * float(_phi((1 - mu) / s) - _phi((0 - mu) / s))
        return part(self.A, self.mu1, self.sigma1) + part(self.B, self.mu2, self.sigma2)

    # --- technique a: truncated normal ------------------------------------------------
    @property
    def _za(self) -> float:
        return float(_phi((1 - self.mu_a) / self.s_a) - _phi((0 - self.mu_a) / self.s_a))

    def p_a(self, x):
        x = np.asarray(x, float)
        inside = (x >= 0) & (x <= 1)
        d = np.exp(-0.5 * ((x - self.mu_a) / self.s_a) ** 2) / (self.s_a * math.sqrt(2 * math.pi) * self._za)
        return np.where(inside, d, 0.0)

    def sample_a(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Exact: normal draws, rejected outside [0, 1] (acceptance = Z_a ≈ 0.99)."""
        out = np.empty(0)
        while out.size < n:
            x = rng.normal(self.mu_a, self.s_a, size=int((n - out.size) / self._za * 1.05) + 16)
            out = np.concatenate([out, x[(x >= 0) & (x <= 1)]])
        return out[:n]

    # --- technique b: truncated Cauchy -----------------------------------------------
    def _atan_b(self, x):
        return np.arctan((np.asarray(x, float) - self.mu_b) / self.gamma_b)

    @property
    def _zb(self) -> float:
        return float(self._atan_b(1.0) - self._atan_b(0.0)) / math.pi

    def p_b(self, x):
        x = np.asarray(x, float)
        inside = (x >= 0) & (x <= 1)
        g = self.gamma_b
        d = g / (math.pi * ((x - self.mu_b) ** 2 + g * g)) / self._zb
        return np.where(inside, d, 0.0)

    def sample_b(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Exact inversion of the truncated Cauchy cdf."""
        lo, hi = float(self._atan_b(0.0)), float(self._atan_b(1.0))
        u = rng.random(n)
        x = self.mu_b + self.gamma_b * np.tan(lo + u * (hi - lo))
        return np.clip(x, 0.0, 1.0)

    # --- weights ---------------------------------------------------------------------
    def weights(self, x, heuristic: str):
        pa, pb = self.p_a(x), self.p_b(x)
        if heuristic == "balance":
            return balance_weights(pa, pb)
        if heuristic == "power":
            return power_weights(pa, pb, self.beta)
        raise ValueError(f"unknown heuristic {heuristic!r}; expected 'balance' or 'power'")

    # --- quadrature ------------------------------------------------------------------
    def nodes(self, panels: int = 400, order: int = 24):
        """Composite Gauss–Legendre nodes and weights on [0, 1], refined at the spike and
        the pdf peaks (so that f, f²/p and w f are integrated to ~1e-12)."""
        breaks = set(np.linspace(0, 1, panels + 1).tolist())
        for c, w in ((self.mu2, self.sigma2), (self.mu_b, self.gamma_b), (self.mu1, self.sigma1)):
            breaks.update(np.clip(c + w * np.linspace(-12, 12, 97), 0, 1).tolist())
        b = np.array(sorted(breaks))
        b = b[np.concatenate([[True], np.diff(b) > 1e-15])]
        t, w = np.polynomial.legendre.leggauss(order)
        lo, hi = b[:-1, None], b[1:, None]
        x = (0.5 * (hi - lo) * t[None, :] + 0.5 * (hi + lo)).ravel()
        wx = (0.5 * (hi - lo) * w[None, :]).ravel()
        return x, wx

    def integrate(self, fn) -> float:
        x, w = self.nodes()
        return float(np.sum(w * fn(x)))


def primary_estimates(problem: Problem, name: str, rng: np.random.Generator, n: int) -> np.ndarray:
    """n independent primary estimates Y of I = ∫ f by estimator ``name`` (see ESTIMATORS)."""
    pr = problem
    if name == "a":
        x = pr.sample_a(rng, n)
        return pr.f(x) / pr.p_a(x)
    if name == "b":
        x = pr.sample_b(rng, n)
        return pr.f(x) / pr.p_b(x)
    if name == "one_sample":
        pick_a = rng.random(n) < 0.5
        x = np.where(pick_a, pr.sample_a(rng, n), pr.sample_b(rng, n))
        return pr.f(x) / (0.5 * (pr.p_a(x) + pr.p_b(x)))
    if name in ("balance", "power"):
        xa, xb = pr.sample_a(rng, n), pr.sample_b(rng, n)
        wa, _ = pr.weights(xa, name)
        _, wb = pr.weights(xb, name)
        return wa * pr.f(xa) / pr.p_a(xa) + wb * pr.f(xb) / pr.p_b(xb)
    raise ValueError(f"unknown estimator {name!r}; expected one of {', '.join(ESTIMATORS)}")


def exact_variance(problem: Problem, name: str) -> float:
    """Var Y of one primary estimate, by quadrature (see the module docstring)."""
    pr = problem
    I = pr.exact_integral()
    f = pr.f
    if name == "a":
        return pr.integrate(lambda x: f(x) ** 2 / pr.p_a(x)) - I * I
    if name == "b":
        return pr.integrate(lambda x: f(x) ** 2 / pr.p_b(x)) - I * I
    if name == "one_sample":
        return pr.integrate(lambda x: f(x) ** 2 / (0.5 * (pr.p_a(x) + pr.p_b(x)))) - I * I
    if name in ("balance", "power"):
        var = 0.0
        for i, p in ((0, pr.p_a), (1, pr.p_b)):
            w = lambda x, i=i: pr.weights(x, name)[i]
            second = pr.integrate(lambda x: w(x) ** 2 * f(x) ** 2 / p(x))
            first = pr.integrate(lambda x: w(x) * f(x))
            var += second - first * first
        return var
    raise ValueError(f"unknown estimator {name!r}; expected one of {', '.join(ESTIMATORS)}")


def stratification_gap(problem: Problem) -> float:
    """Var(one_sample)/2 − Var(balance) = (μ_a − μ_b)²/8 ≥ 0, μ_i = E_i[f/q], q = (p_a+p_b)/2."""
    pr = problem
    q = lambda x: 0.5 * (pr.p_a(x) + pr.p_b(x))
    mu_a = pr.integrate(lambda x: pr.p_a(x) * pr.f(x) / q(x))
    mu_b = pr.integrate(lambda x: pr.p_b(x) * pr.f(x) / q(x))
    return (mu_a - mu_b) ** 2 / 8


def outlier_stats(y: np.ndarray, mean: float, top: float = 1e-3) -> dict:
    """How much of an estimator's spread its largest samples carry.

    ``max_over_mean``: the largest sample over the true mean; ``top_share``: the
    fraction of Σ (Y − I)² carried by the largest ``top`` fraction of the terms.
    """
    d2 = (np.asarray(y, float) - mean) ** 2
    k = max(1, int(round(top * d2.size)))
    part = np.partition(d2, d2.size - k)[d2.size - k:]
    total = d2.sum()
    return {"max_over_mean": float(np.max(y) / mean),
            "top_share": float(part.sum() / total) if total > 0 else 0.0}


def variance_table(problem: Problem | None = None, n: int = 1_000_000, seed: int = 0) -> dict:
    """Every estimator's exact and empirical mean and variance, and its outliers.

    Returns {"integral": I, "n": n, "estimators": {name: {...}}} with, per estimator:
    ``mean`` and ``mean_stderr`` (empirical, n primary estimates), ``variance``
    (exact, per primary estimate), ``variance_empirical``, ``samples`` (samples of X
    per estimate), ``variance_per_sample`` (= variance × samples: the variance at equal
    cost), ``max_over_mean`` and ``top_share`` (the top 0.1 % of the terms).
    """
    pr = problem if problem is not None else Problem()
    I = pr.exact_integral()
    out = {}
    for i, name in enumerate(ESTIMATORS):
        rng = np.random.default_rng([seed, i])
        y = primary_estimates(pr, name, rng, n)
        var = exact_variance(pr, name)
        ve = float(y.var(ddof=1))
        out[name] = {"mean": float(y.mean()), "mean_stderr": float(math.sqrt(ve / n)),
                     "variance": float(var), "variance_empirical": ve,
                     "samples": SAMPLES_PER_ESTIMATE[name],
                     "variance_per_sample": float(var * SAMPLES_PER_ESTIMATE[name]),
                     **outlier_stats(y, I)}
    return {"integral": I, "integral_quadrature": pr.integrate(pr.f), "n": n, "seed": seed,
            "stratification_gap": stratification_gap(pr), "estimators": out}
