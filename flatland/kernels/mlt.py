"""Primary-sample-space Metropolis light transport over the bidirectional estimator.

**The space.**  A chain's state is a point u of the primary sample space: the
uniform numbers that drive the sub-path walks, held in three primary-sample vectors
(``rng.py``), rows of ``ps[3, 1 + D]``:

* ``ps[CAMERA]``: u_0 picks the pixel, j = ⌊u_0 P⌋; the rest drive the camera
  sub-path through j (``subpath.camera_subpath``: the position in the pixel, the
  lens, each bounce);
* ``ps[LIGHT]``: the light sub-path's numbers (light, point, direction, bounces);
* ``ps[TECHNIQUE]``: u_0 picks the technique s = ⌊u_0 (k + 2)⌋ in the multiplexed
  form (unused otherwise).

The walks are the renderer's own (same code, another stream type), and so are
each technique's estimate (``techniques.technique_contribution``) and weight
(``mis.mis_weight``): nothing here restates a technique or a weight.

**The contribution.**  For one length k, a point u gives a small list of (pixel,
value) pairs g(u) whose mean over uniform u is the image of length k, I_j = E[g_j(u)]:

* Kelemen et al. 2002 (``multiplexed = False``): full sub-paths of k + 1 vertices,
  every technique s = 0 … k+1 evaluated on them, as BPT with sub-path reuse does;
  technique s adds w_s f/p_s at its pixel, times P for the per-pixel techniques
  (t ≥ 2 and s = 0: the pixel j was chosen with probability 1/P) and times 1 for the
  splatting ones (t ≤ 1: BPT divides their sum by P · spp, and their value does not
  depend on j);
* Hachisuka et al. 2014 (``multiplexed = True``): only technique s = ⌊u_0 (k+2)⌋,
  from sub-paths of exactly s light and t camera vertices, its value times k + 2
  (the technique was chosen with probability 1/(k+2)).

Either way Σ_s w_s = 1 makes E[g_j] = I_j.  The chain's target is the scalar
C(u) = Σ_pairs value (every value is ≥ 0), its normalisation b = ∫ C(u) du = Σ_j I_j.

**The chain.**  Metropolis–Hastings with two symmetric proposals:

* a large step (probability p_large): every number drawn afresh, uniform;
* a small step: every number moved by ±Δ on the circle [0, 1), Δ = s₂ e^{−ξ ln(s₂/s₁)}
  with ξ uniform, s₁ = 1/1024, s₂ = 1/64 (Kelemen et al.'s exponential step sizes);
  the sign is a fair coin, so the step and its reverse have equal density.

Both are symmetric, q(u→u') = q(u'→u), so the acceptance is a = min(1, C(u')/C(u)).
Every number of the vector is moved, read or not, so the proposal does not depend
on how many numbers the current path happened to read (which would break the
symmetry).  Each step deposits both states, weighted by their acceptance
probabilities (Veach's expected values): (1 − a) g(u)/C(u) and a g(u')/C(u').
The image is b̂/M times the sum of M steps' deposits.

**The start.**  A bootstrap of n_b independent uniform points gives b̂ = mean C(u_i),
and the chain starts from one of them chosen with probability C(u_i)/Σ C (a weighted
reservoir, one pass).  A start chosen so, weighed by b̂, is a properly weighted
sample of the target: E[b̂ h(u_start)] = ∫ C h du for every h, and a step of the
chain keeps that property, so every chain's image is unbiased, with no start-up
bias at all (start ``FIRST``, the first point with C > 0, is the biased start the
figures show).  Each chain has its own bootstrap and its own streams (seed, chain),
so chains are independent and their spread gives the standard error.

**Lost samples.**  A walk that reads past its vector (``rng.exhausted``) is
discarded, C = 0, and counted: the vectors hold D numbers each, sized by
:func:`primary_dimension` so that only a glossy lobe's rejection sampler failing
many times in a row at one vertex can run out.
"""

import math

import numba
import numpy as np

from .mis import mis_buffers, mis_weight
from .nrt import borrow, hold, scene_ref
from .rng import exhausted, rewind, seed_stream, splitmix_uniform, uniform
from .scenedata import GLOSSY
from .subpath import (F_PX, F_PY, camera_subpath, light_subpath, subpath_buffers)
from .technique import splats
from .techniques import technique_contribution

