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

Threads: the iterations of a pass are cut into ``n_chunks`` fixed chunks (iteration n
in chunk n mod n_chunks), taken by the threads as they come free.  A chunk keeps its
own sub-paths, hash grid and sums and runs its iterations one after the other, so no
thread waits for another within an iteration; the chunks' sums are added in chunk
order, so the result does not depend on the number of threads.  The kernel takes the
scene by reference and borrows its work arrays (kernels/nrt.py), as BPT's does: without
that a VCM sample cost 8 BPT samples, with it 1.6–1.8 (Cornell box, k = 4).
"""

import math

import numba
import numpy as np

from .bsdf import bsdf_eval
from .merging import (build_grid, grid_arrays, grid_buckets, merge_accepts, merge_length,
                      mergeable)
from .mis import vcm_buffers, vcm_weight
from .nrt import borrow, hold, scene_ref
from .rng import seed_stream
from .subpath import (F_BETA, F_NX, F_NY, F_PX, F_PY, F_WX, F_WY, I_MAT, I_SEG, NF, NI, NL,
                      camera_subpath, light_subpath)
from .technique import splats
from .techniques import technique_contribution


@numba.njit(cache=True, nogil=True, inline="always")
def merge_estimate(sd, LF, p, yv, Cf, Ci, zc, ell_z, n_light):
    """The merging estimate of light sub-path p's vertex y_v (``LF[p, yv]``) at camera
    vertex z_c, once accepted (merging.merge_accepts): β^L_v · f_s(z_c; z_{c−1} ← z_c ←
    y_{v−1}) · β^C_c / (ℓ_r(z_c) · N_L), in W·m⁻¹·rad⁻¹ (docs/vertex_merging.md); 0 where
    f_s is 0.  ``ell_z`` = ℓ_r(z_c) (m), ``n_light`` = N_L.  Inlined: the renderer's merge
    loop and the inspector's (diagnostics.sample_merge_paths) share it at no cost."""
    fz = bsdf_eval(sd, Ci[zc, I_MAT], Cf[zc, F_NX], Cf[zc, F_NY], Cf[zc, F_WX], Cf[zc, F_WY],
                   LF[p, yv, F_WX], LF[p, yv, F_WY])
    if fz == 0.0:
        return 0.0
    return LF[p, yv, F_BETA] * fz * Cf[zc, F_BETA] / (ell_z * n_light)


def vcm_pass(sd, kmin, kmax, n_iter, first, seed, heuristic, beta, radii, enabled, merging,
             n_chunks, conn, merge, image, n_bad):
    """Iterations first … first + n_iter − 1 (radius ``radii[n]`` for the n-th), summed.

    Sums (Kn = kmax − kmin + 1 lengths at kk = k − kmin, S = kmax + 2, P pixels):
      conn [4, Kn, S, P]       connection s: Σ unweighted, Σ its square, Σ weighted, Σ its square
      merge [4, Kn, kmax, P]   merging at x_i (index i), the same
      image [2, Kn + 1, P]     the combined image of each length (Kn: of all): Σ, Σ of squares
    over iterations (one value per pixel and iteration).  ``n_bad[c]`` counts chunk c's
    non-finite or misplaced estimates.  The chunks run on ``numba.get_num_threads()``
    Python threads, each taking the next chunk when it is free (the kernel releases the
    GIL), as kernels/render.py runs BPT's.
    """
    from .render import _executor, _threads
    P = int(sd.cam_pixels)
    Kn = kmax - kmin + 1
    parts = [(np.zeros((4, Kn, kmax + 2, P)), np.zeros((4, Kn, kmax, P)), np.zeros((2, Kn + 1, P)))
             for _ in range(n_chunks)]

    def one(c):
        n_bad[c] += run_iterations(sd, kmin, kmax, c, n_iter, n_chunks, first, seed, heuristic,
                                   beta, radii, enabled, merging, *parts[c])

    n = max(1, min(_threads(), n_chunks))
    if n == 1:
        for c in range(n_chunks):
            one(c)
    else:
        for f in [_executor(n).submit(one, c) for c in range(n_chunks)]:
            f.result()
    for pc, pm, pi in parts:     # in chunk order: the sums do not depend on the threads
        conn += pc
        merge += pm
        image += pi


@numba.njit(cache=True, inline="always")
def add_value(sums, kk, q, j, u, w):
    """One iteration's unweighted value u and weighted value w of technique q at pixel j
    into its sums: Σu, Σu², Σw, Σw²."""
    sums[0, kk, q, j] += u
    sums[1, kk, q, j] += u * u
    sums[2, kk, q, j] += w
    sums[3, kk, q, j] += w * w


