"""The parallel driver: every technique of every length in [kmin, kmax], one pass.

Work is cut into ``n_chunks`` fixed chunks of pixels (pixel j belongs to chunk
j mod n_chunks) and ``prange`` runs over chunks.  Each sample draws its own random
stream from (seed, pixel, sample index), each chunk writes only its own pixels and
its own splat buffer, and the splat buffers are summed afterwards in chunk order:
the result is the same bit for bit whatever the number of threads.

A *unit* is one pixel sample (pixel j, index i).  Two ways of sampling:

* reuse (bidirectional path tracing as usually implemented): the unit traces one
  camera sub-path through j and one light sub-path, and every technique (k, s) is
  evaluated on that pair;
* independent: every technique (k, s) of the unit traces its own camera sub-path
  of t vertices and light sub-path of s vertices, from its own random stream.

Either way technique (k, s) gets one sample per unit: those with t ≥ 2 (and s = 0)
estimate pixel j from the spp units of pixel j; light tracing (t = 1) and t = 0
land anywhere, so each pixel gets its estimate from all P·spp units.

Accumulated (sums and sums of squares, for means and standard errors): each
technique's unweighted and MIS-weighted estimate, and the combined image of each
length and of all lengths together.  The combined value of pixel j is
I_j = (1/spp) Σ_{units of j} A + (1/(P spp)) Σ_{all units} B_j, where A is the unit's
weighted sum over techniques with t ≥ 2 and B_j what its t ≤ 1 techniques splat
into j.  A unit's A and B_j are correlated when it splats into its own pixel, so
the sums Σ A·B_j and Σ B_j over the units of pixel j are kept as well, for the
sample covariance (see render.py).
"""

import math

import numba
import numpy as np

from .mis import mis_buffers, mis_weight
from .rng import seed_stream
from .subpath import camera_subpath, light_subpath, subpath_buffers
from .techniques import technique_contribution


@numba.njit(cache=True)
def _add_splat(pix_list, val_list, n, pix, val):
    """Add val to the entry for pix in a short (pixel, value) list; returns its length."""
    for q in range(n):
        if pix_list[q] == pix:
            val_list[q] += val
            return n
    pix_list[n] = pix
    val_list[n] = val
    return n + 1


@numba.njit(cache=True, parallel=True)
def render_pass(sd, kmin, kmax, spp, sample_offset, seed, n_chunks, heuristic, beta, independent,
                enabled):
    """Sums over samples sample_offset … sample_offset + spp − 1 of every pixel.

    ``enabled[k, s]`` selects the techniques to run (all, for bidirectional path
    tracing; s ≤ 1 for a path tracer with next-event estimation); MIS weights are
    computed over the enabled techniques only.

    Returns a tuple of arrays (K = kmax + 1, S = kmax + 2, P pixels, C chunks):
      tech [4, K, S, P]     per-pixel techniques (t ≥ 2, s = 0): Σ unweighted, Σ its
                            square, Σ weighted, Σ its square, indexed [., k, s, j]
      splat [C, 4, K, 2, P] the same for t = 1 (index 1) and t = 0 (index 0)
      own [2, K+1, P]       Σ A and Σ A² per length (index kmax+1: all lengths)
      image_splat [C, 2, K+1, P]  Σ B_j and Σ B_j²
      cross [2, K+1, P]     over the units of pixel j: Σ A·B_j and Σ B_j (B_j: what the
                            unit splats into its own pixel)
      n_bad [C]             non-finite estimates (there must be none)
    """
    P = sd.cam_pixels
    K = kmax + 1
    S = kmax + 2
    maxv = kmax + 1
    tech = np.zeros((4, K, S, P))
    splat = np.zeros((n_chunks, 4, K, 2, P))
    own = np.zeros((2, K + 1, P))
    image_splat = np.zeros((n_chunks, 2, K + 1, P))
    cross = np.zeros((2, K + 1, P))
    n_bad = np.zeros(n_chunks, dtype=np.int64)
    for c in numba.prange(n_chunks):
        Lf, Li, Cf, Ci, lf, li, no_lf, no_li = subpath_buffers(maxv)
        pf, pr, dl, logp, valid = mis_buffers(S)
        A = np.zeros(K + 1)
        spl_pix = np.zeros(2 * K, dtype=np.int64)
        spl_val = np.zeros(2 * K)
        len_pix = np.zeros(2, dtype=np.int64)
        len_val = np.zeros(2)
        state = np.zeros(1, dtype=np.uint64)
        for j in range(c, P, n_chunks):
            for i in range(spp):
                unit = sample_offset + i
                nC = 0
                nL = 0
                if not independent:
                    seed_stream(state, seed, j, unit)
                    nC = camera_subpath(sd, j, state, maxv, Cf, Ci, no_lf, no_li)
                    nL = light_subpath(sd, state, maxv, Lf, Li, lf, li)
                A[:] = 0.0
                n_spl = 0
                for k in range(kmin, kmax + 1):
                    n_len = 0
                    for s in range(k + 2):
                        if not enabled[k, s]:
                            continue
                        t = k + 1 - s
                        if independent:
                            # this technique's own sub-paths: t camera and s light vertices
                            seed_stream(state, seed, j + P * (1 + k * S + s), unit)
                            nC = camera_subpath(sd, j, state, max(t, 1), Cf, Ci, no_lf, no_li)
                            nL = light_subpath(sd, state, max(s, 1), Lf, Li, lf, li) if s > 0 else 0
                        v, pix = technique_contribution(sd, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, j)
                        if v == 0.0:
                            continue
                        if not math.isfinite(v) or pix < 0:
                            n_bad[c] += 1
                            continue
                        w = mis_weight(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled[k],
                                       pf, pr, dl, logp, valid)
                        wv = w * v
                        if not math.isfinite(wv):
                            n_bad[c] += 1
                            continue
                        if t <= 1:
                            splat[c, 0, k, t, pix] += v
                            splat[c, 1, k, t, pix] += v * v
                            splat[c, 2, k, t, pix] += wv
                            splat[c, 3, k, t, pix] += wv * wv
                            n_len = _add_splat(len_pix, len_val, n_len, pix, wv)
                            n_spl = _add_splat(spl_pix, spl_val, n_spl, pix, wv)
                        else:
                            tech[0, k, s, j] += v
                            tech[1, k, s, j] += v * v
                            tech[2, k, s, j] += wv
                            tech[3, k, s, j] += wv * wv
                            A[k] += wv
                    # the combined image of length k
                    own[0, k, j] += A[k]
                    own[1, k, j] += A[k] * A[k]
                    A[K] += A[k]
                    for q in range(n_len):
                        image_splat[c, 0, k, len_pix[q]] += len_val[q]
                        image_splat[c, 1, k, len_pix[q]] += len_val[q] * len_val[q]
                        if len_pix[q] == j:
                            cross[0, k, j] += A[k] * len_val[q]
                            cross[1, k, j] += len_val[q]
                # the combined image of all lengths
                own[0, K, j] += A[K]
                own[1, K, j] += A[K] * A[K]
                for q in range(n_spl):
                    image_splat[c, 0, K, spl_pix[q]] += spl_val[q]
                    image_splat[c, 1, K, spl_pix[q]] += spl_val[q] * spl_val[q]
                    if spl_pix[q] == j:
                        cross[0, K, j] += A[K] * spl_val[q]
                        cross[1, K, j] += spl_val[q]
    return tech, splat, own, image_splat, cross, n_bad
