"""The parallel driver: every technique of every length in [kmin, kmax], one pass.

Work is cut into ``n_chunks`` fixed chunks of pixels (pixel j belongs to chunk
j mod n_chunks) and ``prange`` runs over chunks.  Each sample draws its own random
stream from (seed, pixel, sample index), each chunk writes only its own pixels and
its own splat buffer, and the splat buffers are summed afterwards in chunk order:
the result is the same bit for bit whatever the number of threads.

Per sample (pixel j, index i) one camera sub-path through j and one light
sub-path are traced, and every technique (k, s) is evaluated on them.  Techniques
with t ≥ 2 (and s = 0) estimate pixel j from the spp camera sub-paths of pixel j; light tracing (t = 1) and the lens technique (t = 0) land
anywhere, so each of them uses all P·spp light sub-paths for every pixel.  Sums
and sums of squares of the per-sample estimates give means and standard errors.
"""

import math

import numba
import numpy as np

from .rng import seed_stream
from .subpath import NF, NI, NL, camera_subpath, light_subpath
from .techniques import technique_contribution


@numba.njit(cache=True, parallel=True)
def render_pass(sd, kmin, kmax, spp, sample_offset, seed, n_chunks):
    """Sums over samples sample_offset … sample_offset + spp − 1 of every pixel.

    Returns (pix_sum, pix_sq, splat_sum, splat_sq, n_bad):
    pix_* [kmax+1, kmax+2, P] for techniques with t ≥ 2 or s = 0, indexed [k, s, j];
    splat_* [n_chunks, kmax+1, 2, P] for t = 1 (index 1) and t = 0 (index 0);
    n_bad [n_chunks] counts non-finite estimates (there must be none).
    """
    P = sd.cam_pixels
    K = kmax + 1
    maxv = kmax + 1
    pix_sum = np.zeros((K, kmax + 2, P))
    pix_sq = np.zeros((K, kmax + 2, P))
    splat_sum = np.zeros((n_chunks, K, 2, P))
    splat_sq = np.zeros((n_chunks, K, 2, P))
    n_bad = np.zeros(n_chunks, dtype=np.int64)
    for c in numba.prange(n_chunks):
        Lf = np.zeros((maxv, NF))
        Li = np.zeros((maxv, NI), dtype=np.int64)
        Cf = np.zeros((maxv, NF))
        Ci = np.zeros((maxv, NI), dtype=np.int64)
        lf = np.zeros((maxv, NL))
        li = np.full(maxv, -1, dtype=np.int64)
        no_lf = np.zeros((0, NL))
        no_li = np.zeros(0, dtype=np.int64)
        state = np.zeros(1, dtype=np.uint64)
        for j in range(c, P, n_chunks):
            for i in range(spp):
                seed_stream(state, seed, j, sample_offset + i)
                nC = camera_subpath(sd, j, state, maxv, Cf, Ci, no_lf, no_li)
                nL = light_subpath(sd, state, maxv, Lf, Li, lf, li)
                for k in range(kmin, kmax + 1):
                    for s in range(k + 2):
                        v, pix = technique_contribution(sd, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, j)
                        if v == 0.0:
                            continue
                        if not math.isfinite(v) or pix < 0:
                            n_bad[c] += 1
                            continue
                        t = k + 1 - s
                        if t <= 1:
                            splat_sum[c, k, t, pix] += v
                            splat_sq[c, k, t, pix] += v * v
                        else:
                            pix_sum[k, s, j] += v
                            pix_sq[k, s, j] += v * v
    return pix_sum, pix_sq, splat_sum, splat_sq, n_bad