CAMERA, LIGHT, TECHNIQUE = 0, 1, 2
START_RESAMPLED, START_FIRST = 0, 1
S1 = 1.0 / 1024.0
S2 = 1.0 / 64.0
# per-chain counters (stats)
ST_B, ST_ACCEPT, ST_LARGE, ST_LARGE_ACCEPT, ST_LOST, ST_BAD, ST_BOOT_NONZERO = range(7)
NST = 7
# numbers one bounce may read: 1 (diffuse, dielectric), or 3 per attempt of the
# glossy lobe's rejection sampler, of which 8 are budgeted
GLOSSY_NUMBERS = 24


def primary_dimension(sd, k):
    """D: the numbers held per primary-sample vector for paths of length k.

    The camera walk reads 1 (the pixel) + 2 (position in the pixel, lens) and the light
    walk 4 (light, point, side, direction) before their first bounce; each of the ≤ k
    bounces reads 1 number, or up to GLOSSY_NUMBERS in a scene with a glossy material.
    """
    per_bounce = GLOSSY_NUMBERS if np.any(np.asarray(sd.mat_type) == GLOSSY) else 1
    return 4 + k * per_bounce


@numba.njit(cache=True)
def perturb(u, r_sign, r_size):
    """A small step on the circle [0, 1): u ± s₂ e^{−r_size ln(s₂/s₁)}, sign by r_sign."""
    d = S2 * math.exp(-r_size * math.log(S2 / S1))
    if r_sign < 0.5:
        u += d
        if u >= 1.0:
            u -= 1.0
    else:
        u -= d
        if u < 0.0:
            u += 1.0
    if u >= 1.0:        # −tiny + 1 rounds to 1
        u = 0.0
    return u


@numba.njit(cache=True)
def propose(cur, prop, rng, large):
    """prop ← a large step (all fresh) or a small step (all perturbed) from cur.

    ``cur``, ``prop`` are [rows, 1 + D] primary-sample arrays; ``rng`` a SplitMix64 state.
    """
    for r in range(cur.shape[0]):
        for i in range(1, cur.shape[1]):
            if large:
                prop[r, i] = splitmix_uniform(rng)
            else:
                prop[r, i] = perturb(cur[r, i], splitmix_uniform(rng), splitmix_uniform(rng))


@numba.njit(cache=True)
def acceptance(c_cur, c_prop):
    """Metropolis–Hastings acceptance of a symmetric proposal: min(1, C(u')/C(u))."""
    if c_cur <= 0.0:
        return 1.0
    return min(1.0, c_prop / c_cur)


@numba.njit(cache=True)
def chosen_technique(ps, k):
    """The multiplexed form's technique s = ⌊u (k + 2)⌋ from ps[TECHNIQUE]."""
    return min(int(ps[TECHNIQUE, 1] * (k + 2)), k + 1)


@numba.njit(cache=True)
def evaluate(sd, k, multiplexed, heuristic, beta, enabled, ps, Lf, Li, Cf, Ci, lf, li, no_lf,
             no_li, pf, pr, dl, logp, valid, pix_out, val_out, counts):
    """g(u) and C(u) for the primary sample ps (module docstring).

    Writes the (pixel, value) pairs into pix_out/val_out; returns (C, n_pairs, s, nL, nC)
    with s the multiplexed technique (−1 otherwise).  ``counts[ST_LOST]`` counts walks
    that ran out of numbers, ``counts[ST_BAD]`` non-finite estimates (dropped).
    """
    cam = ps[CAMERA]
    light = ps[LIGHT]
    rewind(cam)
    rewind(light)
    P = sd.cam_pixels
    pixel = min(int(uniform(cam) * P), P - 1)
    if multiplexed:
        s_lo = chosen_technique(ps, k)
        s_hi = s_lo
        t = k + 1 - s_lo
        nC = camera_subpath(sd, pixel, cam, max(t, 1), Cf, Ci, no_lf, no_li)
        nL = light_subpath(sd, light, max(s_lo, 1), Lf, Li, lf, li) if s_lo > 0 else 0
        scale = float(k + 2)
    else:
        s_lo = 0
        s_hi = k + 1
        nC = camera_subpath(sd, pixel, cam, k + 1, Cf, Ci, no_lf, no_li)
        nL = light_subpath(sd, light, k + 1, Lf, Li, lf, li)
        scale = 1.0
    s_out = s_lo if multiplexed else -1
    if exhausted(cam) or exhausted(light):
        counts[ST_LOST] += 1
        return 0.0, 0, s_out, nL, nC
    total = 0.0
    n = 0
    for s in range(s_lo, s_hi + 1):
        if not enabled[s]:
            continue
        v, pix = technique_contribution(sd, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, pixel)
        if v == 0.0:
            continue
        if not math.isfinite(v) or pix < 0:
            counts[ST_BAD] += 1
            continue
        w = mis_weight(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled, pf, pr, dl,
                       logp, valid)
        wv = w * v * scale
        if not splats(k, s):
            wv *= P
        if not (math.isfinite(wv) and wv >= 0.0):
            counts[ST_BAD] += 1
            continue
        if wv == 0.0:
            continue
        pix_out[n] = pix
        val_out[n] = wv
        n += 1
        total += wv
    return total, n, s_out, nL, nC


