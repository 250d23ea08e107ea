"""Vertex connection and merging (VCM), and merging alone (BPM): the iteration driver.

docs/vertex_merging.md derives what is computed here.  One **iteration** is one sample
index for all P pixels:

1. every pixel j draws its random stream from (seed, j, sample index), exactly as
   bidirectional path tracing does (kernels/render.py), and traces a camera sub-path and
   a light sub-path; both are stored, so the iteration has N_L = P light sub-paths;
2. their smooth surface vertices y_v (v ≥ 1) go into the hash grid of cell side 2r
   (merging.py);
3. each pixel evaluates the connections of BPT on its own pair of sub-paths — the same
   estimates f/p_s, bit for bit — and merges each of its smooth camera vertices z_c
   (c ≥ 1) with every light vertex y_v on z_c's segment within r: a path of length
   k = v + c merged at x_v, estimated as β^L_v f_s(z_c) β^C_c / (ℓ_r(z_c) N_L);
4. every pixel's values of the iteration (each technique's, unweighted and weighted,
   and the combined image of each length and of all lengths) are added to the sums and
   the sums of squares.

Weights: kernels/mis.py, ``vcm_weight`` (connections ``enabled[k, s]``, merges if
``merging``).  Standard errors come from the spread of the iterations' values: merging
shares light sub-paths between pixels, so the samples of one iteration are correlated,
but iterations are independent.  Splatted estimates (t ≤ 1) of an iteration are
normalized by its P light sub-paths.

Threads: pixels are cut into ``n_chunks`` fixed chunks (pixel j in chunk j mod
n_chunks), run by ``prange``; a chunk writes only its own pixels and its own splat
buffer, and the buffers are added in chunk order, so the result does not depend on the
number of threads.
"""

import math

import numba
import numpy as np

from .bsdf import bsdf_eval
from .merging import build_grid, grid_buckets, merge_accepts, merge_length
from .mis import vcm_buffers, vcm_weight
from .rng import seed_stream
from .subpath import (F_BETA, F_NX, F_NY, F_PX, F_PY, F_WX, F_WY, I_DELTA, I_KIND, I_MAT, I_SEG,
                      NF, NI, NL, SURFACE_VERTEX, camera_subpath, light_subpath)
from .technique import splats
from .techniques import technique_contribution


