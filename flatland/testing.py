"""Statistical checks used by the tests and the lessons.

* :func:`chi2_angle_test`: does a direction sampler draw from the pdf it claims?
  (Pearson's χ² on a binned circle, expected counts by Gauss–Legendre quadrature of
  the pdf over each bin, sparse bins pooled, a bin for lost samples.)
* :func:`z_score`: |estimate − reference| in units of the standard error.

The χ² tail probability is SciPy's (:func:`scipy.stats.chi2.sf`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special, stats


def gammaincc(a: float, x: float) -> float:
    """Q(a, x) = Γ(a, x) / Γ(a), the regularized upper incomplete gamma function (1 for x ≤ 0)."""
    if x <= 0:
        return 1.0
    return float(special.gammaincc(a, x))


def chi2_sf(stat: float, dof: int) -> float:
    """P(χ²_dof > stat), the χ² test's p-value (1 for stat ≤ 0, 0 for stat = inf)."""
    if not dof > 0:
        raise ValueError(f"dof must be > 0, got {dof!r}")
    return float(stats.chi2.sf(stat, dof))


@dataclass
class Chi2Result:
    statistic: float
    dof: int
    p_value: float
    observed: np.ndarray
    expected: np.ndarray

    def __str__(self):
        return f"χ² = {self.statistic:.1f} on {self.dof} dof, p = {self.p_value:.3g}"


def chi2_counts(observed: np.ndarray, expected: np.ndarray, min_expected: float = 5.0) -> Chi2Result:
    """Pearson's χ² of observed against expected counts, pooling bins with few expected.

    Bins are pooled in order until each pool expects at least ``min_expected``, so
    the χ² approximation holds; a pool with zero expectation but observations gives
    p = 0 (the sampler produced values its pdf says are impossible).
    """
    obs, exp = [], []
    o_acc = e_acc = 0.0
    for o, e in zip(observed, expected):
        o_acc += o
        e_acc += e
        if e_acc >= min_expected:
            obs.append(o_acc)
            exp.append(e_acc)
            o_acc = e_acc = 0.0
    if o_acc or e_acc:
        if exp:
            obs[-1] += o_acc
            exp[-1] += e_acc
        else:
            obs.append(o_acc)
            exp.append(e_acc)
    obs = np.array(obs)
    exp = np.array(exp)
    if np.any((exp <= 0) & (obs > 0)):
        return Chi2Result(math.inf, len(obs) - 1, 0.0, obs, exp)
    stat = float(np.sum((obs - exp) ** 2 / np.where(exp > 0, exp, 1)))
    dof = max(len(obs) - 1, 1)
    return Chi2Result(stat, dof, chi2_sf(stat, dof), obs, exp)


def integrate_bins(pdf, edges: np.ndarray, nodes: int = 16, sub: int = 4) -> np.ndarray:
    """∫ pdf over each bin [edges[i], edges[i+1]] by composite Gauss–Legendre.

    ``pdf`` takes an array of points and returns their densities.
    """
    x, w = np.polynomial.legendre.leggauss(nodes)
    fine = np.linspace(0.0, 1.0, sub + 1)
    lo = edges[:-1, None] + (edges[1:, None] - edges[:-1, None]) * fine[None, :-1]
    hi = edges[:-1, None] + (edges[1:, None] - edges[:-1, None]) * fine[None, 1:]
    xs = 0.5 * (hi - lo)[..., None] * x + 0.5 * (hi + lo)[..., None]   # [bins, sub, nodes]
    vals = np.asarray(pdf(xs.ravel()), dtype=float).reshape(xs.shape)
    return np.sum(0.5 * (hi - lo) * np.einsum("bsn,n->bs", vals, w), axis=1)


def chi2_angle_test(angles: np.ndarray, pdf, n_samples: int, bins: int = 90,
                    lo: float = -math.pi, hi: float = math.pi,
                    nodes: int = 16, sub: int = 4, breaks=()) -> Chi2Result:
    """χ² test that ``angles`` were drawn from density ``pdf`` (vectorised) on [lo, hi).

    ``n_samples`` counts all attempts.  Attempts that gave no sample, and samples
    outside [lo, hi), share one extra bin whose expected count is the pdf's mass
    missing from [lo, hi): 1 − ∫_lo^hi pdf.  So a defective pdf (one that loses
    samples, like a glossy lobe cut by the horizon) is tested exactly too.
    ``breaks`` are angles where the pdf may jump (a horizon): they become bin edges,
    so that the quadrature never straddles a discontinuity.
    """
    edges = np.linspace(lo, hi, bins + 1)
    inner = [b for b in breaks if lo < b < hi]
    if inner:
        edges = np.unique(np.concatenate([edges, inner]))
    observed, _ = np.histogram(angles, bins=edges)
    expected = n_samples * integrate_bins(pdf, edges, nodes, sub)
    outside = n_samples - observed.sum()
    miss = max(0.0, n_samples - expected.sum())
    return chi2_counts(np.append(observed, outside).astype(float), np.append(expected, miss))


def z_score(estimate, reference, stderr):
    """(estimate − reference) / stderr, elementwise; inf where stderr is 0 and they differ."""
    estimate = np.asarray(estimate, dtype=float)
    diff = estimate - reference
    stderr = np.asarray(stderr, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(stderr > 0, diff / np.where(stderr > 0, stderr, 1), np.where(np.abs(diff) <= 1e-12 * np.maximum(1, np.abs(reference)), 0.0, np.inf))
    return z