@numba.njit(cache=True)
def _fresh(ps, rng):
    for r in range(ps.shape[0]):
        for i in range(1, ps.shape[1]):
            ps[r, i] = splitmix_uniform(rng)


@numba.njit(cache=True)
def _record(trace, m, Lf, nL, Cf, nC, s, large, accepted, c):
    """Row m of a chain's trace: the proposal's sub-path vertices and what happened."""
    kv = (trace.shape[1] - 6) // 4
    trace[m, :] = math.nan
    trace[m, 0] = nL
    trace[m, 1] = nC
    trace[m, 2] = s
    trace[m, 3] = large
    trace[m, 4] = accepted
    trace[m, 5] = c
    for i in range(min(nL, kv)):
        trace[m, 6 + 2 * i] = Lf[i, F_PX]
        trace[m, 7 + 2 * i] = Lf[i, F_PY]
    for i in range(min(nC, kv)):
        trace[m, 6 + 2 * kv + 2 * i] = Cf[i, F_PX]
        trace[m, 7 + 2 * kv + 2 * i] = Cf[i, F_PY]


@numba.njit(cache=True, nogil=True)
def run_chain(sd, k, multiplexed, heuristic, beta, enabled, n_bootstrap, n_mutations, p_large,
              seed, chain, start, D, image, stats, technique_steps, trace):
    """One chain: bootstrap, start, n_mutations steps (module docstring).

    Writes image[P] (the chain's estimate of the length-k image, normalised),
    stats[NST] (b̂, accepted steps, large steps, accepted large steps, lost walks,
    non-finite estimates, bootstrap points with C > 0), technique_steps[k+2] (steps
    spent in each technique, multiplexed form) and, for its first trace.shape[0]
    proposals, trace (see :func:`_record`).  b̂ = 0 (no bootstrap point found a path):
    the image stays zero and no step is made.
    """
    sdr = scene_ref(sd)
    maxv = k + 1
    sub_owned = subpath_buffers(maxv)
    mis_owned = mis_buffers(k + 2)
    Lf, Li, Cf, Ci, lf, li, no_lf, no_li = borrow(sub_owned)
    pf, pr, dl, logp, valid = borrow(mis_owned)
    en = borrow(enabled)
    rng_owned = np.zeros(1, dtype=np.uint64)
    rng = borrow(rng_owned)
    seed_stream(rng, seed, chain, 1 << 41)
    # two states (current, proposal) swapped by index
    ps_owned = np.zeros((2, 3, 1 + D))
    ps = borrow(ps_owned)
    lists_owned = (np.zeros((2, k + 2), dtype=np.int64), np.zeros((2, k + 2)))
    pix, val = borrow(lists_owned)
    n_pairs = np.zeros(2, dtype=np.int64)
    cval = np.zeros(2)
    tech = np.zeros(2, dtype=np.int64)
    stats[:] = 0.0
    # ---- bootstrap: b̂ and a start chosen ∝ C (a weighted reservoir of one) ----
    total = 0.0
    found = False
    for i in range(n_bootstrap):
        _fresh(ps[1], rng)
        c, n, s, nL, nC = evaluate(sdr, k, multiplexed, heuristic, beta, en, ps[1], Lf, Li, Cf,
                                   Ci, lf, li, no_lf, no_li, pf, pr, dl, logp, valid, pix[1],
                                   val[1], stats)
        if c > 0.0:
            stats[ST_BOOT_NONZERO] += 1
            total += c
            take = splitmix_uniform(rng) * total < c
            if start == START_FIRST:
                take = not found
            if take:
                found = True
                ps[0, :, :] = ps[1, :, :]
    b = total / n_bootstrap if n_bootstrap > 0 else 0.0
    stats[ST_B] = b
    if not found:
        hold(sub_owned)
        hold(mis_owned)
        hold(rng_owned)
        hold(ps_owned)
        hold(lists_owned)
        return
    cur = 0
    c, n, s, nL, nC = evaluate(sdr, k, multiplexed, heuristic, beta, en, ps[0], Lf, Li, Cf, Ci,
                               lf, li, no_lf, no_li, pf, pr, dl, logp, valid, pix[0], val[0],
                               stats)
    cval[0] = c
    n_pairs[0] = n
    tech[0] = s
    # ---- the chain ----
    for m in range(n_mutations):
        nxt = 1 - cur
        large = splitmix_uniform(rng) < p_large
        propose(ps[cur], ps[nxt], rng, large)
        c, n, s, nL, nC = evaluate(sdr, k, multiplexed, heuristic, beta, en, ps[nxt], Lf, Li,
                                   Cf, Ci, lf, li, no_lf, no_li, pf, pr, dl, logp, valid,
                                   pix[nxt], val[nxt], stats)
        cval[nxt] = c
        n_pairs[nxt] = n
        tech[nxt] = s
        a = acceptance(cval[cur], c)
        # expected values: both states, weighted by their probabilities of being next;
        # value / C ≤ 1 is formed first (1 / C alone overflows for a subnormal C)
        for q in range(n_pairs[cur]):
            image[pix[cur, q]] += (val[cur, q] / cval[cur]) * (1.0 - a)
        if a > 0.0:
            for q in range(n):
                image[pix[nxt, q]] += (val[nxt, q] / c) * a
        accepted = splitmix_uniform(rng) < a
        if large:
            stats[ST_LARGE] += 1
        if accepted:
            stats[ST_ACCEPT] += 1
            if large:
                stats[ST_LARGE_ACCEPT] += 1
            cur = nxt
        if multiplexed:
            technique_steps[tech[cur]] += 1
        if m < trace.shape[0]:
            _record(trace, m, Lf, nL, Cf, nC, s, large, accepted, c)
    norm = b / n_mutations if n_mutations > 0 else 0.0
    for j in range(image.shape[0]):
        image[j] *= norm
    hold(sub_owned)
    hold(mis_owned)
    hold(rng_owned)
    hold(ps_owned)
    hold(lists_owned)