@numba.njit(cache=True, nogil=True)
def run_iterations(sd, kmin, kmax, c, n_iter, n_chunks, first, seed, heuristic, beta, radii,
                   enabled, merging, conn, merge, image):
    """Chunk c's iterations of the pass (c, c + n_chunks, …), one after the other, added to
    its own sums (shapes as in :func:`vcm_pass`); returns the number of bad estimates."""
    P = sd.cam_pixels
    Kn = kmax - kmin + 1
    S = kmax + 2
    maxv = kmax + 1
    n_light = P
    n_bad = 0
    # the scene by reference and borrowed work arrays: calls pass a word each instead of
    # reference-counting thirty arrays (kernels/nrt.py); ``owned`` keeps them alive
    sdr = scene_ref(sd)
    owned = (np.zeros((P, maxv, NF)), np.zeros((P, maxv, NI), dtype=np.int64),
             np.zeros((P, maxv, NL)), np.full((P, maxv), -1, dtype=np.int64),
             np.zeros((P, maxv, NF)), np.zeros((P, maxv, NI), dtype=np.int64),
             np.zeros(P, dtype=np.int64), np.zeros(P, dtype=np.int64),
             np.zeros((2, Kn, S, P)),      # connections t ≥ 2 of pixel j's own sub-paths
             np.zeros((2, Kn, kmax, P)),   # merges of pixel j's camera sub-path
             np.zeros((2, Kn, 2, P)),      # splats (t = 0, 1), by the pixel they land in
             np.zeros(1, dtype=np.uint64), np.zeros((0, NL)), np.zeros(0, dtype=np.int64),
             np.zeros(4, dtype=np.int64))
    LF, LI, LLF, LLI, CF, CI, nL, nC, cur_c, cur_m, cur_s, st, no_lf, no_li, near = borrow(owned)
    grid_owned = grid_arrays(P * maxv)
    start, items, buckets = borrow(grid_owned)
    mis_owned = vcm_buffers(S)
    pf, pr, dl, logp, valid, ell, logm, mvalid = borrow(mis_owned)
    en = borrow(enabled)
    oc, om, oi = borrow((conn, merge, image))
    for it in range(c, n_iter, n_chunks):
        unit = first + it
        r = radii[it]
        # 1. the sub-paths of the iteration
        for j in range(P):
            seed_stream(st, seed, j, unit)
            nC[j] = camera_subpath(sdr, j, st, maxv, CF[j], CI[j], no_lf, no_li)
            nL[j] = light_subpath(sdr, st, maxv, LF[j], LI[j], LLF[j], LLI[j])
        # 2. the light vertices in the grid
        if merging:
            build_grid(LF, LI, nL, r, start, items, buckets)
        # 3. every technique of every pixel
        for j in range(P):
            Lf, Li, Cf, Ci = LF[j], LI[j], CF[j], CI[j]
            for k in range(kmin, kmax + 1):
                kk = k - kmin
                for s in range(k + 2):
                    if not en[k, s]:
                        continue
                    t = k + 1 - s
                    v, pix = technique_contribution(sdr, k, s, Lf, Li, nL[j], Cf, Ci, nC[j],
                                                    LLF[j], LLI[j], j)
                    if v == 0.0:
                        continue
                    if not math.isfinite(v) or pix < 0:
                        n_bad += 1
                        continue
                    w = vcm_weight(sdr, heuristic, beta, k, s, False, Lf, Li, Cf, Ci, LLF[j],
                                   en[k], merging, r, n_light, pf, pr, dl, logp, valid,
                                   ell, logm, mvalid)
                    wv = w * v
                    if not math.isfinite(wv):
                        n_bad += 1
                        continue
                    if splats(k, s):
                        cur_s[0, kk, t, pix] += v
                        cur_s[1, kk, t, pix] += wv
                    else:
                        cur_c[0, kk, s, j] += v
                        cur_c[1, kk, s, j] += wv
            if not merging:
                continue
            for zc in range(1, nC[j]):
                if zc + 1 > kmax:
                    break
                if not mergeable(Ci, zc):
                    continue
                zx, zy = Cf[zc, F_PX], Cf[zc, F_PY]
                seg = Ci[zc, I_SEG]
                ell_z = merge_length(sdr, seg, zx, zy, r)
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
                        v = merge_estimate(sdr, LF, p, yv, Cf, Ci, zc, ell_z, n_light)
                        if v == 0.0:
                            continue
                        if not math.isfinite(v):
                            n_bad += 1
                            continue
                        w = vcm_weight(sdr, heuristic, beta, k, yv, True, LF[p], LI[p], Cf, Ci,
                                       LLF[p], en[k], merging, r, n_light, pf, pr, dl,
                                       logp, valid, ell, logm, mvalid)
                        wv = w * v
                        if not math.isfinite(wv):
                            n_bad += 1
                            continue
                        kk = k - kmin
                        cur_m[0, kk, yv, j] += v
                        cur_m[1, kk, yv, j] += wv
        # 4. the iteration's values, pixel by pixel
        for j in range(P):
            total = 0.0
            for kk in range(Kn):
                k = kmin + kk
                length = 0.0
                for s in range(k + 2):
                    if splats(k, s):
                        t = k + 1 - s
                        u = cur_s[0, kk, t, j] / n_light
                        w = cur_s[1, kk, t, j] / n_light
                        cur_s[0, kk, t, j] = 0.0
                        cur_s[1, kk, t, j] = 0.0
                    else:
                        u = cur_c[0, kk, s, j]
                        w = cur_c[1, kk, s, j]
                        cur_c[0, kk, s, j] = 0.0
                        cur_c[1, kk, s, j] = 0.0
                    add_value(oc, kk, s, j, u, w)
                    length += w
                for i in range(1, k):
                    u = cur_m[0, kk, i, j]
                    w = cur_m[1, kk, i, j]
                    cur_m[0, kk, i, j] = 0.0
                    cur_m[1, kk, i, j] = 0.0
                    add_value(om, kk, i, j, u, w)
                    length += w
                oi[0, kk, j] += length
                oi[1, kk, j] += length * length
                total += length
            oi[0, Kn, j] += total
            oi[1, Kn, j] += total * total
    hold(owned)
    hold(grid_owned)
    hold(mis_owned)
    return n_bad