@numba.njit(cache=True, parallel=True)
def vcm_pass(sd, kmin, kmax, n_iter, first, seed, heuristic, beta, radii, enabled, merging,
             n_chunks, start, items, buckets, conn, merge, image, n_bad):
    """Iterations first … first + n_iter − 1 (radius ``radii[n]`` for the n-th), summed.

    Sums (Kn = kmax − kmin + 1 lengths at kk = k − kmin, S = kmax + 2, P pixels):
      conn [4, Kn, S, P]       connection s: Σ unweighted, Σ its square, Σ weighted, Σ its square
      merge [4, Kn, kmax, P]   merging at x_i (index i), the same
      image [2, Kn + 1, P]     the combined image of each length (Kn: of all): Σ, Σ of squares
    over iterations (one value per pixel and iteration).  ``start``, ``items``,
    ``buckets``: the grid's arrays (merging.grid_buffers(P · (kmax + 1))).
    """
    P = sd.cam_pixels
    Kn = kmax - kmin + 1
    S = kmax + 2
    maxv = kmax + 1
    n_light = P
    LF = np.zeros((P, maxv, NF))
    LI = np.zeros((P, maxv, NI), dtype=np.int64)
    LLF = np.zeros((P, maxv, NL))
    LLI = np.full((P, maxv), -1, dtype=np.int64)
    CF = np.zeros((P, maxv, NF))
    CI = np.zeros((P, maxv, NI), dtype=np.int64)
    nL = np.zeros(P, dtype=np.int64)
    nC = np.zeros(P, dtype=np.int64)
    cur_c = np.zeros((2, Kn, S, P))           # connections t ≥ 2 of pixel j's own sub-paths
    cur_m = np.zeros((2, Kn, kmax, P))        # merges of pixel j's camera sub-path
    cur_s = np.zeros((n_chunks, 2, Kn, 2, P))  # splats (t = 0, 1) by chunk
    for it in range(n_iter):
        unit = first + it
        r = radii[it]
        # 1. the sub-paths of the iteration
        for c in numba.prange(n_chunks):
            st = np.zeros(1, dtype=np.uint64)
            no_lf = np.zeros((0, NL))
            no_li = np.zeros(0, dtype=np.int64)
            for j in range(c, P, n_chunks):
                seed_stream(st, seed, j, unit)
                nC[j] = camera_subpath(sd, j, st, maxv, CF[j], CI[j], no_lf, no_li)
                nL[j] = light_subpath(sd, st, maxv, LF[j], LI[j], LLF[j], LLI[j])
        # 2. the light vertices in the grid
        if merging:
            build_grid(LF, LI, nL, r, start, items, buckets)
        # 3. every technique of every pixel
        for c in numba.prange(n_chunks):
            pf, pr, dl, logp, valid, ell, logm, mvalid = vcm_buffers(S)
            near = np.zeros(4, dtype=np.int64)
            for j in range(c, P, n_chunks):
                Lf, Li, Cf, Ci = LF[j], LI[j], CF[j], CI[j]
                for k in range(kmin, kmax + 1):
                    kk = k - kmin
                    for s in range(k + 2):
                        if not enabled[k, s]:
                            continue
                        t = k + 1 - s
                        v, pix = technique_contribution(sd, k, s, Lf, Li, nL[j], Cf, Ci, nC[j],
                                                        LLF[j], LLI[j], j)
                        if v == 0.0:
                            continue
                        if not math.isfinite(v) or pix < 0:
                            n_bad[c] += 1
                            continue
                        w = vcm_weight(sd, heuristic, beta, k, s, False, Lf, Li, Cf, Ci, LLF[j],
                                       enabled[k], merging, r, n_light, pf, pr, dl, logp, valid,
                                       ell, logm, mvalid)
                        wv = w * v
                        if not math.isfinite(wv):
                            n_bad[c] += 1
                            continue
                        if splats(k, s):
                            cur_s[c, 0, kk, t, pix] += v
                            cur_s[c, 1, kk, t, pix] += wv
                        else:
                            cur_c[0, kk, s, j] += v
                            cur_c[1, kk, s, j] += wv
                if not merging:
                    continue
                for zc in range(1, nC[j]):
                    k_min_here = zc + 1
                    if k_min_here > kmax:
                        break
                    if Ci[zc, I_KIND] != SURFACE_VERTEX or Ci[zc, I_DELTA] != 0:
                        continue
                    zx, zy = Cf[zc, F_PX], Cf[zc, F_PY]
                    seg = Ci[zc, I_SEG]
                    ell_z = merge_length(sd, seg, zx, zy, r)
                    if not ell_z > 0.0:
                        continue
                    nb = grid_buckets(start, zx, zy, r, near)
                    for q in range(nb):
                        b = near[q]
                        for e in range(start[b], start[b + 1]):
                            p = items[e] // maxv
                            yv = items[e] % maxv
                            k = yv + zc
                            if k < kmin or k > kmax:
                                continue
                            if not merge_accepts(LI[p, yv, I_SEG], LF[p, yv, F_PX], LF[p, yv, F_PY],
                                                 seg, zx, zy, r):
                                continue
                            fz = bsdf_eval(sd, Ci[zc, I_MAT], Cf[zc, F_NX], Cf[zc, F_NY],
                                           Cf[zc, F_WX], Cf[zc, F_WY], LF[p, yv, F_WX], LF[p, yv, F_WY])
                            if fz == 0.0:
                                continue
                            v = LF[p, yv, F_BETA] * fz * Cf[zc, F_BETA] / (ell_z * n_light)
                            if not math.isfinite(v):
                                n_bad[c] += 1
                                continue
                            w = vcm_weight(sd, heuristic, beta, k, yv, True, LF[p], LI[p], Cf, Ci,
                                           LLF[p], enabled[k], merging, r, n_light, pf, pr, dl,
                                           logp, valid, ell, logm, mvalid)
                            wv = w * v
                            if not math.isfinite(wv):
                                n_bad[c] += 1
                                continue
                            kk = k - kmin
                            cur_m[0, kk, yv, j] += v
                            cur_m[1, kk, yv, j] += wv
        # 4. the iteration's values, pixel by pixel (splat buffers in chunk order)
        for c in numba.prange(n_chunks):
            for j in range(c, P, n_chunks):
                total = 0.0
                for kk in range(Kn):
                    k = kmin + kk
                    length = 0.0
                    for s in range(k + 2):
                        if splats(k, s):
                            t = k + 1 - s
                            u = 0.0
                            w = 0.0
                            for cc in range(n_chunks):
                                u += cur_s[cc, 0, kk, t, j]
                                w += cur_s[cc, 1, kk, t, j]
                                cur_s[cc, 0, kk, t, j] = 0.0
                                cur_s[cc, 1, kk, t, j] = 0.0
                            u /= n_light
                            w /= n_light
                        else:
                            u = cur_c[0, kk, s, j]
                            w = cur_c[1, kk, s, j]
                            cur_c[0, kk, s, j] = 0.0
                            cur_c[1, kk, s, j] = 0.0
                        conn[0, kk, s, j] += u
                        conn[1, kk, s, j] += u * u
                        conn[2, kk, s, j] += w
                        conn[3, kk, s, j] += w * w
                        length += w
                    for i in range(1, k):
                        u = cur_m[0, kk, i, j]
                        w = cur_m[1, kk, i, j]
                        cur_m[0, kk, i, j] = 0.0
                        cur_m[1, kk, i, j] = 0.0
                        merge[0, kk, i, j] += u
                        merge[1, kk, i, j] += u * u
                        merge[2, kk, i, j] += w
                        merge[3, kk, i, j] += w * w
                        length += w
                    image[0, kk, j] += length
                    image[1, kk, j] += length * length
                    total += length
                image[0, Kn, j] += total
                image[1, Kn, j] += total * total