@numba.njit(cache=True)
def metropolis_table(table, n_chains, n_steps, p_large, seed, final):
    """The same proposal and acceptance on a 1D target: a check of detailed balance.

    The target is piecewise constant, table[b] on bin b of [0, 1).  Each chain starts
    from an exact draw of the target (inverse CDF) and makes n_steps steps of
    :func:`propose` / :func:`acceptance`; ``final[c]`` receives its last state.  If the
    chain leaves the target invariant, the final states are independent exact draws.
    """
    nb = table.shape[0]
    cdf = np.cumsum(table) / np.sum(table)
    rng = np.zeros(1, dtype=np.uint64)
    cur = np.zeros((1, 2))
    prop = np.zeros((1, 2))
    for c in range(n_chains):
        seed_stream(rng, seed, c, 1 << 42)
        r = splitmix_uniform(rng)
        b = min(np.searchsorted(cdf, r, side="right"), nb - 1)
        cur[0, 1] = (b + splitmix_uniform(rng)) / nb
        for _ in range(n_steps):
            large = splitmix_uniform(rng) < p_large
            propose(cur, prop, rng, large)
            fc = table[min(int(cur[0, 1] * nb), nb - 1)]
            fp = table[min(int(prop[0, 1] * nb), nb - 1)]
            if splitmix_uniform(rng) < acceptance(fc, fp):
                cur[0, 1] = prop[0, 1]
        final[c] = cur[0, 1]

